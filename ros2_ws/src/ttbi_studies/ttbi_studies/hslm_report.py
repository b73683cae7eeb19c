"""report.md of the EN 1991-2 HSLM check: what was checked, how, the results per train, the
envelope, the governing case and the verdict (hslm_results), with the figures (hslm_figures)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ttbi_vehicle.hslm import HSLM_A

from .hslm_cases import speed_text
from .hslm_speeds import BASE_STEP_KMH, EN1991_START_MPS, POINTS_EACH_SIDE
from .store import atomic_write_text


def _f(x, digits: int = 4) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}g}"


def report_text(info: dict, curves: list, gov: dict, figures: dict) -> str:
    """The report (markdown) from the check's ``info`` (assess.py), curves and governing case."""
    verdict = "PASS" if gov["passed"] else ("FAIL" if gov["complete"] else "INCOMPLETE")
    lines = [f"# EN 1991-2 dynamic check with HSLM-A: {info['scenario']}", "",
             f"**Verdict: {verdict}.** Largest peak deck acceleration (EN 1990 Annex A2, A2.4.4.2.1(4)P, "
             f"filtered): **{_f(gov.get('acc_mps2'))} m/s²** under HSLM-{gov.get('train', '-')} at "
             f"{speed_text(gov.get('speed_kmh', math.nan))} km/h ({gov.get('station', '-')}), against "
             f"{gov['limit_mps2']:g} m/s² ({info['track']}). Largest dynamic amplification "
             f"1 + φ'dyn = {_f(gov['amplification'].get('amplification'))} (HSLM-{gov['amplification'].get('train', '-')}"
             f" at {speed_text(gov['amplification'].get('speed_kmh', math.nan))} km/h).", ""]
    if not gov["complete"]:
        lines += ["Some cases have not finished (or failed): the verdict needs every train at every speed; "
                  "rerun the same command to finish them.", ""]
    lines += ["## What was checked", "",
              f"- Bridge: the scenario's (\"{info['description']}\"); span {info['span_m']:g} m; loaded bridge (with the track's mass) "
              f"n0 = f1 = {info['f1_Hz']:.3f} Hz, f3 = {info['f3_Hz']:.2f} Hz; EN 1990 low-pass at "
              f"max(30 Hz, 1.5 f1, f3) = {info['cutoff_Hz']:.2f} Hz.",
              f"- Damping: Rayleigh, {100 * info['damping_ratio']:.3g} % on modes {info['damping_modes']}"
              + (f" (the scenario's {100 * info['scenario_damping_ratio']:.3g} % plus EN 1991-2 Figure 6.15's "
                 f"additional {info['additional_damping_percent']:.3g} % for L = {info['span_m']:g} m)"
                 if info["interaction_damping"] else
                 f"; EN 1991-2 Figure 6.15 would allow an additional {info['additional_damping_percent']:.3g} % "
                 "for vehicle-bridge interaction (not applied; `--interaction-damping` applies it)") + ".",
              "- Trains: HSLM-" + ", ".join(info["trains"]) + " as moving forces of P / 2 per rail (the model is "
              "half the track), smooth rail (EN 1991-2 takes track irregularities into account by φ'' of "
              "Annex C, outside this analysis).",
              f"- Track: {info['track_lengths']}; time step {1e3 * info['step_s']:g} ms, "
              f"sensors at {info['sample_rate_Hz']:g} Hz.",
              f"- Speeds: line speed {info['line_speed_kmh']:g} km/h, Maximum Design Speed 1.2 x = "
              f"{info['max_speed_kmh']:g} km/h (EN 1991-2 6.4.6.2(1)), from {info['start_speed_kmh']:g} km/h "
              f"({'EN 1991-2 6.4.6.2(3): 40 m/s' if abs(info['start_speed_kmh'] - 3.6 * EN1991_START_MPS) < 1e-9 else 'given'}).",
              f"- Speed grid (hslm_speeds.py): every {BASE_STEP_KMH:g} km/h; around each resonant speed "
              f"v_i = n0 D / i in the range {2 * POINTS_EACH_SIDE + 1} speeds v_i (1 + k w / {POINTS_EACH_SIDE}), "
              f"k = -{POINTS_EACH_SIDE} ... {POINTS_EACH_SIDE}, w = max(ζ, 0.44 / (i (N + 1))) the peak's relative "
              "half-power half-width. "
              f"{sum(len(c.speeds_kmh) for c in curves)} cases in all.",
              "- Deflection for the dynamic amplification: station "
              f"{info['deflection_station']} (the largest static deflection); y_stat from the model's static influence "
              "line under the same forces.", ""]
    lines += ["## Results per train", "",
              "| train | N | D (m) | d (m) | P (kN) | speeds | resonant speeds in range (km/h) | max EN 1990 acc. (m/s²) "
              "at (km/h) | max 1 + φ'dyn at (km/h) | max y_stat (mm) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c in curves:
        t = HSLM_A[c.name]
        res = ", ".join(f"{speed_text(v)} (i={i})" for i, v in c.resonances_kmh) or "none"
        if np.any(np.isfinite(c.acc_mps2)):
            i = int(np.nanargmax(c.acc_mps2))
            j = int(np.nanargmax(c.amplification))
            acc = f"{c.acc_mps2[i]:.4f} at {speed_text(c.speeds_kmh[i])}"
            amp = f"{c.amplification[j]:.3f} at {speed_text(c.speeds_kmh[j])}"
        else:
            acc = amp = "-"
        lines.append(f"| {c.name} | {t.intermediate_coaches} | {t.coach_length_m:g} | {t.bogie_axle_spacing_m:g} | "
                     f"{t.axle_force_N / 1e3:g} | {len(c.speeds_kmh)} | {res} | {acc} | {amp} | "
                     f"{1e3 * c.static_m:.4f} |")
    failed = [(c.name, v, e) for c in curves for v, e in c.failed]
    if failed:
        lines += ["", "Failed cases: " + "; ".join(f"{n} at {speed_text(v)} km/h: {e}" for n, v, e in failed)]
    lines += ["", "## Figures", ""]
    for key, caption in (("acceleration", "Peak EN 1990-filtered deck acceleration against speed, every train, the "
                          "envelope, the resonant speeds (dotted, labelled with i)"),
                         ("amplification", "Dynamic amplification of the deflection against speed"),
                         ("governing", "The governing pass at its station: deck acceleration and deflection")):
        if key in figures:
            lines += [f"![{caption}](figures/{Path(figures[key]).name})", "", f"*{caption}.*", ""]
    lines += ["## Limits of this check", "",
              "- Moving forces: no vehicle dynamics; EN 1991-2 6.4.6.3.1(3) accounts for vehicle-bridge interaction "
              "by the additional damping of Figure 6.15 (spans below 30 m) or by an interaction analysis "
              "(`vehicle.model: railcar`, docs/assessment.md).",
              "- One track, the bridge as the scenario models it (its mass, stiffness and damping as given: EN 1991-2 "
              "6.4.6.3 asks for lower and upper bound values, which are other scenarios).",
              "- The other checks of EN 1991-2 6.4.6.5 and EN 1990 A2.4.4 (deck twist, end rotations, vertical "
              "deflection for passenger comfort, the comparison with Φ x LM71) are not made here.",
              "", f"Run: {info['run']['date']} on {info['run']['machine']}; {info['run']['ran']} case(s) run, "
              f"{info['run']['skipped']} finished earlier; {info['run']['wall_time_s']:.1f} s for the cases on "
              f"{info['run']['workers']} worker(s); load average {info['run']['load_before']} before, "
              f"{info['run']['load_after']} after.", ""]
    return "\n".join(lines)


def write_report(out: Path, info: dict, curves: list, gov: dict, figures: dict) -> Path:
    path = Path(out) / "report.md"
    atomic_write_text(path, report_text(info, curves, gov, figures))
    return path
