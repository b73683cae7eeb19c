"""Many passes of one bridge: their evidence combined, not their verdicts (docs/inspect.md, "Many passes").

A bridge sees many trains; a defect too shallow for one pass to show it above the noise is struck
by every wheel of every one of them, at the same place. So:

1. **Detection.** Each pass's first stage gives its comb z_k(x) over the span (detect.py: the
   axle-averaged strike energy at x, in noise-only standard deviations). For K passes the fused
   comb is

       Z(x) = sum_k z_k(x) / sqrt(K),

   again of unit spread for noise alone (the passes' noise is independent), while a defect's
   peak at its x grows as sqrt(K) (it is in every pass) - the sum of the log-likelihood-ratio
   statistics of independent observations, the way a detector integrates repeated looks
   (Kay 1998, "Fundamentals of Statistical Signal Processing, vol. II: Detection Theory",
   ch. 5 and 7). The fused score is max Z over the span, compared with the model's threshold.
2. **Where and what.** At the fused position every pass is refined (locate.refine: the twin's
   template fitted to that pass, each with its own train and speed, within
   FUSED_SEARCH_HALF_WIDTH_M of the position), all against one kind: the
   one the passes' fits choose, weighted by each pass's comb at the position. The position is
   the inverse-variance mean of the passes' positions; depth and length come from the passes'
   sub-band scales together, with the table's error common to all of them
   (size.fused_negative_log_likelihood), the table brought to each pass as a single pass's is
   (table_at_pass.py: the twin run with the fused defect at the fused position with that pass's
   train and stations, its factors c_k; the fused size read again, the factors measured again at
   it: table_at_pass.PASS_ITERATIONS; one twin run of the defect per pass and round, the
   template's run being the second stage's, made once).
3. **The depth of every pass** at the fused position, with its factors, is kept for the trend
   (trend.py).

Passes must be of the same bridge and span (the same comb grid): ScenarioError otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ttbi_common.scenario import ScenarioError

from ..model.finder_model import FinderModel
from . import locate, size, table_at_pass, twin_runs
from .finder import once_per_scenario
from .locate import Refinement
from .measurement import Measurement
from .pass_estimate import PassEstimate
from .size import SizePosterior


FUSED_SEARCH_HALF_WIDTH_M = locate.SEARCH_HALF_WIDTH_M
"""Each pass's second stage seeks the defect this close to the fused first stage's position (m),
as far as a single pass's does: a comb's peak is as wide as its window after the strikes (ring_s
x v, 1.2 m at 140 km/h), and on twin passes of a 0.8-1 mm cavity at 7.3 m (one car, calibrated
deck, 100-180 km/h, 0.02 m/s^2 noise) the passes' first-stage positions lay 0.0-0.6 m from it and
the fused comb's 0.16-0.24 m, so that with 0.15 m the passes' fits ended at the search's edge or
on the wrong kind."""


AGREE_M = 0.15
"""A pass whose second stage places the defect farther than this from the passes' median (m) is
left out of the fused position and size (kept in the per-pass list with ``agrees`` false): its
train's start was estimated a sleeper or more off, which moves where it sees the defect."""


@dataclass
class PassRecord:
    """One inspected pass as fusion needs it: its measurement, the scenario it was inspected with
    (its train and the bridge model), its estimate, and when it was (s, any common origin)."""

    label: str
    time_s: float
    meas: Measurement
    base: dict
    estimate: PassEstimate


@dataclass
class PassAtFused:
    """One pass's second stage at the fused position, and its depth there."""

    label: str
    time_s: float
    speed_kmh: float
    refinement: Refinement
    size: SizePosterior
    agrees: bool = True            # within AGREE_M of the passes' median position
    table_factors: np.ndarray | None = None   # c_k, the table brought to this pass at the fused size

    def to_json(self) -> dict:
        r, s = self.refinement, self.size
        return {"pass": self.label, "time_s": self.time_s, "speed_kmh": round(self.speed_kmh, 3), "agrees": self.agrees,
                "position_m": r.x_m, "position_sigma_m": r.x_sigma_m, "kind": r.kind,
                "depth_m": s.depth_m, "depth_sigma_m": s.depth_sigma_m, "depth_range_m": list(s.depth_range_m),
                "depth_resolved": s.depth_resolved, "length_m": s.length_m, "length_range_m": list(s.length_range_m),
                "band_scales": list(r.band_scales), "band_sigmas": list(r.band_sigmas),
                "table_factors": None if self.table_factors is None else [round(float(c), 4) for c in self.table_factors]}


@dataclass
class FusedEstimate:
    """The passes' evidence combined (module doc). Lengths in m."""

    passes: list                       # labels of the passes fused
    score: float
    threshold: float
    x_grid_m: np.ndarray
    comb: np.ndarray                   # Z(x)
    first_stage_x_m: float
    position_m: float | None = None
    position_sigma_m: float | None = None
    kind: str | None = None
    size: SizePosterior | None = None
    at_fused: list = field(default_factory=list)   # PassAtFused per pass

    @property
    def agreeing(self) -> list:
        """The passes at the fused position whose second stage agrees with the others on the place
        (AGREE_M): those the fused position, size and trend are of."""
        return [p for p in self.at_fused if p.agrees]

    @property
    def rssi_present(self) -> bool:
        return self.score > self.threshold

    def to_json(self) -> dict:
        out = {"passes_fused": len(self.passes), "rssi_present": self.rssi_present, "score": round(self.score, 3),
               "threshold": self.threshold, "first_stage_position_m": self.first_stage_x_m,
               "position_m": self.position_m, "position_sigma_m": self.position_sigma_m, "kind": self.kind,
               "depth_m": None, "depth_sigma_m": None, "depth_range_m": None, "depth_resolved": None,
               "length_m": None, "length_range_m": None}
        if self.size is not None:
            s = self.size
            out.update({"depth_m": s.depth_m, "depth_sigma_m": s.depth_sigma_m, "depth_range_m": list(s.depth_range_m),
                        "depth_resolved": s.depth_resolved, "length_m": s.length_m,
                        "length_range_m": list(s.length_range_m)})
        out["per_pass_at_fused_position"] = [p.to_json() for p in self.at_fused]
        return out


def fused_comb(estimates: list) -> tuple:
    """(x grid, Z(x)) of the passes' first-stage combs (module doc, 1)."""
    if not estimates:
        raise ScenarioError("passes", 0, "at least one inspected pass")
    x = estimates[0].detection.x_grid_m
    for est in estimates[1:]:
        g = est.detection.x_grid_m
        if g.size != x.size or not np.allclose(g, x, atol=1e-9):
            raise ScenarioError("passes", f"spans of {estimates[0].span_m:g} and {est.span_m:g} m",
                                "passes of one bridge (the same span and finder model)")
    z = np.sum([est.detection.comb for est in estimates], axis=0) / np.sqrt(len(estimates))
    return x, z


def fused_kind(records: list, refinements: list, x_m: float) -> str:
    """The kind the passes' fits choose, each weighted by its comb at x_m (at least 0)."""
    weight = {"cavity": 0.0, "bulge": 0.0}
    for rec, ref in zip(records, refinements):
        det = rec.estimate.detection
        weight[ref.kind] += max(float(np.interp(x_m, det.x_grid_m, det.comb)), 0.0) + 1e-9
    return max(weight, key=weight.get)


def fuse(records: list, model: FinderModel, refine: bool = True, run=twin_runs.run_accel) -> FusedEstimate:
    """The fused estimate of the passes ``records`` (PassRecord; each inspected with ``model`` and
    a twin background, its estimate's background kept). ``run`` runs the twin."""
    estimates = [r.estimate for r in records]
    x, z = fused_comb(estimates)
    i = int(np.argmax(z))
    fused = FusedEstimate([r.label for r in records], float(z[i]), float(model.threshold), x, z, float(x[i]))
    if not fused.rssi_present or not refine:
        return fused
    if any(r.estimate.background_mps2 is None for r in records):
        raise ScenarioError("passes", "passes inspected without the twin's background",
                            "passes inspected with a scenario (the bridge model) for their second stage")
    x_f = fused.first_stage_x_m
    run = once_per_scenario(run)   # the template run of each pass's fit made once, asked for again below

    def refined(rec: PassRecord, kind: str | None) -> Refinement:
        e = rec.estimate
        return locate.refine(rec.meas, x_f, rec.base, e.train, model, run=run, smooth=e.background_mps2, kind=kind,
                             half_width_m=FUSED_SEARCH_HALF_WIDTH_M)

    first = [refined(r, None) for r in records]
    kind = fused_kind(records, first, x_f)
    refinements = [ref if ref.kind == kind else refined(rec, kind) for rec, ref in zip(records, first)]
    speeds = [r.estimate.train.strike_speed_mps(ref.x_m) * 3.6 for r, ref in zip(records, refinements)]
    x = np.array([ref.x_m for ref in refinements])
    agree = np.abs(x - np.median(x)) <= AGREE_M
    w = np.array([1.0 / max(ref.x_sigma_m, 1e-6) ** 2 for ref in refinements]) * agree
    fused.position_m = float(np.sum(w * x) / np.sum(w))
    fused.position_sigma_m = float(max(np.sqrt(1.0 / np.sum(w)), model.position_floor_m))
    fused.kind = kind
    kept = [i for i in range(len(refinements)) if agree[i]]

    def fused_size(factors: list | None) -> SizePosterior:
        nll = size.fused_negative_log_likelihood(model, [refinements[i].band_scales for i in kept],
                                                 [refinements[i].band_sigmas for i in kept], kind,
                                                 [speeds[i] for i in kept], band_factors=factors)
        return size.posterior_from(model, kind, nll)

    fused.size = fused_size(None)
    factors = [None] * len(records)
    for _ in range(table_at_pass.PASS_ITERATIONS):
        factors = [table_at_pass.band_factors(rec.meas, rec.base, rec.estimate.train, model, ref,
                                              rec.estimate.background_mps2, fused.size.depth_m, fused.size.length_m, run)
                   for rec, ref in zip(records, refinements)]
        fused.size = fused_size([factors[i] for i in kept])
    for rec, ref, v, c, ok in zip(records, refinements, speeds, factors, agree):
        fused.at_fused.append(PassAtFused(rec.label, rec.time_s, v, ref,
                                          size.estimate(model, ref.band_scales, ref.band_sigmas, kind, v, band_factors=c),
                                          bool(ok), c))
    return fused
