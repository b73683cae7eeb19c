"""The computed quantities behind the findings where the model and the paper differ: F10 (which
modes the RSSI excites), F11a/b (mode 2 and the RSSI's place), F11c (the RSSI's effect against
speed) and F12 (the ballast-deck interface force). ttbi_studies.paper_findings turns them into
verdicts and reasons; every number here comes from runs of one bridge family.

The RSSI's part of a run (ttbi_studies.rssi_response) is the run with the RSSI minus the smooth run
at the same speed: for the train's load on the rail (the sum of the wheel-rail forces, as its mean
over each coarse step: ttbi_studies.sampled) and for the deck accelerations. Per case:

- ``raw_N``: the raw peak wheel-rail force with the RSSI minus the smooth one (summaries);
- ``lowpass_N``: the largest change of the train's load after the low-pass at FORCE_BAND_HZ (the
  band the deck passes: ``part_share_below_band`` says how much of the deck part's energy lies
  below it);
- ``impulse_Ns``: the largest unloading impulse of the load change (a wheel dropping into the
  cavity takes that much momentum out of the rail before it strikes the far flank);
- ``effect_mps2``: the largest deck acceleration (seven stations) with the RSSI minus the smooth
  run's (the paper's measure, Figure 11); ``part_mps2``: the largest |RSSI part| of the deck
  accelerations; ``part_f50_Hz`` / ``part_f95_Hz``: the frequencies below which 50 / 95 % of the
  deck part's energy lies (at its largest station).

Bands (ttbi_studies.bands) are those of the loaded bridge: quasi-static, mode 1, mode 2 (from
sqrt(f1 f2) to sqrt(f2 f3)), higher.
"""

from __future__ import annotations

import math

import numpy as np

from . import paper_studies as ps
from .bands import BANDS, deck_acceleration_bands
from .paper_results import BAND_STATIONS, case_histories, load_study, loaded_frequencies, max_acc, ok
from .rssi_response import (band_limited_peak_N, deck_part_mps2, energy_quantile_Hz, energy_share_below,
                            force_change_N, largest_lobe_impulse_Ns)

FORCE_BAND_HZ = 150.0
"""Cut-off (Hz) of the band-limited force change: the band the deck passes the RSSI's force change
in (most of the RSSI part's deck energy lies below it: ``f11c_part_share_below_band_min`` gives the
least share over the grid's cases, ``f11c_part_f95_Hz_max`` the highest 95 % point)."""
CASE_KEYS = ("raw_N", "lowpass_N", "impulse_Ns", "effect_mps2", "part_mps2")


def _corr(x, y) -> float | None:
    """Pearson correlation of the finite pairs; None for fewer than 3 or no spread."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.std(x[keep]) == 0.0 or np.std(y[keep]) == 0.0:
        return None
    return float(np.corrcoef(x[keep], y[keep])[0, 1])


def rssi_case_numbers(run: dict, smooth: dict) -> dict:
    """The per-case quantities of the module doc, from a run with the RSSI and the smooth run."""
    change = force_change_N(run["train_load_N"], smooth["train_load_N"])
    step = run["train_load_step_s"]
    part = deck_part_mps2(run["acc_mps2"], smooth["acc_mps2"])
    j = int(np.argmax(np.max(np.abs(part), axis=0)))
    dt = float(np.mean(np.diff(run["t_s"])))
    s, s0 = run["summary"], smooth["summary"]
    return {"raw_N": s["max_wheel_rail_force_N"] - s0["max_wheel_rail_force_N"],
            "lowpass_N": band_limited_peak_N(change, step, FORCE_BAND_HZ),
            "impulse_Ns": largest_lobe_impulse_Ns(change, step, -1),
            "effect_mps2": max_acc(s) - max_acc(s0), "part_mps2": float(np.max(np.abs(part))),
            "part_station": run["stations"][j],
            "part_share_below_band": energy_share_below(part[:, j], dt, FORCE_BAND_HZ),
            "part_f50_Hz": energy_quantile_Hz(part[:, j], dt, 0.5),
            "part_f95_Hz": energy_quantile_Hz(part[:, j], dt, 0.95)}


def _by_speed(sweep) -> dict:
    return {float(c.parameters["vehicle.speed_kmh"]): run for c, _, run in case_histories(sweep)}


def part_bands(run: dict, smooth: dict, frequencies_hz, stations=None) -> dict:
    """station -> band split (ttbi_studies.bands) of the RSSI part of the deck record."""
    part = deck_part_mps2(run["acc_mps2"], smooth["acc_mps2"])
    t = np.asarray(run["t_s"], dtype=float)[:part.shape[0]]
    out = {}
    for j, name in enumerate(run["stations"]):
        if stations is None or name in stations:
            out[name] = deck_acceleration_bands(t, part[:, j], frequencies_hz)
    return out


def higher_energy_share(run: dict, smooth: dict, frequencies_hz) -> float:
    """Share of the RSSI part's energy above sqrt(f2 f3), the lower edge of the highest band, at the
    station where the part is largest."""
    part = deck_part_mps2(run["acc_mps2"], smooth["acc_mps2"])
    j = int(np.argmax(np.max(np.abs(part), axis=0)))
    dt = float(np.mean(np.diff(run["t_s"])))
    f = list(frequencies_hz)
    return 1.0 - energy_share_below(part[:, j], dt, math.sqrt(f[1] * f[2]))


def band_maxima(bands: dict) -> dict:
    """band -> the largest band peak over the stations of a band split (and 'raw')."""
    out = {b: max(v["peak_mps2"][b] for v in bands.values()) for b in BANDS}
    out["raw"] = max(v["raw_peak_mps2"] for v in bands.values())
    return out


# ---------------------------------------------------------------------------------------------
# F10: the RSSI's part at 140 km/h, RSSI at L/4
# ---------------------------------------------------------------------------------------------

def f10_results(fig09_runs: dict | None, res: dict) -> None:
    """The band split of the RSSI part of Figure 9's pair: res['fig09_part_bands'] (per station),
    ``fig09_part_band_max_mps2`` and the smooth run's (``fig09_smooth_band_max_mps2``), the share of
    the part's energy in the highest band (``fig09_part_higher_share``, higher_energy_share) and the
    deck band it occupies (``fig09_part_f50_Hz``, ``fig09_part_f95_Hz``)."""
    if not fig09_runs or not {"rssi_quarter", "smooth"} <= set(fig09_runs):
        return
    run, smooth = fig09_runs["rssi_quarter"], fig09_runs["smooth"]
    freqs = res["frequencies_Hz"]
    bands = part_bands(run, smooth, freqs, BAND_STATIONS)
    res["fig09_part_bands"] = bands
    part = band_maxima(bands)
    res["fig09_part_band_max_mps2"] = part
    res["fig09_smooth_band_max_mps2"] = band_maxima(res["fig09_smooth_bands"])
    res["fig09_part_higher_share"] = higher_energy_share(run, smooth, freqs)
    numbers = rssi_case_numbers(run, smooth)
    res["fig09_part_f50_Hz"], res["fig09_part_f95_Hz"] = numbers["part_f50_Hz"], numbers["part_f95_Hz"]


# ---------------------------------------------------------------------------------------------
# F11a/b: the mode-2 studies
# ---------------------------------------------------------------------------------------------

def mode2_results(sweep, res: dict, key: str) -> dict | None:
    """res[key] of a mode-2 study (paper_studies ``mode2`` / ``mode2_paper_f2``): the speed, the
    loaded frequencies, per RSSI place the effect on the peak and the band maxima of the RSSI
    part, the smooth run's peak and band maxima, and the location pattern: where the effect on the
    peak and the part's mode-2 band are largest and least, the correlation of the mode-2 band with
    |phi_2(x)| = |sin(2 pi x / L)|, the mode-2 part over the smooth peak and the share of the part's
    energy in the higher band (higher_energy_share, mean over the places)."""
    runs = {"smooth" if c.label == "smooth" else float(c.parameters[f"{ps.RSSI}.position_m"]): run
            for c, _, run in case_histories(sweep)}
    smooth = runs.pop("smooth", None)
    if smooth is None or not runs:
        return None
    freqs, _ = loaded_frequencies(smooth["summary"])
    smooth_bands = band_maxima({n: deck_acceleration_bands(smooth["t_s"], smooth["acc_mps2"][:, j], freqs)
                                for j, n in enumerate(smooth["stations"])})
    by_place = {}
    for place, run in sorted(runs.items()):
        part = band_maxima(part_bands(run, smooth, freqs))
        by_place[f"{place:g}"] = {"effect_mps2": max_acc(run["summary"]) - max_acc(smooth["summary"]),
                                  "part_band_max_mps2": part, "higher_share": higher_energy_share(run, smooth, freqs)}
    places = [float(p) for p in by_place]
    mode2 = [by_place[f"{p:g}"]["part_band_max_mps2"]["mode_2"] for p in places]
    effect = [by_place[f"{p:g}"]["effect_mps2"] for p in places]
    shape = [abs(math.sin(2.0 * math.pi * p / ps.SPAN_M)) for p in places]
    out = {"speed_kmh": float(sweep.cases[0].scenario["vehicle"]["speed_kmh"]),
           "frequencies_Hz": freqs, "by_place": by_place, "smooth_peak_mps2": max_acc(smooth["summary"]),
           "smooth_band_max_mps2": smooth_bands,
           "effect_max_place_m": places[int(np.argmax(effect))], "effect_min_place_m": places[int(np.argmin(effect))],
           "mode2_max_place_m": places[int(np.argmax(mode2))], "mode2_min_place_m": places[int(np.argmin(mode2))],
           "mode2_shape_correlation": _corr(mode2, shape),
           "mode2_part_max_mps2": float(max(mode2)),
           "mode2_part_over_peak": float(max(mode2)) / max_acc(smooth["summary"]),
           "higher_share_of_part": float(np.mean([v["higher_share"] for v in by_place.values()]))}
    res[key] = out
    return out


# ---------------------------------------------------------------------------------------------
# F11c: the RSSI's effect against speed
# ---------------------------------------------------------------------------------------------

def _spread(ratios) -> float | None:
    """max / min of the positive finite values (None for fewer than 2)."""
    r = np.asarray([x for x in ratios if x is not None and np.isfinite(x) and x > 0], dtype=float)
    return float(r.max() / r.min()) if r.size >= 2 else None


def f11c_results(grid_sweep, smooth_sweep, length_sweep, res: dict) -> dict | None:
    """Over the grid: each case's numbers (module doc) as arrays over (place, speed) in
    res['f11c_grid']; the correlations over all cases of the deck part and of the effect with the
    band-limited and with the raw force change (``f11c_corr_*``); at each place, the correlation
    over the speeds of the deck part with each (``f11c_place_corr_part_lowpass`` / ``_raw``, their
    least and largest over the places) and how much the deck part per kN of each varies over the
    speeds (``f11c_ratio_spread_lowpass`` / ``_raw``: the largest max / min over the places); the means over the places by speed
    (``f11c_mean_by_speed``); the deck band (``f11c_part_share_below_band_min``,
    ``f11c_part_f50_Hz_median``, ``f11c_part_f95_Hz_max``). Over the RSSI lengths at L/4 (the grid's
    60 mm and ``speed_length``'s): the numbers by speed and each length's correlation of the effect
    with speed and speed of the largest effect (``f11c_by_length``)."""
    smooth = _by_speed(smooth_sweep)
    cases = {}
    for c, _, run in case_histories(grid_sweep):
        v = float(c.parameters["vehicle.speed_kmh"])
        if v in smooth:
            cases[(float(c.parameters[f"{ps.RSSI}.position_m"]), v)] = rssi_case_numbers(run, smooth[v])
    if not cases:
        return None
    places = sorted({p for p, _ in cases})
    speeds = sorted({v for _, v in cases})
    grid = {"places_m": places, "speeds_kmh": speeds}
    for k in CASE_KEYS:
        grid[k] = [[cases[(p, v)][k] if (p, v) in cases else None for v in speeds] for p in places]
    res["f11c_grid"] = grid
    res["f11c_force_band_Hz"] = FORCE_BAND_HZ
    rows = list(cases.values())
    col = {k: [r[k] for r in rows] for k in CASE_KEYS}
    for what in ("part_mps2", "effect_mps2"):
        for force in ("lowpass_N", "raw_N"):
            res[f"f11c_corr_{what.split('_')[0]}_{force.split('_')[0]}"] = _corr(col[what], col[force])
    for force in ("lowpass_N", "raw_N"):
        name = force.split("_")[0]
        spreads = [_spread([cases[(p, v)]["part_mps2"] / cases[(p, v)][force] for v in speeds if (p, v) in cases])
                   for p in places]
        spreads = [x for x in spreads if x is not None]
        res[f"f11c_ratio_spread_{name}"] = max(spreads) if spreads else None
        by_place = {f"{p:g}": _corr([cases[(p, v)][force] for v in speeds if (p, v) in cases],
                                    [cases[(p, v)]["part_mps2"] for v in speeds if (p, v) in cases]) for p in places}
        res[f"f11c_place_corr_part_{name}"] = by_place
        found = [c for c in by_place.values() if c is not None]
        res[f"f11c_place_corr_part_{name}_min"] = min(found) if found else None
        res[f"f11c_place_corr_part_{name}_max"] = max(found) if found else None
    res["f11c_part_per_kN_lowpass_median"] = float(np.median([r["part_mps2"] / r["lowpass_N"] * 1e3 for r in rows]))
    res["f11c_mean_by_speed"] = {f"{v:g}": {k: float(np.mean([cases[(p, v)][k] for p in places if (p, v) in cases]))
                                            for k in CASE_KEYS} for v in speeds}
    res["f11c_part_share_below_band_min"] = float(min(r["part_share_below_band"] for r in rows))
    res["f11c_part_f50_Hz_median"] = float(np.median([r["part_f50_Hz"] for r in rows]))
    res["f11c_part_f95_Hz_max"] = float(max(r["part_f95_Hz"] for r in rows))
    by_length = {}
    base_len = float(grid_sweep.cases[0].scenario["irregularities"]["rssi"][0]["length_m"])
    at = {v: cases[(ps.F11C_PLACE_M, v)] for v in speeds if (ps.F11C_PLACE_M, v) in cases}
    if at:
        by_length[f"{base_len:g}"] = at
    for c, _, run in case_histories(length_sweep):
        v = float(c.parameters["vehicle.speed_kmh"])
        if v in smooth:
            by_length.setdefault(f"{float(c.parameters[f'{ps.RSSI}.length_m']):g}", {})[v] = rssi_case_numbers(run, smooth[v])
    out = {}
    for length, rows_v in sorted(by_length.items(), key=lambda kv: float(kv[0])):
        vs = sorted(rows_v)
        eff = [rows_v[v]["effect_mps2"] for v in vs]
        out[length] = {"speeds_kmh": vs, **{k: [rows_v[v][k] for v in vs] for k in CASE_KEYS},
                       "effect_speed_correlation": _corr(vs, eff), "effect_peak_speed_kmh": vs[int(np.argmax(eff))],
                       "lowpass_peak_speed_kmh": vs[int(np.argmax([rows_v[v]["lowpass_N"] for v in vs]))]}
    res["f11c_by_length"] = out
    res["f11c_base_length_m"] = base_len
    return grid


# ---------------------------------------------------------------------------------------------
# F12: the ballast-deck interface force
# ---------------------------------------------------------------------------------------------

F12_DEFINITIONS = {
    "total": "deck total incl. the track's weight",
    "train": "deck total, train-induced",
    "train_en1990": "deck total, train-induced, low-passed at the EN 1990 cut-off",
    "local": "largest single connection, total",
    "local_train": "largest single connection, train-induced",
    "local_train_interior": "largest connection without the two over the bridge ends, train-induced",
    "midspan_train": "the connection at midspan, train-induced",
}
"""The interface-force definitions compared with the paper's +15 %, over the grid."""


def _midspan_index(x_m) -> int:
    return int(np.argmin(np.abs(np.asarray(x_m, dtype=float) - ps.MIDSPAN_M)))


def interface_values(summary: dict, run: dict | None, cutoff_hz: float | None) -> dict:
    """definition (F12_DEFINITIONS) -> the run's largest interface force (N) by it; the low-passed
    deck total needs the sampled ``interface_force_N`` record (None without it)."""
    local = np.asarray(summary["local_interface_force_max_train_N"], dtype=float)
    out = {"total": summary["max_interface_force_N"], "train": summary["max_interface_force_train_N"],
           "local": summary["max_local_interface_force_N"], "local_train": summary["max_local_interface_force_train_N"],
           "local_train_interior": float(local[1:-1].max()),
           "midspan_train": float(local[_midspan_index(summary["interface_connection_x_m"])]),
           "train_en1990": None}
    if run is not None and "interface_force_N" in run and cutoff_hz:
        from ttbi_contact.assessment.en1990 import en1990_filter
        t = np.asarray(run["t_s"], dtype=float)
        train = np.asarray(run["interface_force_N"], dtype=float) - summary["track_weight_on_bridge_N"]
        out["train_en1990"] = float(np.max(en1990_filter(train, 1.0 / float(np.mean(np.diff(t))), cutoff_hz)))
    return out


def connection_profile(summary: dict) -> dict:
    """The largest train-induced force per connection of a run (``force_N``, at ``x_m``), the
    ratio of the larger end connection to the midspan one, and where the largest is."""
    x = np.asarray(summary["interface_connection_x_m"], dtype=float)
    f = np.asarray(summary["local_interface_force_max_train_N"], dtype=float)
    return {"x_m": x.tolist(), "force_N": f.tolist(), "end_over_midspan": float(max(f[0], f[-1]) / f[_midspan_index(x)]),
            "largest_x_m": float(x[int(np.argmax(f))])}


def f12_results(grid_sweep, smooth_sweep, ablation_sweep, res: dict) -> None:
    """Per definition (F12_DEFINITIONS): the largest increase over the smooth rail at the same speed
    over the grid, and where (``f12_definitions``); the smooth runs' connection profiles by speed
    and their end / midspan ratios (``f12_smooth_end_over_midspan``); where the largest connection
    force of the grid acts (``fig12_local_force_position_m``); the ablation (``f12_ablation``): per
    model variant the smooth profile, and per RSSI case the largest train-induced connection force's
    increase, its place, and the deck total's train-induced increase."""
    freqs = res.get("frequencies_Hz")
    cutoff = None
    if freqs:
        from ttbi_contact.assessment.en1990 import en1990_cutoff_hz
        cutoff = en1990_cutoff_hz(freqs[0], freqs[2])
    smooth_runs = {float(c.parameters["vehicle.speed_kmh"]): (run["summary"], run) for c, _, run in
                   case_histories(smooth_sweep)}
    for c, rec in load_study(smooth_sweep):                     # summaries without histories (older runs)
        v = float(c.parameters["vehicle.speed_kmh"])
        if ok(rec) and v not in smooth_runs:
            smooth_runs[v] = (rec["summary"], None)
    if not smooth_runs:
        return
    smooth_values = {v: interface_values(s, run, cutoff) for v, (s, run) in smooth_runs.items()}
    runs = {(float(c.parameters[f"{ps.RSSI}.position_m"]), float(c.parameters["vehicle.speed_kmh"])): run
            for c, _, run in case_histories(grid_sweep)}
    best = {d: None for d in F12_DEFINITIONS}
    largest = None
    for c, rec in load_study(grid_sweep):
        if not ok(rec):
            continue
        p, v = float(c.parameters[f"{ps.RSSI}.position_m"]), float(c.parameters["vehicle.speed_kmh"])
        if v not in smooth_values:
            continue
        s = rec["summary"]
        values = interface_values(s, runs.get((p, v)), cutoff)
        for d, val in values.items():
            ref = smooth_values[v][d]
            if val is None or ref is None:
                continue
            inc = val / ref - 1.0
            if best[d] is None or inc > best[d]["increase"]:
                best[d] = {"increase": inc, "place_m": p, "speed_kmh": v, "value_N": val, "smooth_N": ref}
        if largest is None or s["max_local_interface_force_train_N"] > largest[0]:
            largest = (s["max_local_interface_force_train_N"], s["max_local_interface_force_train_x_m"], p, v)
    res["f12_definitions"] = {d: {"what": F12_DEFINITIONS[d], **b} for d, b in best.items() if b is not None}
    if largest is not None:
        res["fig12_local_force_position_m"] = largest[1]
        res["fig12_local_force_case"] = {"force_N": largest[0], "place_m": largest[2], "speed_kmh": largest[3]}
    ratios = {f"{v:g}": connection_profile(s)["end_over_midspan"] for v, (s, _) in sorted(smooth_runs.items())}
    res["f12_smooth_end_over_midspan"] = ratios
    res["f12_smooth_profiles"] = {f"{v:g}": connection_profile(s) for v, (s, _) in sorted(smooth_runs.items())}
    res["f12_ablation"] = f12_ablation_results(ablation_sweep)


def f12_ablation_results(sweep) -> dict:
    """variant -> {"smooth": connection_profile, "rssi": {place: {"local_train_increase",
    "local_train_x_m", "train_increase"}}} of the F12 ablation study (labels 'variant/case')."""
    rows = {}
    for c, rec in load_study(sweep):
        if ok(rec) and c.label and "/" in c.label:
            variant, case = c.label.split("/", 1)
            rows.setdefault(variant, {})[case] = (c, rec["summary"])
    out = {}
    for variant, cases in rows.items():
        if "smooth" not in cases:
            continue
        s0 = cases["smooth"][1]
        sc = cases["smooth"][0].scenario
        entry = {"smooth": connection_profile(s0), "speed_kmh": float(sc["vehicle"]["speed_kmh"]),
                 "shear_at_bridge_ends": bool(sc["track"].get("ballast", {}).get("shear_at_bridge_ends", True)),
                 "second_moment_m4": float(sc["bridge"]["second_moment_m4"]), "rssi": {}}
        local0 = np.asarray(s0["local_interface_force_max_train_N"], dtype=float)
        for case, (c, s) in cases.items():
            if case == "smooth":
                continue
            local = np.asarray(s["local_interface_force_max_train_N"], dtype=float)
            inc = local / local0 - 1.0
            k = int(np.argmax(inc))
            entry["rssi"][f"{float(c.parameters[f'{ps.RSSI}.position_m']):g}" if f"{ps.RSSI}.position_m" in c.parameters
                          else case] = {
                "local_train_increase": s["max_local_interface_force_train_N"] / s0["max_local_interface_force_train_N"] - 1.0,
                "local_train_x_m": s["max_local_interface_force_train_x_m"],
                "connection_increase_max": float(inc[k]), "connection_increase_x_m": float(s["interface_connection_x_m"][k]),
                "train_increase": s["max_interface_force_train_N"] / s0["max_interface_force_train_N"] - 1.0}
        out[variant] = entry
    return out


# ---------------------------------------------------------------------------------------------
# one family
# ---------------------------------------------------------------------------------------------

def explain_family(sweeps: dict, res: dict, data: dict) -> None:
    """Fill a family's results (ttbi_studies.paper_results.family_results) with the quantities of
    this module; the figures' arrays go into ``data``."""
    f10_results(data.get("fig09"), res)
    for key in ("mode2", "mode2_paper_f2"):
        if key in sweeps:
            data[key] = mode2_results(sweeps[key], res, key)
    if "speed_length" in sweeps:
        data["f11c"] = f11c_results(sweeps["grid"], sweeps["grid_smooth"], sweeps["speed_length"], res)
    if "f12_ablation" in sweeps:
        f12_results(sweeps["grid"], sweeps["grid_smooth"], sweeps["f12_ablation"], res)
