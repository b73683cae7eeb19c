"""The paper's findings judged against our numbers: one row per finding and bridge family.

Each judge reads a family's results (ttbi_studies.paper_results) and returns a row
``{"we_get", "verdict", "why", "shown_by"}``: what we get, "yes" / "partly" / "no" (or "not run"
when the numbers are missing), why, and the figure or number that shows it. The verdicts follow
from the numbers by the rules stated in each judge's docstring; an explanation is given only where
a run or computed quantity shows it, otherwise ``why`` is "open".

Findings (the RSSI bridge paper, section 4): F9 wheel force +60 % at 140 km/h, RSSI at L/4; F11a
largest accelerations with the RSSI at 2/8 and 6/8 near 180 km/h; F11b least effect with the RSSI
at midspan; F11c the effect grows with speed; F10 the RSSI excites mode 2 and higher; F12a the
interface force rises by up to 15 %; F12b the interface force is largest at midspan; F13 the force
rises with the RSSI length while l < R, then falls; F14f 100 / 148 / 210 kN and F14a 0.05 / 0.22 /
0.27 m/s^2 at 100 km/h, 0.8 mm at midspan.
"""

from __future__ import annotations

import math

from . import paper_studies as ps

P = ps.PAPER
NOT_RUN = {"we_get": "not run", "verdict": "not run", "why": "open", "shown_by": "-"}
OPEN = "open"


def rel_verdict(ours: float, paper: float, yes: float = 0.2, partly: float = 0.5) -> str:
    """'yes' within ``yes`` (relative) of the paper's value, 'partly' within ``partly``, else 'no'."""
    rel = abs(ours - paper) / abs(paper)
    return "yes" if rel <= yes else ("partly" if rel <= partly else "no")


def follow_length_m(depth_m: float, radius_m: float) -> float:
    """Shortest cosine RSSI of depth A (m) a wheel of radius R (m) follows to its bottom (m):
    the profile's largest curvature 2 pi^2 A / l^2 equals 1/R at l* = pi sqrt(2 A R)."""
    return math.pi * math.sqrt(2.0 * abs(depth_m) * radius_m)


def _pct(x) -> str:
    return f"{100 * x:+.0f} %"


def _eighth(x_m) -> str:
    return f"{x_m * 8 / ps.SPAN_M:g}/8"


def _matching_variants(ablation: dict, key: str, paper: float) -> list:
    """Names of the contact variants whose ``key`` lies within 20 % of the paper's value."""
    return [v for v, n in sorted(ablation.items()) if n.get(key) is not None and rel_verdict(n[key], paper) == "yes"]


def judge_f9(r: dict, ablation: dict) -> dict:
    """Yes within 20 % of +60 %, partly within 50 %, else no."""
    inc = r.get("fig09_force_increase")
    if inc is None:
        return NOT_RUN
    verdict = rel_verdict(inc, P["fig09_force_increase"])
    why = OPEN
    match = _matching_variants(ablation, "fig09_force_increase", P["fig09_force_increase"])
    if verdict != "yes" and match:
        why = ("contact variant(s) " + ", ".join(match) + " give it (ablation table): "
               + "; ".join(f"{v}: {_pct(ablation[v]['fig09_force_increase'])}" for v in match))
    elif verdict != "yes" and inc > 2 * P["fig09_force_increase"] and r.get("fig06_depth_m"):
        why = (f"the 60 mm cavity is shorter than the {follow_length_m(1.5e-3, 0.45) * 1e3:.0f} mm a 0.45 m wheel "
               f"can follow: the wheel bridges it (deepest point {r['fig06_depth_m'] * 1e3:.2f} mm, Figure 6) and "
               "strikes the far flank")
        tried = [v for v, n in sorted(ablation.items()) if v != "a" and n.get("fig09_force_increase") is not None]
        if tried:
            why += "; none of the contact variants run (" + ", ".join(tried) + ") brings it within 20 %"
    return {"we_get": f"{_pct(inc)} ({r['fig09_max_force_rssi_N'] / 1e3:.1f} vs {r['fig09_max_force_smooth_N'] / 1e3:.1f} kN)",
            "verdict": verdict, "why": why, "shown_by": "Figure 9 (a); fig09_force_increase"}


def _mode2_pattern(m: dict) -> dict:
    """Where a mode-2 study (paper_explanations.mode2_results) puts the RSSI's effect on the peak and
    its part's mode-2 band: ``band_at_antinodes`` (the mode-2 band largest at 2/8 or 6/8),
    ``band_least_at_node`` (least at midspan), ``peak_at_antinodes``, ``peak_least_at_node``."""
    def at(x, places):
        return any(abs(x - p) < 1e-9 for p in places)
    return {"band_at_antinodes": at(m["mode2_max_place_m"], P["fig11_peak_places_m"]),
            "band_least_at_node": at(m["mode2_min_place_m"], [ps.MIDSPAN_M]),
            "peak_at_antinodes": at(m["effect_max_place_m"], P["fig11_peak_places_m"]),
            "peak_least_at_node": at(m["effect_min_place_m"], [ps.MIDSPAN_M])}


def _mode2_runs_text(r: dict) -> str:
    """What the two mode-2 studies show about the place of the RSSI's largest effect ('' without them)."""
    m, f = r.get("mode2"), r.get("mode2_paper_f2")
    if not m:
        return ""
    pat = _mode2_pattern(m)
    largest = m["by_place"][f"{m['effect_max_place_m']:g}"]["effect_mps2"]
    text = (f"at our own mode-2 speed ({m['speed_kmh']:.0f} km/h = 2.5 m x f2) the effect on the peak is largest with "
            f"the RSSI at {_eighth(m['effect_max_place_m'])} ({largest:+.3f} m/s²)")
    if f:
        text += (f", and with f2 moved to {f['frequencies_Hz'][1]:.1f} Hz (f1 kept) at {f['speed_kmh']:.0f} km/h at "
                 f"{_eighth(f['effect_max_place_m'])}")
    corr = m.get("mode2_shape_correlation")
    band = (f"the RSSI's own part of the record (RSSI minus smooth) has its mode-2 band largest at "
            f"{_eighth(m['mode2_max_place_m'])} and least at {_eighth(m['mode2_min_place_m'])}"
            + (f" (against |sin 2 pi x / L|: r = {corr:+.2f})" if corr is not None else ""))
    if pat["band_at_antinodes"]:
        text += f"; {band}, as the paper reads it, but that band is {m['mode2_part_max_mps2']:.4f} m/s²"
    else:
        text += f"; {band}, {m['mode2_part_max_mps2']:.4f} m/s² at most"
    text += (f", {100 * m['mode2_part_over_peak']:.1f} % of the peak ({m['smooth_peak_mps2']:.3f} m/s², whose largest band "
             f"is {_largest_band(m['smooth_band_max_mps2'])}), while {100 * m['higher_share_of_part']:.0f} % of the energy "
             "of the RSSI's part lies above sqrt(f2 f3), in the track's and the deck's higher modes")
    return text


def _largest_band(bands: dict) -> str:
    return max(("quasi_static", "mode_1", "mode_2", "higher"), key=lambda b: bands[b]).replace("_", " ")


def judge_f11_place(r: dict) -> dict:
    """Where the RSSI adds the most deck acceleration over the grid: yes at 2/8 or 6/8 and within
    10 km/h of 180 km/h, partly if one of the two holds, else no. Why: where the mode-2 studies (the
    model's own 2.5 m x f2 speed, and the bridge with the paper's f2) put the effect on the peak and
    the mode-2 band of the RSSI's part (_mode2_runs_text); without them, the model's 2.5 m / T2
    resonance speed when it is more than 15 km/h from 180 km/h."""
    place, speed = r.get("fig11_effect_max_place_m"), r.get("fig11_effect_max_speed_kmh")
    if place is None:
        return NOT_RUN
    at_place = any(abs(place - p) < 1e-9 for p in P["fig11_peak_places_m"])
    near = abs(speed - P["fig11_peak_speed_kmh"]) <= 10.0
    verdict = "yes" if at_place and near else ("partly" if at_place or near else "no")
    why = OPEN
    crit = [c for c in r.get("critical_speeds", []) if c["mode"] == 2 and c["spacing_m"] == 2.5 and c["harmonic"] == 1]
    if verdict != "yes" and r.get("mode2"):
        why = _mode2_runs_text(r)
    elif verdict != "yes" and r.get("frequencies_Hz"):
        v2 = 3.6 * 2.5 * r["frequencies_Hz"][1]
        if abs(v2 - P["fig11_peak_speed_kmh"]) > 15.0:
            why = (f"our loaded f2 = {r['frequencies_Hz'][1]:.1f} Hz puts the 2.5 m / T2 resonance at {v2:.0f} km/h "
                   f"(the paper's T2 = 0.05 s: 180 km/h)" + ("" if crit else ", outside the grid's speeds"))
    return {"we_get": f"RSSI at {_eighth(place)}, {speed:g} km/h (+{r['fig11_effect_max_mps2']:.3f} m/s²)",
            "verdict": verdict, "why": why, "shown_by": "Figure 11 (middle); fig11_effect_max_*; mode2_places figure; mode2*"}


def judge_f11_least(r: dict) -> dict:
    """The interior RSSI location with the least added acceleration at 180 km/h (the mean over
    speeds if 180 km/h is not in the grid): yes at midspan, no elsewhere. Why: where the mode-2
    study at the model's own mode-2 speed puts the least effect on the peak and the least mode-2
    band of the RSSI's part."""
    by = r.get("fig11_effect_at_180_by_place_mps2") or r.get("fig11_effect_mean_by_place_mps2")
    if not by:
        return NOT_RUN
    interior = {float(p): v for p, v in by.items() if 0 < float(p) < ps.SPAN_M}
    least = min(interior, key=interior.get)
    where = "180 km/h" if r.get("fig11_effect_at_180_by_place_mps2") else "mean over speeds"
    verdict = "yes" if abs(least - ps.MIDSPAN_M) < 1e-9 else "no"
    why = OPEN
    m = r.get("mode2")
    if verdict != "yes" and m:
        pat = _mode2_pattern(m)
        node = m["by_place"].get(f"{ps.MIDSPAN_M:g}", {}).get("part_band_max_mps2", {}).get("mode_2")
        anti = max(m["by_place"][f"{p:g}"]["part_band_max_mps2"]["mode_2"] for p in P["fig11_peak_places_m"]
                   if f"{p:g}" in m["by_place"]) if any(f"{p:g}" in m["by_place"] for p in P["fig11_peak_places_m"]) else None
        band = (f"the mode-2 band of the RSSI's part is least at {_eighth(m['mode2_min_place_m'])}"
                + (f" ({node:.4f} m/s² against {anti:.4f} at the antinodes)" if node is not None and anti else ""))
        why = (f"at our own mode-2 speed ({m['speed_kmh']:.0f} km/h) {band}"
               + (", the node of mode 2, as the paper says" if pat["band_least_at_node"] else "")
               + f"; the effect on the peak is least at {_eighth(m['effect_min_place_m'])}: the mode-2 band is "
               f"{100 * m['mode2_part_over_peak']:.1f} % of the peak, and {100 * m['higher_share_of_part']:.0f} % of the "
               "energy of the RSSI's part on it lies above sqrt(f2 f3), whose pattern over the places is not mode 2's")
    return {"we_get": f"least at {_eighth(least)} ({where}: " + ", ".join(
                f"{_eighth(p)} {v:+.3f}" for p, v in sorted(interior.items())) + " m/s²)",
            "verdict": verdict, "why": why, "shown_by": "Figure 11 (middle); fig11_effect_at_180_by_place_mps2; mode2"}


def _f11c_text(r: dict) -> str:
    """What the RSSI's part over the grid and over the RSSI lengths shows (paper_explanations.f11c_results)."""
    c_lp, c_raw = r.get("f11c_place_corr_part_lowpass_min"), r.get("f11c_place_corr_part_raw_max")
    if c_lp is None or c_raw is None:
        return OPEN
    fc = r["f11c_force_band_Hz"]
    follows = c_lp >= 0.9 and c_lp > c_raw
    text = ((f"the deck follows the train's load change in the band it passes (low-passed at {fc:.0f} Hz), not its raw "
             f"peak: " if follows else "the deck follows neither the band-limited nor the raw force change closely: ")
            + f"at every RSSI place of the grid the RSSI's part of the deck acceleration correlates over the speeds "
            f"with the first at r >= {c_lp:+.2f}, with the raw peak change at r <= {c_raw:+.2f}")
    if r.get("f11c_ratio_spread_lowpass") and r.get("f11c_ratio_spread_raw"):
        text += (f" (per kN of the first it varies by at most x{r['f11c_ratio_spread_lowpass']:.1f} over the speeds at a "
                 f"place, per kN of the second by x{r['f11c_ratio_spread_raw']:.1f})")
    text += (f"; {100 * r['f11c_part_share_below_band_min']:.0f} % or more of its energy lies below {fc:.0f} Hz, half of "
             f"it above {r['f11c_part_f50_Hz_median']:.0f} Hz")
    by = r.get("f11c_mean_by_speed") or {}
    if len(by) >= 2:
        lo, hi = by[min(by, key=float)], by[max(by, key=float)]
        v0, v1 = min(by, key=float), max(by, key=float)
        l_star = follow_length_m(1.5e-3, 0.45)
        text += (f". For the {1e3 * r.get('f11c_base_length_m', 0.06):.0f} mm cavity, shorter than the {l_star * 1e3:.0f} mm "
                 f"the wheel follows, the band-limited change falls from {lo['lowpass_N'] / 1e3:.1f} kN at {v0} km/h to "
                 f"{hi['lowpass_N'] / 1e3:.1f} at {v1} and the unloading impulse from {lo['impulse_Ns']:.0f} to "
                 f"{hi['impulse_Ns']:.0f} N s (the wheel has less time to drop into it), while the raw peak change goes "
                 f"from {lo['raw_N'] / 1e3:.0f} to {hi['raw_N'] / 1e3:.0f} kN (means over the places)")
    lengths = r.get("f11c_by_length") or {}
    if lengths:
        parts, grows = [], []
        for length, n in sorted(lengths.items(), key=lambda kv: float(kv[0])):
            c = n.get("effect_speed_correlation")
            if c is None:
                continue
            if c > 0.5:
                grows.append(f"{float(length) * 1e3:.0f} mm")
            parts.append(f"{float(length) * 1e3:.0f} mm: largest at {n['effect_peak_speed_kmh']:g} km/h (r = {c:+.2f})")
        if parts:
            text += ". RSSI at L/4 by length, the effect against speed: " + "; ".join(parts)
            text += (": the paper's statement holds for " + ", ".join(grows) + ", not for the paper's own RSSI"
                     if grows else ": it grows with speed for none of them")
    return text


def judge_f11_speed(r: dict) -> dict:
    """Correlation of the mean added acceleration (over locations) with speed: yes above 0.5,
    partly in [0, 0.5], no below 0. Why (_f11c_text): whether the RSSI's part of the deck
    acceleration follows the band-limited force change (at every place of the grid a correlation
    over the speeds of at least 0.9, and above the raw peak change's at any place), how that change
    and the unloading impulse go with speed, and for which RSSI lengths the effect grows with speed
    (correlation above 0.5)."""
    c = r.get("fig11_effect_speed_correlation")
    by = r.get("fig11_effect_mean_by_speed_mps2")
    if c is None or not by:
        return NOT_RUN
    verdict = "yes" if c > 0.5 else ("partly" if c >= 0.0 else "no")
    lo, hi = list(by)[0], list(by)[-1]
    return {"we_get": f"{by[lo]:+.3f} m/s² at {lo} km/h, {by[hi]:+.3f} at {hi} km/h (correlation {c:+.2f})",
            "verdict": verdict, "why": _f11c_text(r) if verdict != "yes" else OPEN,
            "shown_by": "Figure 11 (right); f11c_force_band figure; f11c_*"}


def judge_f10(r: dict) -> dict:
    """Band peaks with the RSSI over the smooth rail's (140 km/h, RSSI at L/4), at the 2/8 and 4/8
    stations: yes when the RSSI at least doubles both mode 2's and the higher band's peak (at one
    of the stations), partly when it doubles one of them, no otherwise. Why: the band split of the
    RSSI's own part of the record (RSSI minus smooth): its share above sqrt(f2 f3) and its mode-2
    band against the smooth run's."""
    br, bs = r.get("fig09_rssi_quarter_bands"), r.get("fig09_smooth_bands")
    if not br or not bs:
        return NOT_RUN
    ratios = {b: max(br[s]["peak_mps2"][b] / max(bs[s]["peak_mps2"][b], 1e-12) for s in br if s in bs)
              for b in ("mode_1", "mode_2", "higher")}
    m2, hi = ratios["mode_2"] >= 2.0, ratios["higher"] >= 2.0
    verdict = "yes" if m2 and hi else ("partly" if m2 or hi else "no")
    why = OPEN
    if r.get("frequencies_source") == "bare":
        why = "open (band edges from the bare bridge's frequencies: the runs report no loaded ones)"
    elif verdict != "yes" and r.get("fig09_part_band_max_mps2"):
        part, smooth = r["fig09_part_band_max_mps2"], r["fig09_smooth_band_max_mps2"]
        share = r["fig09_part_higher_share"]
        why = (f"{100 * share:.1f} % of the energy of the RSSI's own part of the record (RSSI minus smooth) lies above "
               f"sqrt(f2 f3); its band peaks: higher "
               f"{part['higher']:.3f}, mode 2 {part['mode_2']:.4f}, mode 1 {part['mode_1']:.4f} m/s²; half its energy "
               f"is above {r['fig09_part_f50_Hz']:.0f} Hz, 95 % below {r['fig09_part_f95_Hz']:.0f} Hz (the band the deck "
               f"passes the force change in). Its mode 2 is {100 * part['mode_2'] / max(smooth['mode_2'], 1e-12):.0f} % of "
               f"the smooth run's ({smooth['mode_2']:.4f} m/s²), so mode 2 "
               + ("doubles" if m2 else "does not double") + f"; its higher band is "
               f"{part['higher'] / max(smooth['higher'], 1e-12):.1f}x the smooth run's")
    return {"we_get": "RSSI / smooth band peak: " + ", ".join(f"{b.replace('_', ' ')} x{v:.1f}" for b, v in ratios.items()),
            "verdict": verdict, "why": why, "shown_by": "Figure 10; fig09_*_bands; fig09_part_*"}


F12_PAPER_DEFINITION = "train"
"""The paper's "maximum applied forces at the ballast-bridge interface arising from wheel-rail
interactions" (section 4.3): the force applied on the deck (all connections), from the train (the
track's own weight left out): paper_explanations.F12_DEFINITIONS['train']."""


def judge_f12_increase(r: dict) -> dict:
    """Largest increase of the interface force over the smooth rail at the same speed, over the grid,
    by the paper's definition (F12_PAPER_DEFINITION) when the runs give the definitions, else by the
    largest single connection's train-induced part, the deck total's train part, the deck total.
    Yes within 20 % of 15 %, partly within 50 %, else no. Why: every definition's increase, which
    of them lie within 20 % of +15 %, and where the single connections' increases come from."""
    defs = r.get("f12_definitions") or {}
    if F12_PAPER_DEFINITION in defs:
        d = defs[F12_PAPER_DEFINITION]
        inc = d["increase"]
        verdict = rel_verdict(inc, P["fig12_interface_increase"])
        within = [k for k, v in defs.items() if rel_verdict(v["increase"], P["fig12_interface_increase"]) == "yes"]
        why = (f"read as the paper's 'applied force at the ballast-bridge interface arising from wheel-rail interactions' "
               f"(4.3): the deck total, train-induced (+{100 * inc:.0f} % at {_eighth(d['place_m'])}, {d['speed_kmh']:g} "
               f"km/h). Within 20 % of +15 %: " + (", ".join(defs[k]["what"] for k in within) if within else "none")
               + ". The others: " + "; ".join(f"{v['what']} {_pct(v['increase'])} ({_eighth(v['place_m'])}, "
                                              f"{v['speed_kmh']:g} km/h)" for k, v in defs.items()
                                              if k != F12_PAPER_DEFINITION))
        local, mid = defs.get("local_train"), defs.get("midspan_train")
        if local and mid and mid["increase"] > 2 * P["fig12_interface_increase"]:
            why += (": one connection under an RSSI takes a large share of its impact (the connection at midspan "
                    f"{_pct(mid['increase'])} with the RSSI over it), which the deck total spreads over the span")
        return {"we_get": f"{_pct(inc)} ({d['what']})", "verdict": verdict, "why": why,
                "shown_by": "Figure 12; f12_interface figure; f12_definitions"}
    for name, what in (("local_train", "largest single connection, train-induced"),
                       ("train", "deck total, train-induced"), ("total", "deck total incl. track weight")):
        inc = r.get(f"fig12_{name}_increase_max")
        if inc is not None:
            break
    else:
        return NOT_RUN
    verdict = rel_verdict(inc, P["fig12_interface_increase"])
    others = ", ".join(f"{n.replace('_', ' ')} {_pct(r[f'fig12_{n}_increase_max'])}"
                       for n in ("local", "train", "total") if r.get(f"fig12_{n}_increase_max") is not None)
    return {"we_get": f"{_pct(inc)} ({what}; {others})", "verdict": verdict, "why": OPEN,
            "shown_by": "Figure 12; fig12_*_increase_max"}


def judge_f12_midspan(r: dict) -> dict:
    """Where along the deck the largest connection force of the grid acts: yes within 1 m of
    midspan, else no ('not run' when the runs report no position). Why: the smooth runs' ratio of
    the end connection's largest force to the midspan one's, and the ablation (paper_explanations.
    f12_ablation_results): a variant (a deck that does not bend; the ballast shear across the bridge
    ends switched) that takes at least half of the ends' excess (ratio - 1) away names its cause, and
    so does the shear switched off when it adds half or more to it."""
    pos = r.get("fig12_local_force_position_m")
    if pos is None:
        return {**NOT_RUN, "we_get": "not reported: the runs do not say where along the deck the largest "
                "connection force acts"}
    verdict = "yes" if abs(pos - ps.MIDSPAN_M) <= 1.0 else "no"
    why = OPEN
    ratios = r.get("f12_smooth_end_over_midspan") or {}
    abl = r.get("f12_ablation") or {}
    if verdict != "yes" and ratios and "base" in abl:
        base = abl["base"]
        lo, hi = min(ratios.values()), max(ratios.values())
        why = (f"the end connections carry the most in the smooth runs too: end / midspan {lo:.2f}-{hi:.2f} over the "
               f"speeds. Ablation at {base['speed_kmh']:g} km/h (smooth rail): the family's deck "
               f"{base['smooth']['end_over_midspan']:.2f}")
        excess = base["smooth"]["end_over_midspan"] - 1.0
        causes = []
        for variant, what, cause in (
                ("stiff_deck", "a deck that does not bend",
                 "over a support the deck does not yield under the track, inside the span it does and the rail spreads "
                 "a wheel's load over more connections"),
                ("shear_at_bridge_ends", "the ballast shear across the bridge ends {onoff}",
                 "without the shear across the ends the first ballast mass on the deck has no neighbour on the "
                 "embankment to share its load")):
            if variant not in abl or excess <= 0.0:
                continue
            ratio = abl[variant]["smooth"]["end_over_midspan"]
            removed = 1.0 - (ratio - 1.0) / excess
            shear_on = abl[variant].get("shear_at_bridge_ends")
            why += (f", {what.format(onoff='on' if shear_on else 'off')} {ratio:.2f} ("
                    + (f"{100 * removed:.0f} % of the ends' excess gone" if removed >= 0 else
                       f"the excess {100 * -removed:.0f} % larger") + ")")
            # a cause: the variant takes half the excess away, or (the shear switched off) adds half to it
            if removed >= 0.5 or (variant == "shear_at_bridge_ends" and not shear_on and removed <= -0.5):
                causes.append(cause)
        if causes:
            why += ": " + "; and ".join(causes)
        mid = base["rssi"].get(f"{ps.MIDSPAN_M:g}")
        if mid:
            why += (f". With the RSSI at midspan the largest rise is at the connection at x = "
                    f"{mid['connection_increase_x_m']:.1f} m ({_pct(mid['connection_increase_max'])})")
    return {"we_get": f"largest connection force at x = {pos:.1f} m", "verdict": verdict, "why": why,
            "shown_by": "f12_interface figure; fig12_local_force_position_m; f12_ablation"}


def judge_f13(r: dict) -> dict:
    """Yes when the force rises from the shortest length, peaks in [R/2, R] and falls beyond;
    partly when it rises and falls with the peak below R/2; no otherwise."""
    peak = r.get("fig13_peak_force_length_m")
    if peak is None:
        return NOT_RUN
    R = P["fig13_peak_below_m"]
    rises = r["fig13_force_shortest_N"] < r["fig13_peak_force_N"]
    falls = r["fig13_force_longest_N"] < r["fig13_peak_force_N"]
    if rises and falls and R / 2 <= peak <= R:
        verdict = "yes"
    elif rises and falls and peak < R / 2:
        verdict = "partly"
    else:
        verdict = "no"
    l_star = follow_length_m(0.5e-3, 0.45)
    why = OPEN
    if verdict != "yes" and abs(peak - l_star) <= 0.3 * l_star:
        why = (f"the peak sits at l* = pi sqrt(2 A R) = {l_star * 1e3:.0f} mm, the shortest 0.5 mm cavity a rigid "
               "0.45 m wheel follows to its bottom (Figure 6's geometry): shorter ones are bridged, longer ones "
               "are followed with a vertical acceleration that falls as 1/l²")
    return {"we_get": f"peak at {peak * 1e3:g} mm ({r['fig13_peak_force_N'] / 1e3:.1f} kN)", "verdict": verdict,
            "why": why, "shown_by": "Figure 13 (b); fig13_force_by_length_N"}


def _triple_verdict(ours: list, paper: list) -> str:
    """yes: all three within 20 %; partly: all within 50 %, or the paper's order smooth < cavity <
    bulge kept with at least one value within 50 %; no otherwise."""
    v = [rel_verdict(o, p) for o, p in zip(ours, paper)]
    if all(x == "yes" for x in v):
        return "yes"
    if all(x != "no" for x in v) or (ours[2] > ours[1] > ours[0] and any(x != "no" for x in v)):
        return "partly"
    return "no"


def _ours_and_verdict(r: dict, keys: tuple) -> tuple:
    """Our values of the three ``keys`` (smooth, cavity, bulge) and their verdict against the paper's."""
    ours = [r[k] for k in keys]
    return ours, _triple_verdict(ours, [P[k] for k in keys])


def judge_f14_force(r: dict, ablation: dict) -> dict:
    """Smooth / -0.8 mm / +0.8 mm largest wheel force at 100 km/h against 100 / 148 / 210 kN."""
    keys = ("fig14_force_smooth_N", "fig14_force_cavity_N", "fig14_force_bulge_N")
    if any(r.get(k) is None for k in keys):
        return NOT_RUN
    ours, verdict = _ours_and_verdict(r, keys)
    match = [v for v, n in sorted(ablation.items())
             if all(n.get(k) is not None and rel_verdict(n[k], P[k]) == "yes" for k in keys[1:])]
    why = OPEN
    if verdict != "yes" and match:
        why = "contact variant(s) " + ", ".join(match) + " give 148 / 210 kN within 20 % (ablation table)"
    return {"we_get": " / ".join(f"{x / 1e3:.0f}" for x in ours) + " kN", "verdict": verdict, "why": why,
            "shown_by": "Figure 14 (b); fig14_force_*_N"}


def judge_f14_acc(r: dict) -> dict:
    """Smooth / -0.8 mm / +0.8 mm largest deck acceleration at 100 km/h against 0.05 / 0.22 / 0.27 m/s^2."""
    keys = ("fig14_acc_smooth_mps2", "fig14_acc_cavity_mps2", "fig14_acc_bulge_mps2")
    if any(r.get(k) is None for k in keys):
        return NOT_RUN
    ours, verdict = _ours_and_verdict(r, keys)
    why = OPEN
    bands = r.get("fig14_smooth_bands", {}).get("span_4_8")
    canc = r.get("cancellation_speeds_2_5m_kmh") or []
    near = [v for v in canc if abs(v - 100.0) <= 10.0]
    if bands and near and bands["dominant_band"] != "mode_1":
        pk = bands["peak_mps2"]
        why = (f"on the smooth rail 100 km/h is near a mode-1 cancellation speed of the 2.5 m bogie "
               f"({near[0]:.0f} km/h): the midspan peak's bands are quasi-static {pk['quasi_static']:.3f}, mode 1 "
               f"{pk['mode_1']:.3f}, mode 2 {pk['mode_2']:.3f}, higher {pk['higher']:.3f} m/s² (band split)")
    return {"we_get": " / ".join(f"{x:.3f}" for x in ours) + " m/s²", "verdict": verdict, "why": why,
            "shown_by": "Figure 14 (a); fig14_acc_*_mps2, fig14_*_bands"}


FINDINGS = (
    ("F9", "140 km/h, RSSI at L/4: wheel-rail force up to +60 %", lambda r, a: judge_f9(r, a)),
    ("F11a", "largest deck accelerations with the RSSI at 2/8 and 6/8 near 180 km/h (mode 2)",
     lambda r, a: judge_f11_place(r)),
    ("F11b", "least effect with the RSSI at midspan (node of mode 2)", lambda r, a: judge_f11_least(r)),
    ("F11c", "the RSSI's effect on the deck acceleration grows with speed", lambda r, a: judge_f11_speed(r)),
    ("F10", "the RSSI excites mode 2 and higher (smooth: mostly mode 1)", lambda r, a: judge_f10(r)),
    ("F12a", "ballast-bridge interface force up to +15 %", lambda r, a: judge_f12_increase(r)),
    ("F12b", "the interface force is largest at midspan", lambda r, a: judge_f12_midspan(r)),
    ("F13", "force rises with the RSSI length while l < R = 0.45 m, then falls", lambda r, a: judge_f13(r)),
    ("F14f", "100 km/h, 0.8 mm at midspan: 100 / 148 / 210 kN (smooth / cavity / bulge)",
     lambda r, a: judge_f14_force(r, a)),
    ("F14a", "the same: 0.05 / 0.22 / 0.27 m/s²", lambda r, a: judge_f14_acc(r)),
)


def findings_table(results: dict) -> list:
    """Rows {"id", "paper", "family", "we_get", "verdict", "why", "shown_by"}: every finding for every
    family in ``results['families']``; the ablation of that family (``results['ablation'][family]``)
    is consulted where a contact variant could explain a difference."""
    rows = []
    for fid, paper, judge in FINDINGS:
        for fam, r in results.get("families", {}).items():
            row = judge(r, results.get("ablation", {}).get(fam, {}))
            rows.append({"id": fid, "paper": paper, "family": fam, **row})
    return rows


def ablation_rows(results: dict) -> list:
    """Rows {"family", "variant", "fig09_force_increase", "fig14_force_smooth_N", "fig14_force_cavity_N",
    "fig14_force_bulge_N", "matches"}; ``matches`` lists which of the paper's +60 %, 148 kN and 210 kN
    the variant reproduces within 20 %."""
    rows = []
    for fam, variants in results.get("ablation", {}).items():
        for v, n in sorted(variants.items()):
            matches = [name for key, name in (("fig09_force_increase", "+60 %"), ("fig14_force_cavity_N", "148 kN"),
                                              ("fig14_force_bulge_N", "210 kN"))
                       if n.get(key) is not None and rel_verdict(n[key], P[key]) == "yes"]
            rows.append({"family": fam, "variant": v, **{k: n.get(k) for k in (
                "fig09_force_increase", "fig14_force_smooth_N", "fig14_force_cavity_N", "fig14_force_bulge_N")},
                "matches": matches})
    return rows
