"""Random inspection cases (tuning and evaluation sets) and the work one case is on a Dask worker.

A case is a measured pass and what the finder is told about it:

- the measured pass: a twin run of the case's bridge (``deck``: a bundled scenario's, or its
  'true' bridge ``bridge_off``: Young's modulus, density and damping ratio off the scenario's, as
  a real bridge is never exactly its model) with its train (``cars``) at ``speed_kmh`` from
  ``start_m``, a long-wave random rail profile (an FRA class 4-6 or the German high-speed 'low'
  spectrum, wavelengths 3-50 m, its own seed), 3 to 7 of the 1/8-point stations, node sensor noise
  of 0.005-0.05 m/s^2 RMS, and either no RSSI or one at a random position on the span (0.5 m from
  the ends at least), 0.1-1.5 mm deep (cavity or bulge), 20-200 mm long;
- what the finder is told: the scenario (the nominal bridge), and the speed as a prior
  (``prior``: "exact", a relative error such as 0.015, or "none") and the scenario's own start
  (-2 m); the finder estimates the train's speed and axles itself.

The tuning set and the evaluation set are drawn from different seeds, so the evaluation never saw
a tuning case.
"""

from __future__ import annotations

import copy
import json
import time
from functools import lru_cache

import numpy as np

from ..estimator import twin_runs
from ..estimator.finder import estimate_pass, once_per_scenario
from ..estimator.kinematics import scenario_kinematics
from ..estimator.measurement import Measurement, check_series
from ..model.finder_model import FinderModel
from . import twin_passes

PROFILES = ("fra_class_4", "fra_class_5", "fra_class_6", "german_high_speed_low")
TUNING_SEED = 20261216
EVALUATION_SEED = 24150
"""The study's seed (offline/evaluate.py). Its passes are held out: a draw whose passes were looked
into to find what the finder got wrong is replaced by a fresh one before figures are reported."""
DEFAULT_DECK = "paper_calibrated_140kmh_rssi_quarter"
START_RANGE_M = (-6.0, -1.0)
"""Where the measured train's leading axle is when the record starts (m; the finder is told -2)."""


BRIDGE_OFF_BOUNDS = {"E": 0.06, "density": 0.03, "damping_ratio": 0.01}
"""``bridge_off="random"``: each case's true bridge has E and density off the scenario's by up to
these fractions (either sign) and a damping ratio off by up to this much of critical."""


def random_bridge_off(rng, nominal_damping_ratio: float = 0.02) -> dict:
    """A true bridge within BRIDGE_OFF_BOUNDS of the nominal one (module doc)."""
    b = BRIDGE_OFF_BOUNDS
    return {"E": float(np.round(1.0 + rng.uniform(-b["E"], b["E"]), 4)),
            "density": float(np.round(1.0 + rng.uniform(-b["density"], b["density"]), 4)),
            "damping_ratio": float(np.round(nominal_damping_ratio + rng.uniform(-b["damping_ratio"], b["damping_ratio"]), 4))}


def draw_cases(n_defect: int, n_free: int, seed: int, *, deck: str = DEFAULT_DECK, cars: int = 1,
               span_m: float = 16.0, prior="exact", bridge_off=None, acceleration_mps2: float = 0.0,
               stations=None, prefix: str = "") -> list:
    """The cases, drawn from ``seed``: ``n_defect`` with an RSSI, then ``n_free`` without, of the
    ``deck`` scenario's bridge with ``cars`` cars (module doc). ``prior``: "exact", "none", or the
    largest relative error of the speed told (each case draws one of either sign and size between
    half of it and it); ``bridge_off``: the true bridge's factors (module doc), "random"
    (random_bridge_off, each case its own) or None; ``acceleration_mps2``: each case brakes or
    accelerates at this much (either sign, drawn) or runs at constant speed (0); ``stations``: the
    1/8 points every case has (a bridge's installation; default each case draws 3 to 7)."""
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(n_defect + n_free):
        defect = i < n_defect
        n_st = int(rng.integers(3, 8))
        drawn = sorted(int(k) for k in rng.choice(np.arange(1, 8), n_st, replace=False))
        case = {"id": f"{prefix}{'d' if defect else 'f'}{i:03d}", "deck": deck, "cars": int(cars),
                "speed_kmh": float(np.round(rng.uniform(60.0, 200.0), 1)),
                "start_m": float(np.round(rng.uniform(*START_RANGE_M), 3)),
                "profile": {"psd": str(rng.choice(PROFILES)), "seed": int(rng.integers(0, 2**31 - 1)),
                            "wavelength_range_m": [3.0, 50.0]},
                "stations": drawn if stations is None else sorted(int(k) for k in stations),
                "noise_mps2": float(np.round(np.exp(rng.uniform(np.log(0.005), np.log(0.05))), 4)),
                "noise_seed": int(rng.integers(0, 2**31 - 1)), "rssi": None,
                "bridge_off": random_bridge_off(rng) if bridge_off == "random" else bridge_off,
                "acceleration_mps2": 0.0 if not acceleration_mps2 else
                float(acceleration_mps2 if rng.random() < 0.5 else -acceleration_mps2)}
        if isinstance(prior, (int, float)) and not isinstance(prior, bool):
            size = rng.uniform(0.5, 1.0) * float(prior)
            case["prior"] = float(np.round(size if rng.random() < 0.5 else -size, 4))
        else:
            case["prior"] = prior
        if defect:
            depth = float(np.round(rng.uniform(0.1e-3, 1.5e-3), 6))
            case["rssi"] = {"position_m": float(np.round(rng.uniform(0.5, span_m - 0.5), 3)),
                            "length_m": float(np.round(rng.uniform(0.020, 0.200), 3)),
                            "amplitude_m": depth if rng.random() < 0.5 else -depth}
        cases.append(case)
    return cases


@lru_cache(maxsize=8)
def _nominal(deck: str, cars: int) -> dict:
    return twin_runs.variant(twin_runs.base_scenario(deck), cars=cars, rssi=[])


def nominal_scenario(deck: str = DEFAULT_DECK, cars: int = 1) -> dict:
    """The scenario the finder is told: the deck scenario's bridge and track with ``cars`` cars on
    a smooth rail, all 1/8-point stations (parsed once per process, a fresh copy each call)."""
    return copy.deepcopy(_nominal(deck, int(cars)))


def true_bridge(scenario: dict, bridge_off: dict | None) -> dict:
    """``scenario`` with its bridge as the case's true one: Young's modulus (and the shear modulus
    with it) times ``E``, density times ``density``, damping ratio ``damping_ratio``."""
    if not bridge_off:
        return scenario
    s = copy.deepcopy(scenario)
    b = s["bridge"]
    for key in ("youngs_modulus_Pa", "shear_modulus_Pa"):
        if key in b:
            b[key] = float(b[key]) * float(bridge_off.get("E", 1.0))
    b["density_kg_per_m3"] = float(b["density_kg_per_m3"]) * float(bridge_off.get("density", 1.0))
    if "damping_ratio" in bridge_off:
        b["damping"] = dict(b.get("damping") or {}, ratio=float(bridge_off["damping_ratio"]))
    return s


def case_scenario(case: dict, nominal: dict | None = None) -> dict:
    """The scenario of the case's measured pass (module doc); ``nominal``: the scenario the finder
    is told (default: nominal_scenario of the case's deck and cars)."""
    if nominal is None:
        nominal = nominal_scenario(case["deck"], case["cars"])
    base = true_bridge(nominal, case.get("bridge_off"))
    L = float(base["bridge"]["length_m"])
    stations = [{"name": f"span_{k}_8", "position_m": k * L / 8.0} for k in case["stations"]]
    return twin_runs.variant(base, speed_kmh=case["speed_kmh"], rssi=[case["rssi"]] if case["rssi"] else [],
                             random_profile=case["profile"], stations=stations, start_m=case["start_m"],
                             acceleration_mps2=case.get("acceleration_mps2", 0.0))


def prior_kinematics(case: dict, nominal: dict):
    """What the finder is told of the train: the nominal scenario's start, and the speed exact, off
    by the case's error, or not at all (None)."""
    if case["prior"] == "none":
        return None
    error = 0.0 if case["prior"] == "exact" else float(case["prior"])
    return scenario_kinematics(nominal, case["speed_kmh"] / 3.6 * (1.0 + error))


def warm_worker() -> bool:
    """A study's worker made ready before its first case: the simulator's modules imported with this
    module (their numba kernels come from the cache on the first run) and the default scenario parsed."""
    nominal_scenario()
    return True


def measure(case: dict, nominal: dict | None = None) -> Measurement:
    """The case's measured pass: the twin's run with the track-bridge node's sensor noise."""
    rec = twin_runs.run_accel(case_scenario(case, nominal))
    acc = twin_passes.add_node_noise(rec.acc_mps2, case["noise_mps2"], case["noise_seed"])
    stations = [{"name": n, "position_m": float(x)} for n, x in zip(rec.stations, rec.station_x_m)]
    check_series(stations, rec.t_s)
    return Measurement(rec.t_s, acc, stations)


def kinematics_errors(case: dict, train, meas: Measurement, nominal: dict) -> dict:
    """The estimated kinematics against the case's truth: the speed's relative error at mid-pass
    (kinematics.mid_pass_time_s: where the record tells the speed) and the leading axle's error at
    t = 0 (m), and the speed change estimated."""
    from ..estimator.kinematics import mid_pass_time_s
    v0, a = case["speed_kmh"] / 3.6, case.get("acceleration_mps2", 0.0)
    t_mid = mid_pass_time_s(float(nominal["bridge"]["length_m"]), case["start_m"], train.axle_offsets_m, v0,
                            float(meas.t_s[-1] - meas.t_s[0]))
    return {"speed_error": float(train.speed_at(t_mid) / (v0 + a * t_mid) - 1.0),
            "x0_error_m": float(train.x0_m - case["start_m"]), "acceleration_mps2": float(train.acceleration_mps2),
            "estimated": bool(train.estimated)}


def run_case(case: dict, model: FinderModel, refine: bool = True, train_given: bool = False,
             nominal: dict | None = None, meas: Measurement | None = None, run=twin_runs.run_accel) -> dict:
    """Measure and inspect one case with ``model``; never raises (errors come back). The estimate as
    JSON (a study's results.json). ``nominal``: the scenario the finder is told (default: the
    case's deck with its cars); ``meas``: the case's measured pass where it was measured already
    (measure); ``run``: the finder's twin runs (finder.estimate_pass)."""
    t0 = time.perf_counter()
    try:
        if nominal is None:
            nominal = nominal_scenario(case["deck"], case["cars"])
        if meas is None:
            meas = measure(case, nominal)
        train = (scenario_kinematics(case_scenario(case, nominal)) if train_given else prior_kinematics(case, nominal))
        estimate = estimate_pass(model, meas, train, float(nominal["bridge"]["length_m"]), nominal, refine=refine,
                                 run=run, train_given=train_given)
        est = estimate.to_json()
        est.pop("stations", None)
        return {"case": case, "estimate": est, "kinematics": kinematics_errors(case, estimate.train, meas, nominal),
                "error": None, "wall_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - a failing case is a result of the study
        return {"case": case, "estimate": None, "error": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0}


TOLD_KEYS = ("id", "prior", "category")
"""What a case holds of what the finder is told, and of the case's name, not of its measured pass."""


def same_pass(case: dict) -> str:
    """A key equal for the cases that measure the same pass (they differ only in TOLD_KEYS)."""
    return json.dumps({k: v for k, v in case.items() if k not in TOLD_KEYS}, sort_keys=True)


def run_same_pass(group: list, model: FinderModel, nominal: dict | None = None) -> list:
    """run_case for each of ``group``, cases of one measured pass (same_pass) told different things
    of it: the pass measured once (the twin's run of a pass is the same whatever the finder is
    told), and a twin run that the finder asks for in more than one of them made once
    (finder.once_per_scenario: a run is the same whichever inspection asks for it). Each result's
    wall_s: its inspection and an equal share of the measurement."""
    if len({same_pass(c) for c in group}) != 1:
        raise ValueError("run_same_pass: the cases do not measure one pass")
    t0 = time.perf_counter()
    case = group[0]
    if nominal is None:
        nominal = nominal_scenario(case["deck"], case["cars"])
    try:
        meas = measure(case, nominal)
    except Exception:  # noqa: BLE001 - run_case reports the measurement's error for each case
        meas = None
    share = (time.perf_counter() - t0) / len(group)
    run = once_per_scenario(twin_runs.run_accel)
    results = [run_case(c, model, nominal=nominal, meas=meas, run=run) for c in group]
    for r in results:
        r["wall_s"] += share
    return results
