"""The finder's estimate of one pass, typed, with the evidence of every stage; JSON only at the edge.

A PassEstimate holds what the pass was (stations, sample rate, the train's speed and axles, the
span), the first stage's Detection (the comb over the span), the second stage's Refinement (the
fit's residual over the position) and the SizePosterior (the likelihood over depth and length)
where they ran. :meth:`PassEstimate.to_json` is the command's and the live node's output
(docs/inspect.md, "Output"): a value the estimate does not have is null.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .detect import Detection
from .kinematics import TrainKinematics
from .locate import Refinement
from .size import RESOLVED_RANGE_RATIO, SizePosterior

FALSE_ALARM_NOTE = ("threshold from defect-free twin runs with sensor noise (python -m ttbi_inspect.offline.tune); "
                    "docs/inspect.md states the false-alarm rate measured on held-out runs")
SIZE_NOTE = ("depth and length: posterior medians on the twin's response table, brought to the pass's place, stations "
             "and train by the twin's run of the defect found (table_factors, per sub-band); ranges the shortest holding 95 %; "
             "depth_sigma_m half the 16-84 % interval; depth_resolved: the depth's range within a factor "
             f"{RESOLVED_RANGE_RATIO:g} (a wider one is what the deck's signals leave open: a cavity the wheel flies "
             "over gives nearly the same response at any greater depth)")


@dataclass
class PassEstimate:
    """Is there an RSSI on the span, where, what kind, how deep and how long (m), for one pass."""

    stations: list                        # [{name, position_m}]
    sample_rate_hz: float
    train: TrainKinematics                # the train's speed and axles the stages used (estimated or given)
    span_m: float
    twin_background: bool                 # the twin's defect-free pass was taken off first
    detection: Detection
    refinement: Refinement | None = None
    size: SizePosterior | None = None
    table_factors: list | None = None     # c_k: the response table brought to this pass (table_at_pass.py)
    background_runs: int = 0              # twin runs of the background (0 or 1)
    background_mps2: np.ndarray | None = field(default=None, repr=False)
    """The twin's defect-free pass taken off (samples x stations), kept for a later refinement of
    this pass (fusion.py); not in the JSON."""

    @property
    def rssi_present(self) -> bool:
        return self.detection.present

    @property
    def position_m(self) -> float | None:
        """The best position: the second stage's where it ran, else the first stage's (None: no RSSI)."""
        if not self.detection.present:
            return None
        return self.refinement.x_m if self.refinement is not None else self.detection.x_m

    @property
    def position_sigma_m(self) -> float | None:
        if not self.detection.present:
            return None
        return self.refinement.x_sigma_m if self.refinement is not None else self.detection.sigma_m

    @property
    def kind(self) -> str | None:
        return None if self.refinement is None else self.refinement.kind

    def to_json(self) -> dict:
        """The estimate as the command prints it (docs/inspect.md, "Output")."""
        det, ref, size = self.detection, self.refinement, self.size
        out = {"rssi_present": det.present, "score": round(det.score, 3), "threshold": det.threshold,
               "threshold_note": FALSE_ALARM_NOTE,
               "first_stage": {"position_m": det.x_m, "position_sigma_m": det.sigma_m},
               "position_m": self.position_m, "position_sigma_m": self.position_sigma_m, "kind": self.kind,
               "depth_m": None, "depth_sigma_m": None, "depth_range_m": None, "depth_resolved": None,
               "length_m": None, "length_range_m": None, "stations": self.stations,
               "sample_rate_Hz": round(self.sample_rate_hz, 3),
               "speed_kmh": round(self.train.speed_mps * 3.6, 6), "axles": int(self.train.axle_offsets_m.size),
               "span_m": self.span_m, "twin_background": self.twin_background, "train": self.train.to_json()}
        if size is not None:
            out.update({"depth_m": size.depth_m, "depth_sigma_m": size.depth_sigma_m,
                        "depth_range_m": list(size.depth_range_m), "depth_resolved": size.depth_resolved,
                        "length_m": size.length_m, "length_range_m": list(size.length_range_m)})
        if ref is not None:
            out["second_stage"] = {"position_sigma_stat_m": ref.x_sigma_stat_m, "scale": ref.scale,
                                   "band_scales": ref.band_scales, "band_sigmas": ref.band_sigmas,
                                   "noise_sigma_mps2": ref.noise_sigma_mps2,
                                   "table_factors": None if self.table_factors is None else
                                   [round(float(c), 4) for c in self.table_factors],
                                   "twin_runs": ref.twin_runs + self.background_runs, "size_note": SIZE_NOTE}
        return out
