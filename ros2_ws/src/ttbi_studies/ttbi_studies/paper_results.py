"""The numbers of the paper reproduction: read the sweeps' records and histories, compute every
quantity the report quotes (SI units) and the arrays the figures draw.

One function per figure or study; ``family_results`` gathers one bridge family's, and
``ablation_results`` the contact variants'. Definitions (the RSSI bridge paper, section 4):

- max bridge acceleration: the largest |a| over the seven deck sensors (1/8 points) of a run;
- RSSI effect: the value with the RSSI minus (or over) the smooth rail's at the same speed;
- loaded frequencies: the bridge's first three with the track's mass on the deck
  (``loaded_bridge_frequencies_Hz`` of the summary; the bare-beam 1 / ``bridge_periods_s`` when a
  run has no such key, and ``frequencies_source`` says so);
- critical speed of mode n for a load spacing d: v = d f_n / k (k = 1, 2, 3);
  cancellation speed of mode 1 for d: v = d f_1 / (k - 1/2) (two loads d apart arrive half a
  period apart, k = 1, 2, ...);
- deck acceleration bands and EN 1990 filtered peak: ttbi_studies.bands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import paper_studies as ps
from .bands import deck_acceleration_bands
from .store import ResultStore

MIDSPAN_STATION = "span_4_8"
BAND_STATIONS = ("span_2_8", "span_4_8", "span_6_8")


# ---------------------------------------------------------------------------------------------
# records
# ---------------------------------------------------------------------------------------------

def load_study(sweep) -> list:
    """[(case, record or None)] of a sweep, in case order."""
    records = ResultStore(sweep).load_records(warn=None)
    return [(c, records.get(c.case_id)) for c in sweep.cases]


def ok(rec) -> bool:
    return rec is not None and rec.get("status") == "done" and rec.get("summary") is not None


def max_acc(summary: dict) -> float:
    return max(summary["max_bridge_acc_mps2"].values())


def missing_cases(sweeps: dict) -> dict:
    """study key -> indices of the cases without a finished record."""
    out = {}
    for key, sw in sweeps.items():
        missing = [c.index for c, rec in load_study(sw) if not ok(rec)]
        if missing:
            out[key] = missing
    return out


def loaded_frequencies(summary: dict) -> tuple[list, str]:
    """(first three bridge frequencies (Hz), source): loaded (with the track's mass) when the run
    reports them, else the bare beam's 1 / bridge_periods_s."""
    f = summary.get("loaded_bridge_frequencies_Hz")
    if f and len(f) >= 3:
        return [float(x) for x in f[:3]], "loaded"
    return [1.0 / float(p) for p in summary["bridge_periods_s"][:3]], "bare"


def train_spacings(scenario: dict) -> list:
    """(d (m), harmonic k) pairs of the train's periodic loading, for the critical speeds.

    The axle spacings the paper names (2.5, 5, 7.5, 10 m) with k = 1; the bogie-centre distance
    and the car pitch of the scenario's train with k = 1..3."""
    out = [(d, 1) for d in ps.AXLE_SPACINGS_M]
    veh = scenario.get("vehicle", {})
    car = veh.get("car", {})
    try:
        bogies = float(car["bogie_centre_distance_m"])
        pitch = bogies + float(car["wheelbase_m"]) + float(veh.get("gap_between_cars_m", 5.0))
    except (KeyError, TypeError, ValueError):
        return out
    out += [(round(bogies, 3), k) for k in (1, 2, 3)]
    if veh.get("number_of_cars", 3) > 1:
        out += [(round(pitch, 3), k) for k in (1, 2, 3)]
    return out


def critical_speeds(frequencies_hz, spacings, v_range=(40.0, 200.0)) -> list:
    """Resonance speeds v = d f_n / k (ttbi_bridge.bridge_modes.critical_speeds) of modes 1 and 2 for
    the (d, k) pairs ``spacings``, within v_range (km/h): rows {"mode", "spacing_m", "harmonic",
    "frequency_Hz", "speed_kmh", ...}, by speed."""
    from ttbi_bridge.bridge_modes import critical_speeds as bridge_critical_speeds
    rows = []
    for d, k in spacings:
        rows += bridge_critical_speeds(list(frequencies_hz)[:2], [d], harmonics=(k,))
    keep = [r for r in rows if v_range[0] - 1e-9 <= r["speed_kmh"] <= v_range[1] + 1e-9]
    return sorted(keep, key=lambda r: r["speed_kmh"])


def cancellation_speeds(f1_hz: float, spacing_m: float, v_range=(40.0, 200.0)) -> list:
    """Speeds (km/h) at which two loads ``spacing_m`` apart cancel each other's mode-1 response:
    v = d f1 / (k - 1/2), k = 1, 2, ... (the second load arrives an odd number of half periods later)."""
    out = []
    k = 1
    while True:
        v = 3.6 * spacing_m * f1_hz / (k - 0.5)
        if v < v_range[0]:
            return out
        if v <= v_range[1]:
            out.append(v)
        k += 1


# ---------------------------------------------------------------------------------------------
# histories and bands
# ---------------------------------------------------------------------------------------------

HISTORY_NAMES = {"sample_t_s": "t_s", "bridge_acc_mps2": "acc_mps2", "bridge_disp_m": "disp_m",
                 "interface_force_N": "interface_force_N", "body_acc_mps2": "body_acc_mps2", "step_t_s": "step_t_s",
                 "wheel_force_N": "wheel_force_N", "train_load_N": "train_load_N"}
"""histories.npz key -> the run dict's key (the full histories have them all; ``outputs: sampled``
the sample-rate ones and the train's load: ttbi_studies.sampled)."""


def case_histories(sweep):
    """(case, record, run) of every finished case of a sweep with histories (full or sampled); ``run``
    holds the arrays (HISTORY_NAMES), the train's load per coarse step (``train_load_N``,
    ``train_load_step_s``: computed from the wheel forces for full histories), the station names,
    the summary and the case's parameters."""
    from .sampled import train_load_N
    root = Path(sweep.output_dir)
    for case, rec in load_study(sweep):
        if not ok(rec) or "histories" not in rec.get("files", {}):
            continue
        h = np.load(root / rec["files"]["histories"])
        run = {name: h[key] for key, name in HISTORY_NAMES.items() if key in h.files}
        if "train_load_step_s" in h.files:
            run["train_load_step_s"] = float(h["train_load_step_s"])
        elif "wheel_force_N" in run:
            step = float(case.scenario.get("solver", {}).get("coarse_step_s", 5e-4))
            run["train_load_N"], run["train_load_step_s"] = train_load_N(h, step), step
        run.update(stations=list(rec["summary"]["max_bridge_acc_mps2"]), summary=rec["summary"],
                   parameters=case.parameters)
        yield case, rec, run


def history_runs(sweep) -> dict:
    """label -> histories of the finished cases of a sweep kept with ``outputs: histories`` (or sampled)."""
    return {(case.label or f"{case.parameters}"): run for case, _, run in case_histories(sweep)}


def run_bands(run: dict, frequencies_hz, stations=BAND_STATIONS) -> dict:
    """station -> ttbi_studies.bands.deck_acceleration_bands of one run's deck acceleration."""
    out = {}
    for name in stations:
        if name in run["stations"]:
            j = run["stations"].index(name)
            out[name] = deck_acceleration_bands(run["t_s"], run["acc_mps2"][:, j], frequencies_hz)
    return out


# ---------------------------------------------------------------------------------------------
# Figure 9 (and 10): 140 km/h, RSSI at the quarter point vs smooth
# ---------------------------------------------------------------------------------------------

def fig09_results(sweep, res: dict) -> dict | None:
    """Fill res with Figure 9's numbers (forces, midspan peaks, bands); return the runs for the plots."""
    runs = history_runs(sweep)
    if not runs or not {"rssi_quarter", "smooth"} <= set(runs):
        return None
    freqs, source = loaded_frequencies(runs["smooth"]["summary"])
    res["frequencies_Hz"], res["frequencies_source"] = freqs, source
    fr, fs = runs["rssi_quarter"]["summary"], runs["smooth"]["summary"]
    res["fig09_max_force_rssi_N"] = fr["max_wheel_rail_force_N"]
    res["fig09_max_force_smooth_N"] = fs["max_wheel_rail_force_N"]
    res["fig09_force_increase"] = fr["max_wheel_rail_force_N"] / fs["max_wheel_rail_force_N"] - 1
    res["fig09_static_wheel_load_N"] = fr["static_wheel_load_N"]
    for label, r in runs.items():
        j = r["stations"].index(MIDSPAN_STATION)
        disp, acc, t = r["disp_m"][:, j], r["acc_mps2"][:, j], r["t_s"]
        r["mid_disp_m"], r["mid_acc_mps2"], r["mid_vel_mps"] = disp, acc, np.gradient(disp, t)
        vel_int = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t))])
        res[f"fig09_{label}_mid_disp_m"] = float(np.max(np.abs(disp)))
        res[f"fig09_{label}_mid_vel_mps"] = float(np.max(np.abs(r["mid_vel_mps"])))
        res[f"fig09_{label}_mid_acc_mps2"] = float(np.max(np.abs(acc)))
        res[f"fig09_{label}_vel_check_max_diff_mps"] = float(np.max(np.abs(r["mid_vel_mps"] - vel_int)))
        res[f"fig09_{label}_bands"] = run_bands(r, freqs)
    for q in ("disp_m", "vel_mps", "acc_mps2"):
        res[f"fig09_mid_{q}_ratio"] = res[f"fig09_rssi_quarter_mid_{q}"] / res[f"fig09_smooth_mid_{q}"]
    return runs


# ---------------------------------------------------------------------------------------------
# Figures 11 and 12: the speed x location grid
# ---------------------------------------------------------------------------------------------

GRID_KEYS = {"force_N": "max_wheel_rail_force_N", "interface_N": "max_interface_force_N",
             "interface_train_N": "max_interface_force_train_N", "local_N": "max_local_interface_force_N",
             "local_train_N": "max_local_interface_force_train_N"}


def grid_data(grid_sweep, smooth_sweep) -> dict:
    """Arrays over (location, speed) of the grid and over speed of the smooth rail."""
    cases = load_study(grid_sweep)
    speeds = sorted({c.parameters["vehicle.speed_kmh"] for c, _ in cases})
    places = sorted({c.parameters[f"{ps.RSSI}.position_m"] for c, _ in cases})
    shape = (len(places), len(speeds))
    g = {"speeds_kmh": speeds, "places_m": places, "acc_mps2": np.full(shape, np.nan),
         "acc_station": np.full(shape, "", dtype=object), "summary": None}
    g.update({k: np.full(shape, np.nan) for k in GRID_KEYS})
    for c, rec in cases:
        if not ok(rec):
            continue
        s = rec["summary"]
        i, j = places.index(c.parameters[f"{ps.RSSI}.position_m"]), speeds.index(c.parameters["vehicle.speed_kmh"])
        g["acc_mps2"][i, j] = max_acc(s)
        g["acc_station"][i, j] = max(s["max_bridge_acc_mps2"], key=s["max_bridge_acc_mps2"].get)
        for k, key in GRID_KEYS.items():
            g[k][i, j] = s.get(key, np.nan)
        g["summary"] = s
    g["smooth_acc_mps2"] = np.full(len(speeds), np.nan)
    g.update({f"smooth_{k}": np.full(len(speeds), np.nan) for k in GRID_KEYS})
    for c, rec in load_study(smooth_sweep):
        if ok(rec) and c.parameters["vehicle.speed_kmh"] in speeds:
            j = speeds.index(c.parameters["vehicle.speed_kmh"])
            g["smooth_acc_mps2"][j] = max_acc(rec["summary"])
            for k, key in GRID_KEYS.items():
                g[f"smooth_{k}"][j] = rec["summary"].get(key, np.nan)
    return g


def _argmax2(a):
    i, j = np.unravel_index(np.nanargmax(a), a.shape)
    return int(i), int(j)


def fig11_results(g: dict, res: dict) -> None:
    """Where the largest acceleration and the largest RSSI effect are; the effect by place and speed."""
    acc = g["acc_mps2"]
    if not np.isfinite(acc).any():
        return
    places, speeds = g["places_m"], g["speeds_kmh"]
    i, j = _argmax2(acc)
    res.update(fig11_max_acc_mps2=float(acc[i, j]), fig11_max_acc_place_m=float(places[i]),
               fig11_max_acc_speed_kmh=float(speeds[j]), fig11_max_acc_station=str(g["acc_station"][i, j]))
    if not np.isfinite(g["smooth_acc_mps2"]).all():
        return
    effect = acc - g["smooth_acc_mps2"][None, :]
    i, j = _argmax2(effect)
    res.update(fig11_effect_max_mps2=float(effect[i, j]), fig11_effect_max_place_m=float(places[i]),
               fig11_effect_max_speed_kmh=float(speeds[j]))
    res["fig11_smooth_acc_mps2"] = {f"{v:g}": float(a) for v, a in zip(speeds, g["smooth_acc_mps2"])}
    res["fig11_effect_mean_by_place_mps2"] = {f"{p:g}": float(np.nanmean(effect[k])) for k, p in enumerate(places)}
    res["fig11_effect_mean_by_speed_mps2"] = {f"{v:g}": float(np.nanmean(effect[:, k])) for k, v in enumerate(speeds)}
    res["fig11_force_mean_by_speed_N"] = {f"{v:g}": float(np.nanmean(g["force_N"][:, k])) for k, v in enumerate(speeds)}
    interior = {places[k]: float(np.nanmean(effect[k])) for k, p in enumerate(places) if 0 < p < ps.SPAN_M}
    if interior:
        res["fig11_least_effect_interior_place_m"] = float(min(interior, key=interior.get))
        res["fig11_most_effect_interior_place_m"] = float(max(interior, key=interior.get))
    at180 = [k for k, v in enumerate(speeds) if abs(v - 180.0) < 1e-9]
    if at180:
        col = effect[:, at180[0]]
        res["fig11_effect_at_180_by_place_mps2"] = {f"{p:g}": float(col[k]) for k, p in enumerate(places)}
    if len(speeds) >= 3:
        means = np.array([np.nanmean(effect[:, k]) for k in range(len(speeds))])
        res["fig11_effect_speed_correlation"] = float(np.corrcoef(np.asarray(speeds, float), means)[0, 1])


def fig12_results(g: dict, res: dict) -> None:
    """The interface force's increase over the smooth rail: deck total, train part, local connection."""
    for key, name in (("interface_N", "total"), ("interface_train_N", "train"), ("local_N", "local"),
                      ("local_train_N", "local_train")):
        f, s = g[key], g[f"smooth_{key}"]
        if not (np.isfinite(f).any() and np.isfinite(s).all()):
            continue
        inc = f / s[None, :] - 1
        i, j = _argmax2(inc)
        res[f"fig12_{name}_increase_max"] = float(inc[i, j])
        res[f"fig12_{name}_increase_place_m"] = float(g["places_m"][i])
        res[f"fig12_{name}_increase_speed_kmh"] = float(g["speeds_kmh"][j])
        res[f"fig12_{name}_max_N"] = float(np.nanmax(f))
        by_place = {f"{p:g}": float(np.nanmean(f[k])) for k, p in enumerate(g["places_m"])}
        res[f"fig12_{name}_mean_by_place_N"] = by_place
        res[f"fig12_{name}_largest_place_m"] = float(max(by_place, key=by_place.get))
    s = g["summary"] or {}
    res["fig12_track_weight_on_bridge_N"] = s.get("track_weight_on_bridge_N")


# ---------------------------------------------------------------------------------------------
# Figures 13 and 14: RSSI size
# ---------------------------------------------------------------------------------------------

def size_data(sweep, path_key: str, extra_keys=()) -> dict:
    """Per case of a size sweep: the varied value, max force, max acc (all stations, midspan)."""
    rows, smooth = [], None
    for c, rec in load_study(sweep):
        if not ok(rec):
            continue
        s = rec["summary"]
        row = {"force_N": s["max_wheel_rail_force_N"], "acc_mps2": max_acc(s),
               "acc_mid_mps2": s["max_bridge_acc_mps2"][MIDSPAN_STATION]}
        row.update({k: s.get(k) for k in extra_keys})
        if c.label == "smooth":
            smooth = row
        elif path_key in c.parameters:
            rows.append({"value": c.parameters[path_key], "label": c.label, **row})
        else:                                          # Figure 9's pair inside an ablation sweep
            rows.append({"value": None, "label": c.label, **row})
    named = {r["label"]: r for r in rows if r["value"] is None}
    rows = sorted((r for r in rows if r["value"] is not None), key=lambda r: r["value"])
    return {"rows": rows, "smooth": smooth, "named": named}


def closest(rows, value):
    """The row whose value is ``value`` (to 1e-9), or None."""
    hits = [r for r in rows if abs(r["value"] - value) < 1e-9]
    return hits[0] if hits else None


def fig13_results(d13: dict, res: dict) -> None:
    rows = d13["rows"]
    if not rows:
        return
    k = int(np.argmax([r["force_N"] for r in rows]))
    res["fig13_peak_force_length_m"] = rows[k]["value"]
    res["fig13_peak_force_N"] = rows[k]["force_N"]
    res["fig13_force_by_length_N"] = {f"{r['value']:g}": r["force_N"] for r in rows}
    res["fig13_acc_by_length_mps2"] = {f"{r['value']:g}": r["acc_mps2"] for r in rows}
    res["fig13_peak_acc_length_m"] = rows[int(np.argmax([r["acc_mps2"] for r in rows]))]["value"]
    res["fig13_force_longest_N"], res["fig13_length_longest_m"] = rows[-1]["force_N"], rows[-1]["value"]
    res["fig13_force_shortest_N"] = rows[0]["force_N"]


def fig14_results(d14: dict, res: dict) -> None:
    if d14["smooth"] is not None:
        res["fig14_force_smooth_N"] = d14["smooth"]["force_N"]
        res["fig14_acc_smooth_mps2"] = d14["smooth"]["acc_mps2"]
        res["fig14_acc_mid_smooth_mps2"] = d14["smooth"]["acc_mid_mps2"]
    for name, amp in (("cavity", -0.0008), ("bulge", 0.0008), ("zero", 0.0)):
        r = closest(d14["rows"], amp)
        if r is not None:
            res[f"fig14_force_{name}_N"] = r["force_N"]
            res[f"fig14_acc_{name}_mps2"] = r["acc_mps2"]
            res[f"fig14_acc_mid_{name}_mps2"] = r["acc_mid_mps2"]


def fig14_bands(sweep, res: dict) -> None:
    """Band split at midspan of Figure 14's smooth, -0.8 mm and +0.8 mm runs (the 100 km/h cases)."""
    runs = history_runs(sweep)
    if not runs:
        return
    freqs, _ = loaded_frequencies(next(iter(runs.values()))["summary"])
    for label, r in runs.items():
        amp = r["parameters"].get(f"{ps.RSSI}.amplitude_m")
        name = "smooth" if label == "smooth" else {-0.0008: "cavity", 0.0008: "bulge", 0.0: "zero"}.get(amp)
        if name:
            res[f"fig14_{name}_bands"] = run_bands(r, freqs)


# ---------------------------------------------------------------------------------------------
# one family; the ablation
# ---------------------------------------------------------------------------------------------

def family_results(family, sweeps: dict) -> tuple[dict, dict]:
    """(results, data) of one bridge family from its sweeps (keys without the family prefix)."""
    res: dict = {"title": family.title, "base": family.base}
    data: dict = {"fig09": fig09_results(sweeps["fig09"], res)}
    g = grid_data(sweeps["grid"], sweeps["grid_smooth"])
    data["grid"] = g
    s = g["summary"] or (data["fig09"] or {}).get("smooth", {}).get("summary")
    if s:
        freqs, source = loaded_frequencies(s)
        res.setdefault("frequencies_Hz", freqs)
        res.setdefault("frequencies_source", source)
        res["periods_s"] = s["bridge_periods_s"]
        res["bare_frequencies_Hz"] = [1.0 / p for p in s["bridge_periods_s"][:3]]
        spacings = train_spacings(sweeps["grid"].cases[0].scenario)
        res["critical_speeds"] = critical_speeds(res["frequencies_Hz"], spacings)
        res["critical_speeds_bare"] = critical_speeds(res["bare_frequencies_Hz"], spacings)
        res["cancellation_speeds_2_5m_kmh"] = cancellation_speeds(res["frequencies_Hz"][0], 2.5)
    fig11_results(g, res)
    fig12_results(g, res)
    d13 = size_data(sweeps["fig13"], f"{ps.RSSI}.length_m")
    d14 = size_data(sweeps["fig14"], f"{ps.RSSI}.amplitude_m")
    d13["smooth"] = d14["smooth"]
    data["fig13"], data["fig14"] = d13, d14
    fig13_results(d13, res)
    fig14_results(d14, res)
    fig14_bands(sweeps["fig14"], res)
    return res, data


def _variant_numbers(d: dict, fig09_pair) -> dict:
    """force increase at 140 km/h L/4 and the 100 km/h smooth / cavity / bulge forces of one variant."""
    out = {"amplitude_m": [r["value"] for r in d["rows"]], "force_by_amplitude_N": [r["force_N"] for r in d["rows"]]}
    if fig09_pair and all(fig09_pair):
        out["fig09_force_rssi_N"], out["fig09_force_smooth_N"] = fig09_pair
        out["fig09_force_increase"] = fig09_pair[0] / fig09_pair[1] - 1
    if d["smooth"] is not None:
        out["fig14_force_smooth_N"] = d["smooth"]["force_N"]
    for name, amp in (("cavity", -0.0008), ("bulge", 0.0008)):
        r = closest(d["rows"], amp)
        if r is not None:
            out[f"fig14_force_{name}_N"] = r["force_N"]
    return out


def lowpass_peak_N(run: dict, cutoff_hz: float) -> float:
    """Largest wheel-rail force of a run with the contact force low-pass filtered at ``cutoff_hz``
    (variant (d)): ttbi_contact.assessment.force_filter, the definition behind ``contact.reported_force_lowpass_Hz``."""
    from ttbi_contact.assessment.force_filter import max_lowpass_force_N
    return max_lowpass_force_N(run["step_t_s"], run["wheel_force_N"], cutoff_hz)


def variant_d(fam_sweeps: dict) -> dict:
    """Variant (d) from (a)'s runs (Figure 9's pair and Figure 14's sweep, histories kept):
    {"d500": numbers, "d1000": numbers} (empty when the histories or the filter are missing)."""
    try:
        from ttbi_contact.assessment.force_filter import max_lowpass_force_N  # noqa: F401
    except ImportError:
        return {}
    r09, r14 = history_runs(fam_sweeps["fig09"]), history_runs(fam_sweeps["fig14"])
    if not r09 and not r14:
        return {}
    out = {}
    for fc in ps.LOWPASS_HZ:
        rows = [{"value": r["parameters"][f"{ps.RSSI}.amplitude_m"], "force_N": lowpass_peak_N(r, fc)}
                for k, r in r14.items() if k != "smooth"]
        smooth = {"force_N": lowpass_peak_N(r14["smooth"], fc)} if "smooth" in r14 else None
        d = {"rows": sorted(rows, key=lambda r: r["value"]), "smooth": smooth}
        pair = tuple(lowpass_peak_N(r09[k], fc) if k in r09 else None for k in ("rssi_quarter", "smooth"))
        out[f"d{fc:g}"] = _variant_numbers(d, pair)
    return out


def ablation_results(fam_sweeps: dict) -> dict:
    """variant -> numbers of one family: (a) from the family's own fig09 / fig14, (b) and (c) from their
    ablation sweeps, (d) from (a)'s histories filtered at 500 Hz and 1 kHz."""
    out = {}
    d14 = size_data(fam_sweeps["fig14"], f"{ps.RSSI}.amplitude_m")
    pair = [None, None]
    for c, rec in load_study(fam_sweeps["fig09"]):
        if ok(rec):
            pair[0 if c.label == "rssi_quarter" else 1] = rec["summary"]["max_wheel_rail_force_N"]
    out["a"] = _variant_numbers(d14, pair)
    for v in ps.VARIANTS:
        sw = fam_sweeps.get(f"ablation_{v}")
        if sw is None:
            continue
        d = size_data(sw, f"{ps.RSSI}.amplitude_m")
        named = d["named"]
        pair = [named.get(k, {}).get("force_N") for k in ("fig09_rssi_quarter", "fig09_smooth")]
        out[v] = _variant_numbers(d, pair)
    out.update(variant_d(fam_sweeps))
    return out
