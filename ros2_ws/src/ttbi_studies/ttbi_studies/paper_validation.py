"""Figure 8 of the RSSI bridge paper (section 3.2): the two validation cases against their reference.

Case 1 ``sprung_mass_biggs`` (a sprung mass crossing a simply supported beam, smooth rail) and
case 2 ``sprung_mass_sinusoidal`` (the same over a sinusoidal rail profile), run by the simulator
through the sweep machinery, beside the independent modal reference
ttbi_studies.sprung_mass_reference (30 beam modes; the same comparison as
tests/test_verification_models.py): midspan deflection and the mass's acceleration over time, and
their largest differences relative to the reference's peak.
"""

from __future__ import annotations

import functools
import json

import numpy as np

from .paper_results import history_runs
from .sprung_mass_reference import moving_sprung_mass_reference

REFERENCE_MODES = 30


def _reference(scenario: dict) -> dict:
    """The modal reference for a bundled sprung-mass scenario (smooth or one sinusoid), computed once
    per scenario in a process (a rewrite of the report, e.g. a rerun, does not solve it again)."""
    return _reference_of(json.dumps(scenario, sort_keys=True, default=str))


@functools.lru_cache(maxsize=4)
def _reference_of(scenario_json: str) -> dict:
    scenario = json.loads(scenario_json)
    v, br = scenario["vehicle"], scenario["bridge"]
    EI = br["youngs_modulus_Pa"] * br["second_moment_m4"]
    m = br["area_m2"] * br["density_kg_per_m3"]
    profile = None
    waves = (scenario.get("irregularities") or {}).get("sinusoids") or []
    if waves:
        a, lam = waves[0]["amplitude_m"], waves[0]["wavelength_m"]

        def profile(x):
            return a * np.sin(2 * np.pi * np.asarray(x) / lam)
    return moving_sprung_mass_reference(br["length_m"], EI, m, v["mass_kg"], v["stiffness_N_per_m"],
                                        v["speed_kmh"] / 3.6, n_modes=REFERENCE_MODES, profile=profile, n_out=4001)


def fig08_results(sweeps: dict, res: dict) -> dict:
    """label -> {t_s, disp_m, acc_mps2, ref: {...}} for Figure 8; fills res['fig08'] with the peaks
    and the largest differences (relative to the reference's peak)."""
    data, out = {}, {}
    for key in ("fig08_biggs", "fig08_sinusoidal"):
        sw = sweeps.get(key)
        runs = history_runs(sw) if sw is not None else None
        if not runs:
            continue
        label, run = next(iter(runs.items()))
        ref = _reference(sw.cases[0].scenario)
        t = run["t_s"]
        disp = run["disp_m"][:, 0]
        acc = run["body_acc_mps2"][:, 0]
        on = t <= ref["t"][-1]
        w_ref = np.interp(t[on], ref["t"], ref["midspan_w"])
        a_ref = np.interp(t[on], ref["t"], ref["mass_acc"])
        peak_w, peak_a = float(np.max(np.abs(ref["midspan_w"]))), float(np.max(np.abs(ref["mass_acc"])))
        out[label] = {"peak_disp_m": float(np.max(np.abs(disp[on]))), "peak_disp_ref_m": peak_w,
                      "peak_acc_mps2": float(np.max(np.abs(acc[on]))), "peak_acc_ref_mps2": peak_a,
                      "max_disp_diff_rel": float(np.max(np.abs(disp[on] - w_ref)) / peak_w),
                      "max_acc_diff_rel": float(np.max(np.abs(acc[on] - a_ref)) / peak_a)}
        data[label] = {"t_s": t, "disp_m": disp, "acc_mps2": acc, "ref": ref}
    res["fig08"] = out
    return data

