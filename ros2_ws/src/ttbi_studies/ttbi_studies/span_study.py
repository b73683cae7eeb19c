"""The paper's future work, other spans: the RSSI's effect on 10, 16, 25 and 40 m simply
supported decks (the RSSI bridge paper studies 16 m only).

    python -m ttbi_studies.span_study --output DIR [--quick] [--workers N | --scheduler ADDR | --serial]
    scripts/span_study.sh [--output DIR] ...

The bridges. The paper gives its 16 m bridge's periods only (T1 = 0.18 s); the calibrated deck
(docs/model.md) adds its mass, 67 t/m per rail. Other spans follow a stated relation: the same
mass per length and the same first frequency relative to EN 1991-2's lower limit of the first
natural frequency (6.4.4, Figure 6.10: n0 = 80 / L for 4 m <= L <= 20 m, 23.58 L^-0.592 for
20 m < L <= 100 m), which the 16 m deck exceeds by f1 / n0 = (1 / 0.18 s) / 5.0 Hz = 1.111:

    T1(L) = 0.18 s * n0(16 m) / n0(L),   A = m / rho,   I from T1 (simply supported Timoshenko beam,
                                                         ttbi_bridge.bridge_modes.second_moment_for_period_m4)

so T1 = 0.1125, 0.18, 0.2566 and 0.3389 s for 10, 16, 25 and 40 m. Everything else (track,
train, contact, RSSI of 60 mm x 1.5 mm, solver) is the calibrated scenario's; the RSSI sits at the
quarter point L / 4 (the paper's 4 m of 16 m), the sensors at the 1/8 points of each span.

Cases: every span at 100, 140 and 180 km/h, with the RSSI and on the smooth rail (24 cases).
Results (DIR/report.md, DIR/results.csv, DIR/figures/*.png): per span and speed the peak deck
acceleration (raw and EN 1990 filtered), the RSSI's effect on it, the peak wheel-rail force and
its rise over the smooth rail, the largest single ballast-deck connection force (train-induced).
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import io
import sys
from pathlib import Path

import numpy as np

from ttbi_common.scenario import load_scenario_file
from ttbi_contact.runner.simulation import resolve_scenario

from .calibration import bridge_section
from .spec import load_sweep
from .store import atomic_write_text
from .study_command import add_cluster_options, done_summaries, load_average, peak_deck, run_facts, run_sweeps

BASE = "paper_calibrated_140kmh_rssi_quarter"
SPANS_M = (10.0, 16.0, 25.0, 40.0)
SPEEDS_KMH = (100.0, 140.0, 180.0)
REFERENCE_SPAN_M, REFERENCE_PERIOD_S = 16.0, 0.18
QUICK = {"spans": (10.0, 25.0), "speeds": (140.0,),
         "set": {"vehicle.number_of_cars": 1, "track.approach_length_m": 30.0, "track.exit_length_m": 30.0}}


def en1991_lower_frequency_hz(span_m: float) -> float:
    """EN 1991-2 6.4.4, Figure 6.10: the lower limit of a deck's first natural frequency (Hz)."""
    return 80.0 / span_m if span_m <= 20.0 else 23.58 * span_m ** -0.592


def first_period_s(span_m: float) -> float:
    """T1(L) of the stated relation (module doc)."""
    return REFERENCE_PERIOD_S * en1991_lower_frequency_hz(REFERENCE_SPAN_M) / en1991_lower_frequency_hz(span_m)


def span_bridge(span_m: float, bridge: dict) -> dict:
    """The sweep values of the deck of one span (module doc)."""
    mass = float(bridge["area_m2"]) * float(bridge["density_kg_per_m3"])
    section = bridge_section(mass, dict(bridge, length_m=span_m), first_period_s(span_m))
    return {"bridge.length_m": span_m, "bridge.supports_m": [0.0, span_m], **section}


def span_sweep(out: Path, quick: bool = False):
    base = load_scenario_file(resolve_scenario(BASE))
    spans, speeds = (QUICK["spans"], QUICK["speeds"]) if quick else (SPANS_M, SPEEDS_KMH)
    rssi = base["irregularities"]["rssi"][0]
    cases = []
    for L in spans:
        for v in speeds:
            for kind in ("rssi", "smooth"):
                row = {"label": f"L{L:g}_v{v:g}_{kind}", **span_bridge(L, base["bridge"]), "vehicle.speed_kmh": v}
                row["irregularities.rssi"] = [dict(rssi, position_m=L / 4.0)] if kind == "rssi" else []
                cases.append(row)
    doc = {"name": "span_study", "description": "RSSI at L/4 on 10-40 m spans (calibrated deck family)",
           "base": BASE, "set": dict(QUICK["set"]) if quick else {}, "cases": cases}
    return load_sweep(doc, output=out / "studies" / "span_study"), spans, speeds


def span_rows(summaries: dict, spans, speeds) -> list:
    """One row per span and speed (SI units): the RSSI run beside the smooth one."""
    rows = []
    for L in spans:
        for v in speeds:
            r, s = summaries.get(f"L{L:g}_v{v:g}_rssi"), summaries.get(f"L{L:g}_v{v:g}_smooth")
            if r is None or s is None:
                continue
            acc_r, acc_rf = peak_deck(r)
            acc_s, acc_sf = peak_deck(s)
            rows.append({"span_m": L, "speed_kmh": v, "period_1_s": first_period_s(L),
                         "loaded_f1_Hz": r["verdict"]["deck"]["loaded_f1_Hz"],
                         "acc_rssi_mps2": acc_r, "acc_smooth_mps2": acc_s, "acc_effect_mps2": acc_r - acc_s,
                         "acc_en1990_rssi_mps2": acc_rf, "acc_en1990_smooth_mps2": acc_sf,
                         "force_rssi_N": r["max_wheel_rail_force_N"], "force_smooth_N": s["max_wheel_rail_force_N"],
                         "force_increase": r["max_wheel_rail_force_N"] / s["max_wheel_rail_force_N"] - 1.0,
                         "connection_rssi_N": r["max_local_interface_force_train_N"],
                         "connection_smooth_N": s["max_local_interface_force_train_N"]})
    return rows


def rows_csv(rows: list) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: repr(float(v)) if isinstance(v, (int, float)) else v for k, v in row.items()})
    return buf.getvalue()


def plot_spans(rows: list, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 4.2))
    for k, v in enumerate(sorted({r["speed_kmh"] for r in rows})):
        sel = [r for r in rows if r["speed_kmh"] == v]
        L = [r["span_m"] for r in sel]
        c = f"C{k}"
        a1.plot(L, [r["acc_en1990_rssi_mps2"] for r in sel], "-o", color=c, label=f"{v:g} km/h, RSSI")
        a1.plot(L, [r["acc_en1990_smooth_mps2"] for r in sel], "--s", color=c, mfc="none", label=f"{v:g} km/h, smooth")
        a2.plot(L, [r["acc_effect_mps2"] for r in sel], "-o", color=c, label=f"{v:g} km/h")
        a3.plot(L, [100 * r["force_increase"] for r in sel], "-o", color=c, label=f"{v:g} km/h")
    a1.set_ylabel("peak deck acceleration, EN 1990 filtered (m/s²)")
    a2.set_ylabel("RSSI effect on the raw peak deck acceleration (m/s²)")
    a3.set_ylabel("peak wheel-rail force over the smooth rail (%)")
    for a in (a1, a2, a3):
        a.set_xlabel("span (m)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("RSSI (60 mm x 1.5 mm cavity) at L/4 on the calibrated deck family", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def report(rows: list, run_line: str, quick: bool) -> str:
    lines = ["# The RSSI on other spans", "",
             "The paper's future work: spans other than its 16 m. Bridges of the calibrated deck family: "
             "67 t/m per rail, T1(L) = 0.18 s x n0(16 m) / n0(L) with n0 EN 1991-2's lower frequency limit of "
             "Figure 6.10 (ttbi_studies/span_study.py); the RSSI (60 mm x 1.5 mm cavity) at L/4; three cars.", ""]
    if quick:
        lines += ["**Quick run** (one car, 30 m approaches, two spans): not the study's cases.", ""]
    lines += ["| span (m) | T1 (s) | loaded f1 (Hz) | speed (km/h) | deck acc. RSSI / smooth, raw (m/s²) | RSSI effect "
              "(m/s²) | EN 1990 RSSI / smooth (m/s²) | wheel-rail force RSSI / smooth (kN) | rise | largest "
              "connection force, train (kN) RSSI / smooth |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['span_m']:g} | {r['period_1_s']:.4f} | {r['loaded_f1_Hz']:.3f} | {r['speed_kmh']:g} | "
                     f"{r['acc_rssi_mps2']:.4f} / {r['acc_smooth_mps2']:.4f} | {r['acc_effect_mps2']:+.4f} | "
                     f"{r['acc_en1990_rssi_mps2']:.4f} / {r['acc_en1990_smooth_mps2']:.4f} | "
                     f"{r['force_rssi_N'] / 1e3:.1f} / {r['force_smooth_N'] / 1e3:.1f} | {100 * r['force_increase']:+.0f} % | "
                     f"{r['connection_rssi_N'] / 1e3:.1f} / {r['connection_smooth_N'] / 1e3:.1f} |")
    lines += ["", "![Deck acceleration, RSSI effect and wheel-rail force against span](figures/span_study.png)", "",
              what_changes(rows), "", run_line, ""]
    return "\n".join(lines)


def what_changes(rows: list) -> str:
    """A few sentences on what the runs show (computed from them)."""
    if not rows:
        return "No case finished."
    by_span = {}
    for r in rows:
        by_span.setdefault(r["span_m"], []).append(r)
    effect = {L: float(np.mean([r["acc_effect_mps2"] for r in rs])) for L, rs in by_span.items()}
    rise = {L: float(np.mean([r["force_increase"] for r in rs])) for L, rs in by_span.items()}
    spans = sorted(by_span)
    return ("What changes with the span (means over the speeds): the RSSI's effect on the raw peak deck acceleration "
            + ", ".join(f"{effect[L]:+.4f} m/s² at {L:g} m" for L in spans)
            + "; the rise of the peak wheel-rail force "
            + ", ".join(f"{100 * rise[L]:+.0f} % at {L:g} m" for L in spans)
            + ". The impact is the wheel's and the rail's, nearly the same on every span; how much of it reaches the "
              "deck depends on the deck's mass and frequencies.")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ttbi-span-study", description="The RSSI on 10-40 m spans (docs/studies.md).")
    p.add_argument("--output", "-o", default="output/span_study", help="output folder (a rerun continues it)")
    p.add_argument("--quick", action="store_true", help="two spans, one speed, one car (for tests)")
    add_cluster_options(p)
    args = p.parse_args(argv)
    started, load_before = _dt.datetime.now(), load_average()
    out = Path(args.output)
    sweep, spans, speeds = span_sweep(out, args.quick)
    runner, outcome = run_sweeps([sweep], out, args)
    if outcome == 2:
        return 2
    if outcome.interrupted:
        return 130
    rows = span_rows(done_summaries(runner, sweep), spans, speeds)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    if rows:
        plot_spans(rows, out / "figures" / "span_study.png")
    atomic_write_text(out / "results.csv", rows_csv(rows))
    atomic_write_text(out / "report.md", report(rows, run_facts(outcome, started, load_before), args.quick))
    print(f"span study: {len(rows)} span/speed pairs; report {out / 'report.md'}")
    return 0 if outcome.failed == 0 and len(rows) == len(spans) * len(speeds) else 1


if __name__ == "__main__":
    sys.exit(main())
