"""The finder's uncertainties calibrated on a tuning set (never on the held-out set).

The tuning cases with an RSSI (cases.draw_cases with the tuning seed) go through both stages; on
the detected ones this measures what the statistical uncertainties leave out (the twin is exact up
to the random profile it does not know, but the template is a 110 mm defect, the response table
was made at one position on all stations, the band noise is not white, and the train's kinematics
are estimated):

- position: the smallest factor k (0.25 steps) and floor f_x (m) for which 68 % of the errors lie
  within locate.position_sigma = sqrt((k s_x)^2 + q^2 + f_x^2) and 95 % within twice that, s_x the
  statistical uncertainty (Delta chi^2 = 1), q the shift grid's: :func:`position_calibration`;
- depth and length: the smallest relative floor f of the response table (SCALE_FLOOR_STEP steps)
  with which the 95 % ranges of depth and length hold RANGE_COVERAGE of the tuning defects each:
  :func:`scale_floor_from` (the depth's 1-sigma coverage is reported, not sought: where a wheel
  bridges a short cavity, or a long shallow one gives the response of a short deep one, the
  depth is bounded on one side only and its posterior is far from Gaussian);
- the train's kinematics: the factor on the speed's statistical half-width and the start's
  uncertainty that hold 68 % of the speed and start errors of all tuning passes:
  :func:`kinematics_calibration`.

build_model.py puts them in the finder model.
"""

from __future__ import annotations

import math

import numpy as np

from ..estimator import locate, size

TARGET = 0.68
TARGET_2_SIGMA = 0.95
RANGE_COVERAGE = 0.90
SCALE_FLOOR_STEP = 0.05
SCALE_FLOOR_MAX = 1.0

THRESHOLD_MARGIN = 0.9
"""The threshold lies this far above the largest defect-free tuning score ..."""
THRESHOLD_STEP = 0.5
"""... rounded up to a multiple of this (40 scores up to 4.05 give 5.0)."""


def threshold_from_scores(scores) -> float:
    """The first stage's threshold from the defect-free tuning passes' scores: THRESHOLD_MARGIN above
    the largest, rounded up to THRESHOLD_STEP (the false-alarm rate on the tuning set is then 0 of
    them; the study measures it on held-out passes)."""
    top = float(np.max(np.asarray(scores, dtype=float)))
    return float(math.ceil((top + THRESHOLD_MARGIN) / THRESHOLD_STEP) * THRESHOLD_STEP)




def floor_for(coverage, lo: float = 0.0, hi: float = 10.0, target: float = TARGET) -> float:
    """The smallest floor f in [lo, hi] with coverage(f) >= target (coverage rises with f; bisection)."""
    if coverage(lo) >= target:
        return lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if coverage(mid) >= target else (mid, hi)
    return hi


def position_calibration(err: np.ndarray, stat: np.ndarray, speed_mps: np.ndarray) -> tuple:
    """(k, f_x): the smallest k in 1, 1.25, ... 4 whose floor for 68 % within 1 sigma also puts
    95 % within 2 sigma (the largest k's if none does)."""
    def cover(k, f, n):
        sig = np.array([locate.position_sigma(s, v, k, f) for s, v in zip(stat, speed_mps)])
        return float(np.mean(np.abs(err) <= n * sig))
    for k in np.arange(1.0, 4.01, 0.25):
        f = floor_for(lambda f: cover(k, f, 1), hi=0.05)
        if cover(k, f, 2) >= TARGET_2_SIGMA:
            break
    return float(k), float(f)


def refined(results: list) -> list:
    """The tuning results with an RSSI that both stages found."""
    return [r for r in results if r["case"]["rssi"] and r["estimate"] and r["estimate"]["rssi_present"]
            and r["estimate"]["depth_m"] is not None]


def scale_floor_from(results: list, model) -> tuple:
    """(floor, its coverages): the smallest scale floor (SCALE_FLOOR_STEP steps up to
    SCALE_FLOOR_MAX) with which the true depths and lengths of the refined tuning cases lie in their
    95 % ranges in RANGE_COVERAGE of them, re-reading every case's sub-band scales with each
    candidate floor (on the table brought to its pass by the factors its inspection measured,
    table_at_pass.py); where none does, the floor with the most of them in range (the depth's 1-sigma
    coverage added as a tie-break; the smaller floor of equals). A larger floor than needed widens
    every range and pulls the medians to the prior's middle."""
    ref = refined(results)
    best = None
    for f in np.arange(SCALE_FLOOR_STEP, SCALE_FLOOR_MAX + 1e-9, SCALE_FLOOR_STEP):
        hits = []
        for r in ref:
            e, rssi = r["estimate"], r["case"]["rssi"]
            post = size.estimate(model, e["second_stage"]["band_scales"], e["second_stage"]["band_sigmas"], e["kind"],
                                 e["speed_kmh"], floor=float(f), band_factors=e["second_stage"].get("table_factors"))
            d, length = abs(rssi["amplitude_m"]), rssi["length_m"]
            hits.append((abs(post.depth_m - d) <= post.depth_sigma_m,
                         post.depth_range_m[0] <= d <= post.depth_range_m[1],
                         post.length_range_m[0] <= length <= post.length_range_m[1]))
        share = np.mean(hits, axis=0) if hits else np.zeros(3)
        coverage = {"depth_within_1_sigma": float(share[0]), "depth_in_range": float(share[1]),
                    "length_in_range": float(share[2])}
        if share[1] >= RANGE_COVERAGE and share[2] >= RANGE_COVERAGE:
            return float(np.round(f, 6)), coverage
        merit = share[1] + share[2] + 0.01 * share[0]
        if best is None or merit > best[0] + 1e-12:
            best = (merit, float(np.round(f, 6)), coverage)
    return (best[1], best[2]) if best else (float(SCALE_FLOOR_MAX), {})


def position_floors(results: list) -> tuple:
    """(k, f_x, statistical-only coverage) of the refined tuning cases."""
    ref = refined(results)
    err = np.array([r["estimate"]["position_m"] - r["case"]["rssi"]["position_m"] for r in ref])
    stat = np.array([r["estimate"]["second_stage"]["position_sigma_stat_m"] for r in ref])
    speed = np.array([r["estimate"]["speed_kmh"] / 3.6 for r in ref])
    k, f = position_calibration(err, stat, speed) if ref else (1.0, 0.0)
    return k, f, float(np.mean(np.abs(err) <= stat)) if ref else None


def kinematics_calibration(results: list) -> dict:
    """The speed's factor on its statistical half-width and the start's uncertainty (m) that hold
    TARGET of the tuning passes' errors (module doc), with the errors' 90th percentiles."""
    rows = [r for r in results if r["estimate"] and r["estimate"]["train"]["estimated"]]
    if not rows:
        return {"speed_sigma_factor": 1.0, "x0_sigma_m": 0.05, "passes": 0}
    speed_err = np.array([r["estimate"]["train"]["speed_kmh"] / r["case"]["speed_kmh"] - 1.0 for r in rows])
    speed_stat = np.array([r["estimate"]["train"]["speed_sigma_kmh"] / r["case"]["speed_kmh"] for r in rows])
    x0_err = np.array([r["estimate"]["train"]["leading_axle_x0_m"] - r["case"]["start_m"] for r in rows])
    return {"speed_sigma_factor": float(max(np.percentile(np.abs(speed_err) / np.maximum(speed_stat, 1e-12),
                                                          100 * TARGET), 1.0)),
            "x0_sigma_m": float(np.percentile(np.abs(x0_err), 100 * TARGET)),
            "speed_error_p90": float(np.percentile(np.abs(speed_err), 90)),
            "x0_error_p90_m": float(np.percentile(np.abs(x0_err), 90)), "passes": len(rows)}
