"""The report's sections behind the findings' explanations (report.md): the RSSI's force change and
what the deck feels of it (F11c), mode 2 at the 2.5 m / T2 resonance (F11a/b), the interface-force
definitions and the F12 ablation. Every number comes from results.json (ttbi_studies.paper_explanations)."""

from __future__ import annotations

from . import paper_studies as ps


def _eighth(x_m) -> str:
    return f"{float(x_m) * 8 / ps.SPAN_M:g}/8"


def _num(x, fmt: str) -> str:
    return "n/a" if x is None else format(x, fmt)


def f11c_lines(results: dict) -> list:
    L = ["## The RSSI's force change and the deck (F11c)", "",
         "The RSSI's part of a run: the run with the RSSI minus the smooth run at the same speed (ttbi_studies/"
         "rssi_response.py), for the train's load on the rail (the sum of the wheel-rail forces, its mean over each "
         "0.5 ms step) and for the deck accelerations. *Raw*: the peak wheel-rail force with the RSSI minus the smooth "
         "one; *band-limited*: the largest load change after a zero-phase 4th-order low-pass at the cut-off below; "
         "*impulse*: the largest unloading impulse of the load change; *part*: the largest |RSSI part| of the deck "
         "accelerations; *effect*: the max deck acceleration minus the smooth run's (Figure 11). Means over the grid's "
         "RSSI places; the lengths at L/4. Figure: `figures/f11c_force_band_<family>.png`.", ""]
    for fam, r in results.get("families", {}).items():
        by = r.get("f11c_mean_by_speed")
        if not by:
            continue
        L += [f"**{fam} bridge**: cut-off {r['f11c_force_band_Hz']:g} Hz; over the grid's cases the part correlates with "
              f"the band-limited change at r = {_num(r.get('f11c_corr_part_lowpass'), '+.2f')} and with the raw change at "
              f"r = {_num(r.get('f11c_corr_part_raw'), '+.2f')} (the effect: {_num(r.get('f11c_corr_effect_lowpass'), '+.2f')}"
              f" / {_num(r.get('f11c_corr_effect_raw'), '+.2f')}); part per kN of the band-limited change "
              f"{r['f11c_part_per_kN_lowpass_median']:.4f} m/s² (median); at one place it varies over the speeds by "
              f"x{_num(r.get('f11c_ratio_spread_lowpass'), '.2f')} per kN band-limited, x"
              f"{_num(r.get('f11c_ratio_spread_raw'), '.2f')} per kN raw; {100 * r['f11c_part_share_below_band_min']:.1f} % "
              f"or more of the part's energy below the cut-off, median f50 {r['f11c_part_f50_Hz_median']:.0f} Hz, largest "
              f"f95 {r['f11c_part_f95_Hz_max']:.0f} Hz.", "",
              "| speed (km/h) | raw (kN) | band-limited (kN) | impulse (N s) | part (m/s²) | effect (m/s²) |",
              "|---|---|---|---|---|---|"]
        for v, n in by.items():
            L.append(f"| {v} | {n['raw_N'] / 1e3:.1f} | {n['lowpass_N'] / 1e3:.2f} | {n['impulse_Ns']:.1f} | "
                     f"{n['part_mps2']:.4f} | {n['effect_mps2']:+.4f} |")
        lengths = r.get("f11c_by_length") or {}
        if lengths:
            L += ["", "| RSSI at L/4, length | effect by speed (m/s²) | band-limited change by speed (kN) | effect "
                      "against speed, r | largest effect at |", "|---|---|---|---|---|"]
            for length, n in sorted(lengths.items(), key=lambda kv: float(kv[0])):
                L.append(f"| {float(length) * 1e3:.0f} mm | "
                         + ", ".join(f"{v:g}: {e:+.3f}" for v, e in zip(n["speeds_kmh"], n["effect_mps2"])) + " | "
                         + ", ".join(f"{f / 1e3:.1f}" for f in n["lowpass_N"]) + " | "
                         f"{_num(n.get('effect_speed_correlation'), '+.2f')} | {n['effect_peak_speed_kmh']:g} km/h |")
        L.append("")
    return L


def mode2_lines(results: dict) -> list:
    L = ["## Mode 2 at the 2.5 m / T2 resonance (F11a/b)", "",
         "Three cars at the speed where the bogie's two axles arrive one mode-2 period apart (v = 2.5 m x f2, "
         "loaded f2): the family's own bridge, and the same bridge with its loaded f2 moved to the paper's 20 Hz "
         "(1 / T2) and f1 kept (ttbi_studies/paper_bridges.py). Per RSSI place: the effect on the max deck "
         "acceleration, and the band peaks of the RSSI's part of the record (largest over the stations). Figure: "
         "`figures/mode2_places_<family>.png`.", ""]
    for fam, r in results.get("families", {}).items():
        for key, what in (("mode2", "own bridge"), ("mode2_paper_f2", "f2 at 20 Hz")):
            m = r.get(key)
            if not m:
                continue
            f = m["frequencies_Hz"]
            L += [f"**{fam} bridge, {what}**: {m['speed_kmh']:g} km/h, loaded f1, f2, f3 = "
                  f"{', '.join(f'{x:.2f}' for x in f)} Hz; smooth-rail peak {m['smooth_peak_mps2']:.3f} m/s² (its band "
                  f"peaks: " + ", ".join(f"{b.replace('_', ' ')} {m['smooth_band_max_mps2'][b]:.3f}"
                                         for b in ("quasi_static", "mode_1", "mode_2", "higher")) + " m/s²); the part's "
                  f"mode-2 band against |sin 2πx/L|: r = {_num(m.get('mode2_shape_correlation'), '+.2f')}; "
                  f"{100 * m['higher_share_of_part']:.1f} % of the part's energy above sqrt(f2 f3).", "",
                  "| RSSI | effect on the peak (m/s²) | part: mode 1 | mode 2 | higher (m/s²) |", "|---|---|---|---|---|"]
            for p, n in m["by_place"].items():
                b = n["part_band_max_mps2"]
                L.append(f"| {_eighth(p)} | {n['effect_mps2']:+.4f} | {b['mode_1']:.4f} | {b['mode_2']:.4f} | "
                         f"{b['higher']:.4f} |")
            L.append("")
    return L


def f12_lines(results: dict) -> list:
    L = ["## Interface-force definitions and the F12 ablation", "",
         "Each definition's largest increase over the smooth rail at the same speed, over the grid, beside the "
         "paper's +15 % (section 4.3); then the ablation: the smooth rail and an RSSI over the bridge start and at "
         "midspan on the family's model, with the ballast shear across the bridge ends switched, and on a deck that "
         "does not bend (I = 300 m⁴). *End / midspan*: the larger end connection's largest train-induced force over "
         "the midspan connection's. Figure: `figures/f12_interface_<family>.png`.", "",
         "| bridge | definition | largest increase | at (RSSI, speed) | within 20 % of +15 % |", "|---|---|---|---|---|"]
    for fam, r in results.get("families", {}).items():
        for d in (r.get("f12_definitions") or {}).values():
            within = abs(d["increase"] / ps.PAPER["fig12_interface_increase"] - 1.0) <= 0.2
            L.append(f"| {fam} | {d['what']} | {100 * d['increase']:+.1f} % | {_eighth(d['place_m'])}, "
                     f"{d['speed_kmh']:g} km/h | {'yes' if within else 'no'} |")
    L += ["", "| bridge | variant | speed (km/h) | smooth: end / midspan | smooth: largest at x (m) | RSSI at: largest "
              "connection rise (at x) | deck total, train-induced |", "|---|---|---|---|---|---|---|"]
    for fam, r in results.get("families", {}).items():
        for variant, e in (r.get("f12_ablation") or {}).items():
            what = {"base": "the family's deck", "stiff_deck": "a deck that does not bend",
                    "shear_at_bridge_ends": f"ballast shear across the ends {'on' if e.get('shear_at_bridge_ends') else 'off'}"
                    }.get(variant, variant)
            rise = "; ".join(f"{_eighth(p)}: {100 * n['connection_increase_max']:+.1f} % ({n['connection_increase_x_m']:.1f})"
                             for p, n in e["rssi"].items())
            total = "; ".join(f"{_eighth(p)}: {100 * n['train_increase']:+.1f} %" for p, n in e["rssi"].items())
            L.append(f"| {fam} | {what} | {e['speed_kmh']:g} | {e['smooth']['end_over_midspan']:.3f} | "
                     f"{e['smooth']['largest_x_m']:.1f} | {rise} | {total} |")
    ratios = [(fam, r["f12_smooth_end_over_midspan"]) for fam, r in results.get("families", {}).items()
              if r.get("f12_smooth_end_over_midspan")]
    if ratios:
        L += ["", "Smooth grid runs, end / midspan by speed: " + "; ".join(
            f"{fam}: " + ", ".join(f"{v} km/h {x:.2f}" for v, x in by.items()) for fam, by in ratios) + "."]
    L.append("")
    return L
