"""The reproduction's report (report.md): the findings table, the ablation, the quantities behind them.

Everything quoted comes from the results dict (results.json) built by ttbi_studies.paper_results;
the verdicts and explanations from ttbi_studies.paper_findings.
"""

from __future__ import annotations

import math
from pathlib import Path

from . import paper_studies as ps
from .paper_explain_report import f11c_lines, f12_lines, mode2_lines
from .paper_findings import ablation_rows, findings_table, rel_verdict
from .paper_maps import crit_label
from .paper_results import load_study, ok
from .store import atomic_write_text

VERDICT_MARK = {"yes": "**yes**", "partly": "partly", "no": "no", "not run": "not run"}


def _fmt(value, scale=1.0, digits=3, unit=""):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}g}{unit}"


def _cell(text) -> str:
    return str(text).replace("|", "/").replace("\n", " ")


def findings_lines(results: dict) -> list:
    L = ["## Findings", "",
         "One row per finding of the paper and bridge family. *Reproduced*: yes / partly / no by the rule in "
         "ttbi_studies/paper_findings.py (mostly: within 20 % of the paper's value is yes, within 50 % partly). "
         "*Why*: an explanation only where a run or a computed quantity shows it (the rule with each judge); otherwise "
         "open.", "",
         "| # | paper says | bridge | we get | reproduced | why | shown by |", "|---|---|---|---|---|---|---|"]
    for row in findings_table(results):
        L.append(f"| {row['id']} | {_cell(row['paper'])} | {row['family']} | {_cell(row['we_get'])} | "
                 f"{VERDICT_MARK.get(row['verdict'], row['verdict'])} | {_cell(row['why'])} | {_cell(row['shown_by'])} |")
    L.append("")
    return L


def ablation_lines(results: dict) -> list:
    rows = ablation_rows(results)
    L = ["## Contact-model ablation", "",
         "Figure 9's case (140 km/h, 1.5 mm cavity at L/4) and Figure 14's amplitude sweep (100 km/h, 60 mm at "
         "midspan) under each contact variant: (a) multi-point nonlinear Hertz with separation (default); (b) "
         "linearised Hertz without separation; (c) the rigid-wheel path (Figure 6's envelope) as input, one "
         "contact point; (d500), (d1000): (a)'s runs with the contact force low-pass filtered at 500 Hz and "
         "1 kHz (ttbi_contact.assessment.force_filter). Figure: `figures/ablation_contact.png`.", "",
         "| bridge | variant | force increase, 140 km/h L/4 (paper +60 %) | smooth / -0.8 mm / +0.8 mm at 100 km/h "
         "(paper 100 / 148 / 210 kN) | within 20 % of the paper |", "|---|---|---|---|---|"]
    for r in rows:
        inc = r["fig09_force_increase"]
        forces = " / ".join(_fmt(r[k], 1e-3, 4) for k in ("fig14_force_smooth_N", "fig14_force_cavity_N",
                                                          "fig14_force_bulge_N"))
        L.append(f"| {r['family']} | ({r['variant']}) | {'n/a' if inc is None else f'{100 * inc:+.0f} %'} | "
                 f"{forces} kN | {', '.join(r['matches']) or 'none'} |")
    full = [r for r in rows if len(r["matches"]) == 3]
    partial = [r for r in rows if r["matches"] and len(r["matches"]) < 3]
    L.append("")
    if full:
        L.append("All three of the paper's numbers (+60 %, 148 kN, 210 kN) within 20 %: " + ", ".join(
            f"({r['variant']}) on the {r['family']} bridge" for r in full) + ".")
    else:
        L.append("No variant on either bridge gives all three of the paper's numbers (+60 %, 148 kN, 210 kN) "
                 "within 20 %." + (" Some of them: " + "; ".join(
                     f"({r['variant']}) on the {r['family']} bridge: {', '.join(r['matches'])}" for r in partial) + "."
                     if partial else ""))
    L.append("")
    return L


def frequency_lines(results: dict) -> list:
    L = ["## Bridge frequencies and critical speeds", "",
         "| bridge | bare f1, f2, f3 (Hz) | with the track's mass (Hz) | source | critical speeds 40-200 km/h, "
         "v = d f_n / k (loaded) | 2.5 m mode-1 cancellation speeds v = d f1 / (k - 1/2) |", "|---|---|---|---|---|---|"]
    for fam, r in results.get("families", {}).items():
        if not r.get("frequencies_Hz"):
            continue
        crit = ", ".join(f"{crit_label(c)} = {c['speed_kmh']:.0f}" for c in r.get("critical_speeds", []))
        canc = ", ".join(f"{v:.0f}" for v in r.get("cancellation_speeds_2_5m_kmh", []))
        L.append(f"| {fam} | {', '.join(f'{f:.2f}' for f in r['bare_frequencies_Hz'])} | "
                 f"{', '.join(f'{f:.2f}' for f in r['frequencies_Hz'])} | {r['frequencies_source']} | {crit} | "
                 f"{canc} km/h |")
    L += ["", "The paper's unloaded periods 0.18 / 0.05 / 0.02 s are 5.56 / 20 / 50 Hz.", ""]
    return L


def _band_row(name: str, b: dict) -> str:
    pk = b["peak_mps2"]
    return (f"| {name} | {b['raw_peak_mps2']:.3f} | {b['en1990_peak_mps2']:.3f} ({b['en1990_cutoff_Hz']:.0f} Hz) | "
            f"{pk['quasi_static']:.3f} | {pk['mode_1']:.3f} | {pk['mode_2']:.3f} | {pk['higher']:.3f} |")


def band_lines(results: dict) -> list:
    L = ["## Deck acceleration by band", "",
         "Peak |a| (m/s²) of the deck sensor record, raw and EN 1990 filtered (low-pass at max(30 Hz, 1.5 f1, f3)), "
         "and per band (ttbi_studies/bands.py: quasi-static below 0.5 f1; mode 1 up to sqrt(f1 f2); mode 2 up to "
         "sqrt(f2 f3); higher above; loaded frequencies).", ""]
    for fam, r in results.get("families", {}).items():
        rows = []
        for label, key in (("140 km/h, RSSI at L/4", "fig09_rssi_quarter_bands"), ("140 km/h, smooth", "fig09_smooth_bands"),
                           ("100 km/h, smooth", "fig14_smooth_bands"), ("100 km/h, -0.8 mm", "fig14_cavity_bands"),
                           ("100 km/h, +0.8 mm", "fig14_bulge_bands")):
            for st, b in (r.get(key) or {}).items():
                rows.append(_band_row(f"{label}, at {st.replace('span_', '').replace('_', '/')}", b))
        for st, b in (r.get("fig09_part_bands") or {}).items():
            rows.append(_band_row(f"140 km/h, the RSSI's part (RSSI minus smooth), at "
                                  f"{st.replace('span_', '').replace('_', '/')}", b))
        if rows:
            L += [f"**{fam} bridge**", "", "| run, station | raw | EN 1990 | quasi-static | mode 1 | mode 2 | higher |",
                  "|---|---|---|---|---|---|---|"] + rows + [""]
    return L


def interface_lines(results: dict) -> list:
    L = ["## Ballast-bridge interface force", "",
         "| bridge | quantity | largest (kN) | largest increase over smooth | at (RSSI, speed) |", "|---|---|---|---|---|"]
    names = {"local_train": "largest single connection, train-induced", "local": "largest single connection, total",
             "train": "deck total, train-induced", "total": "deck total incl. track weight"}
    for fam, r in results.get("families", {}).items():
        for key, what in names.items():
            inc = r.get(f"fig12_{key}_increase_max")
            if inc is None:
                continue
            L.append(f"| {fam} | {what} | {r[f'fig12_{key}_max_N'] / 1e3:.1f} | {100 * inc:+.1f} % | "
                     f"{r[f'fig12_{key}_increase_place_m'] * 8 / ps.SPAN_M:g}/8, "
                     f"{r[f'fig12_{key}_increase_speed_kmh']:g} km/h |")
    L.append("")
    return L


def validation_lines(results: dict) -> list:
    v = results.get("fig08") or {}
    if not v:
        return []
    L = ["## Figure 8: validation cases", "",
         "| case | peak midspan deflection, ours / reference (mm) | largest difference | peak mass acceleration, "
         "ours / reference (m/s²) | largest difference |", "|---|---|---|---|---|"]
    for label, n in v.items():
        L.append(f"| {label} | {n['peak_disp_m'] * 1e3:.3f} / {n['peak_disp_ref_m'] * 1e3:.3f} | "
                 f"{100 * n['max_disp_diff_rel']:.2f} % of the peak | {n['peak_acc_mps2']:.4f} / "
                 f"{n['peak_acc_ref_mps2']:.4f} | {100 * n['max_acc_diff_rel']:.1f} % of the peak |")
    L += ["", "Reference: ttbi_studies/sprung_mass_reference.py (30-mode modal solution, independent of the "
          "simulator's code).", ""]
    return L


def calibration_lines(results: dict) -> list:
    c = results.get("calibration")
    if not c:
        return []
    L = ["## Calibration of the deck mass", ""]
    if c.get("error"):
        return L + [f"Not drawn: {c['error']}", ""]
    paper = c["paper_peak_mps2"]
    L.append(f"Smooth rail, {c['speed_kmh']:g} km/h, {c.get('cars')} car(s): peak deck acceleration (largest over the "
             f"stations, raw) against the deck mass per rail, each deck keeping T1 = 0.18 s (ttbi_studies/calibration.py); "
             f"paper: {paper} m/s². Figure: `figures/{c['figure']}`.")
    L += ["", "| mass per rail (t/m) | ballast shear across the bridge ends | peak (m/s²) | loaded f1 (Hz) | "
          "against the paper (20 %) |", "|---|---|---|---|---|"]
    for key, rows in c["curves"].items():
        for r in rows:
            f1 = r.get("loaded_f1_Hz")
            L.append(f"| {r['mass_t_per_m']:g} | {'yes' if key == 'shear_at_bridge_ends' else 'no'} | "
                     f"{r['peak_mps2']:.4f} | {_fmt(f1, 1, 3)} | {rel_verdict(r['peak_mps2'], paper)} |")
    ch = c.get("chosen")
    if ch:
        L += ["", f"The calibrated family uses {c['chosen_mass_t_per_m']:g} t/m per rail without shear across the bridge "
              f"ends: {ch['peak_mps2']:.4f} m/s² ({100 * (ch['peak_mps2'] / paper - 1):+.0f} % of the paper's value)."]
    L.append("")
    return L


def _grid_speeds(results: dict) -> dict:
    """family -> the grid speeds the run used (results.json; older results: the families' defaults)."""
    return results.get("grid_speeds_kmh") or {f.key: f.grid_speeds_full for f in ps.FAMILIES.values()
                                                if f.key in results.get("families", {})}


def _speeds_text(speeds) -> str:
    if isinstance(speeds, dict):
        return f"{speeds['start']}-{speeds['stop']} km/h in steps of {speeds['step']}"
    return ", ".join(f"{v:g}" for v in speeds) + " km/h"


def run_lines(sweeps: dict, run_info: dict) -> list:
    L = ["## Run", "", "| study | cases | done | failed | folder |", "|---|---|---|---|---|"]
    for study, sw in sweeps.items():
        cases = load_study(sw)
        done = sum(1 for _, r in cases if ok(r))
        failed = sum(1 for _, r in cases if r is not None and r.get("status") == "failed")
        L.append(f"| {study} | {len(cases)} | {done} | {failed} | `studies/{Path(sw.output_dir).name}` |")
    L += ["", f"Wall time of this invocation: {run_info['wall_time_s']:.1f} s for the {run_info['ran']} case(s) run "
          f"({run_info['skipped']} finished earlier and skipped) on {run_info['workers']} worker(s), "
          f"{run_info.get('total_s', float('nan')):.0f} s in all (figures and report included); load average "
          f"{run_info.get('load_before', 'n/a')} before, {run_info.get('load_after', 'n/a')} after."]
    return L


def write_report(out: Path, results: dict, quick: bool, sweeps: dict, fig_files: dict, run_info: dict) -> str:
    """The markdown report (returned and written to out/report.md)."""
    L = ["# Reproduction of the RSSI bridge paper's findings", "",
         f"Generated {run_info['date']} by `python -m ttbi_studies.reproduce_paper{' --quick' if quick else ''}` on "
         f"{run_info['machine']}. Every number comes from `results.json` in this folder; the cases are in "
         "`studies/*/results.csv`.", ""]
    if quick:
        L += ["> **Quick mode**: a coarse subset on a one-car model with 30 m of track before and after the bridge. "
              "These are *not* the paper's cases; the verdicts show the report's form, not the models'.", ""]
    if results.get("missing_cases"):
        L += [f"> **Missing cases** (failed or not run): {results['missing_cases']}; the numbers leave them out.", ""]
    L += ["Bridge families: " + "; ".join(f"**{fam}**: {r['title']} (`{r['base']}`)"
                                         for fam, r in results.get("families", {}).items()) + ". "
          "Both: 16 m simply supported span, ballasted track, three 10-DOF cars (97.85 kN wheel load), R = 0.45 m. "
          "Max deck acceleration: the largest |a| over the seven 1/8-point sensors; wheel-rail forces are total "
          "contact forces (static load included). Grid speeds: "
          + "; ".join(f"{key} {_speeds_text(speeds)}" for key, speeds in _grid_speeds(results).items())
          + " (20 km/h steps keep the whole reproduction within 10 minutes on 2 cores; --paper-grid runs the "
          "light family at the paper's 10 km/h steps).", ""]
    L += findings_lines(results)
    L += ablation_lines(results)
    L += frequency_lines(results)
    L += band_lines(results)
    L += f11c_lines(results)
    L += mode2_lines(results)
    L += interface_lines(results)
    L += f12_lines(results)
    L += validation_lines(results)
    L += calibration_lines(results)
    L += ["## Figures", ""] + [f"- {key}: `figures/{name}`" for key, name in fig_files.items()] + [""]
    L += run_lines(sweeps, run_info)
    text = "\n".join(L) + "\n"
    atomic_write_text(out / "report.md", text)
    return text
