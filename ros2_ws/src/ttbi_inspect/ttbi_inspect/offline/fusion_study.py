"""The many-pass part of the finder's study: fused sets of passes and the depth's trend.

A monitored bridge has its sensors where they were installed, so every pass of a set has the same
stations (FUSION_STATIONS); the passes differ in train speed, start, rail profile and sensor noise,
as the single-pass study's do. Three questions:

1. **A shallow defect over many passes.** A pool of POOL_DEFECT passes of one cavity (SHALLOW_DEPTH_M
   deep, SHALLOW_LENGTH_M long, at SHALLOW_POSITION_M) is inspected pass by pass (first stage; its
   comb kept); SETS sets of SET_SIZE passes drawn from the pool (no pass twice in a set) are fused
   (fusion.fused_comb) and the share of sets whose fused score passes the threshold is the fused
   detection rate; the first two found sets are refined (fusion.fuse) for the fused position and
   depth.
2. **No false alarm.** The same for a pool of POOL_FREE defect-free passes: FREE_SETS sets of
   SET_SIZE. The sets share passes (they are drawn from one pool), so they are not independent
   trials: the pool's passes are the independent ones, and each set is one more way to combine them.
3. **Growth.** TREND_PASSES passes of one cavity, one a day, whose depth grows linearly from
   GROWTH_DEPTHS_M[0] to [1], fused and their trend fitted (trend.depth_trend); and as its control
   the same passes of a cavity of constant depth (CONSTANT_DEPTH_M), which must not be reported as
   growing.
"""

from __future__ import annotations

import copy

import numpy as np

from ..estimator import trend
from ..estimator.finder import estimate_pass
from ..estimator.fusion import PassRecord, fuse, fused_comb
from . import cases

FUSION_STATIONS = (1, 2, 3, 4, 5, 6, 7)
SHALLOW_DEPTH_M = 0.2e-3
SHALLOW_LENGTH_M = 0.080
SHALLOW_POSITION_M = 9.37
POOL_DEFECT = 20
POOL_FREE = 25
SET_SIZE = 10
SETS = 20
FREE_SETS = 50
TREND_PASSES = 20
GROWTH_DEPTHS_M = (0.3e-3, 0.9e-3)
CONSTANT_DEPTH_M = 0.6e-3
TREND_POSITION_M = 6.11
TREND_LENGTH_M = 0.070
DAY_S = 86400.0
SEED = cases.EVALUATION_SEED + 1000
"""The many-pass part's seed, from the study's (its pools at SEED + 1 to + 3; the single-pass
categories' seeds lie within EVALUATION_SEED + 300): a fresh draw of the study is a fresh draw of
its many-pass pools too."""


def pool_cases(name: str, n: int, seed: int, rssi_of=None, deck: str = cases.DEFAULT_DECK, cars: int = 1) -> list:
    """``n`` passes of one bridge installation (FUSION_STATIONS), defect-free, their speed told up
    to 2 % off; ``rssi_of(k)``: the RSSI of pass k (or None)."""
    drawn = cases.draw_cases(0, n, seed, deck=deck, cars=cars, prior=0.02, stations=FUSION_STATIONS, prefix=f"{name}-")
    out = []
    for k, case in enumerate(drawn):
        case = copy.deepcopy(case)
        case["rssi"] = None if rssi_of is None else rssi_of(k)
        case["time_s"] = k * DAY_S
        out.append(case)
    return out


def inspect_pass(case: dict, model, nominal: dict):
    """One pass for fusion: measured and inspected (first stage and the twin's background), as a
    PassRecord; or the error's text."""
    try:
        meas = cases.measure(case, nominal)
        est = estimate_pass(model, meas, cases.prior_kinematics(case, nominal), float(nominal["bridge"]["length_m"]),
                            nominal, refine=False)
        return PassRecord(case["id"], float(case["time_s"]), meas, nominal, est)
    except Exception as exc:  # noqa: BLE001 - a refused pass is a result
        return f"{type(exc).__name__}: {exc}"


def set_indices(pool_size: int, sets: int, size: int, seed: int) -> list:
    """``sets`` sets of ``size`` distinct indices into a pool of ``pool_size`` (fixed seed)."""
    rng = np.random.default_rng(seed)
    return [sorted(int(i) for i in rng.choice(pool_size, size, replace=False)) for _ in range(sets)]


def fused_sets(records: list, model, sets: int, refine_first: int = 0) -> dict:
    """Fuse ``sets`` sets of SET_SIZE of the records (module doc): the fused scores, and the first
    ``refine_first`` sets that pass the threshold refined (fusion.fuse)."""
    ok = [r for r in records if isinstance(r, PassRecord)]
    scores, refined = [], []
    for idx in set_indices(len(ok), sets, min(SET_SIZE, len(ok)), SEED):
        chosen = [ok[i] for i in idx]
        x, z = fused_comb([r.estimate for r in chosen])
        score = float(z.max())
        scores.append({"passes": [r.label for r in chosen], "score": score, "position_m": float(x[int(np.argmax(z))])})
        if score > model.threshold and len(refined) < refine_first:
            refined.append(fuse(chosen, model).to_json())
    return {"pool": len(ok), "refused": [r for r in records if not isinstance(r, PassRecord)],
            "sets": scores, "refined": refined, "threshold": model.threshold}


def trend_of(records: list, model) -> dict:
    """All the records fused and their depth's trend."""
    ok = [r for r in records if isinstance(r, PassRecord)]
    fused = fuse(ok, model)
    out = {"passes": len(ok), "refused": [r for r in records if not isinstance(r, PassRecord)],
           "fused": fused.to_json(), "trend": None}
    if fused.rssi_present and fused.at_fused:
        tr = trend.fused_trend(model, fused)
        out["trend"] = None if tr is None else tr.to_json()
    return out


def growth_rssi(k: int) -> dict:
    """Pass k's cavity of the growing set (module doc, 3)."""
    lo, hi = GROWTH_DEPTHS_M
    depth = lo + (hi - lo) * k / (TREND_PASSES - 1)
    return {"position_m": TREND_POSITION_M, "length_m": TREND_LENGTH_M, "amplitude_m": -float(depth)}


def constant_rssi(k: int) -> dict:
    return {"position_m": TREND_POSITION_M, "length_m": TREND_LENGTH_M, "amplitude_m": -CONSTANT_DEPTH_M}


def shallow_rssi(k: int) -> dict:
    return {"position_m": SHALLOW_POSITION_M, "length_m": SHALLOW_LENGTH_M, "amplitude_m": -SHALLOW_DEPTH_M}


def study_pools(scale: float = 1.0) -> dict:
    """The pools of the study's many-pass part, name -> cases (module doc); ``scale`` times as many
    passes in the fused sets' pools (at least SET_SIZE), the trend's always TREND_PASSES."""
    n = lambda k: max(SET_SIZE, int(round(k * scale)))  # noqa: E731
    return {"shallow": pool_cases("fuse-shallow", n(POOL_DEFECT), SEED + 1, shallow_rssi),
            "free": pool_cases("fuse-free", n(POOL_FREE), SEED + 2),
            "growing": pool_cases("trend-growing", TREND_PASSES, SEED + 3, growth_rssi),
            "constant": pool_cases("trend-constant", TREND_PASSES, SEED + 3, constant_rssi)}


def in_pool_order(pool: list, records: list) -> list:
    """A pool's records (PassRecord, or an error's text) in the order of its cases; the errors last."""
    order = {c["id"]: i for i, c in enumerate(pool)}
    return sorted(records, key=lambda r: order.get(getattr(r, "label", ""), len(order)))


def analyse_pool(name: str, records: list, model) -> dict:
    """The many-pass result of one inspected pool (study_pools' ``name``; its records in pool
    order, in_pool_order)."""
    if name == "shallow":
        return fused_sets(records, model, SETS, refine_first=2)
    if name == "free":
        return fused_sets(records, model, FREE_SETS)
    if name == "growing":
        return dict(trend_of(records, model),
                    true_rate_m_per_day=(GROWTH_DEPTHS_M[1] - GROWTH_DEPTHS_M[0]) / (TREND_PASSES - 1))
    if name == "constant":
        return dict(trend_of(records, model), true_rate_m_per_day=0.0)
    raise ValueError(f"analyse_pool: no pool {name!r}")
