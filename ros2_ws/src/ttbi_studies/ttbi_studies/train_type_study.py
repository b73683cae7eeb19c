"""The paper's future work, other trains: a freight train against the passenger train over the
RSSI, on the calibrated 16 m deck.

    python -m ttbi_studies.train_type_study --output DIR [--quick] [--workers N | --scheduler ADDR | --serial]
    scripts/train_type_study.sh [--output DIR] ...

Trains: the bundled passenger train (three of the paper's cars, 97.85 kN per wheel and rail)
and three loaded Sgmmns freight wagons on Y25 bogies (ttbi_studies.freight_wagon: 22.5 t axles,
110.4 kN per wheel and rail, 8.0 m bogie centres, 1.8 m axle spacing; its sources and what is
not sourced are stated there). Both at 60, 80, 100 and 120 km/h (the freight wagon's range),
with the paper's RSSI (60 mm x 1.5 mm cavity at x = 4 m, L/4) and on the smooth rail: 16 cases
on ``paper_calibrated_140kmh_rssi_quarter``.

Results (DIR/report.md, DIR/results.csv, DIR/figures/train_types.png): per train and speed the
peak wheel-rail force and its rise over the smooth rail, the peak deck acceleration (raw and EN
1990 filtered) and the RSSI's effect on it, the largest single ballast-deck connection force
(train-induced) and the car bodies' peak acceleration.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

import numpy as np

from .freight_wagon import freight_vehicle_section
from .span_study import rows_csv
from .spec import load_sweep
from .store import atomic_write_text
from .study_command import add_cluster_options, done_summaries, load_average, peak_deck, run_facts, run_sweeps

BASE = "paper_calibrated_140kmh_rssi_quarter"
SPEEDS_KMH = (60.0, 80.0, 100.0, 120.0)
TRAINS = ("passenger", "freight")
QUICK = {"speeds": (100.0,),
         "set": {"track.approach_length_m": 30.0, "track.exit_length_m": 30.0}, "cars": 1}


def train_sweep(out: Path, quick: bool = False):
    speeds = QUICK["speeds"] if quick else SPEEDS_KMH
    cars = QUICK["cars"] if quick else 3
    cases = []
    for train in TRAINS:
        for v in speeds:
            for kind in ("rssi", "smooth"):
                row = {"label": f"{train}_v{v:g}_{kind}", "vehicle.speed_kmh": v, "vehicle.number_of_cars": cars}
                if train == "freight":
                    row["vehicle"] = freight_vehicle_section(cars, v)
                if kind == "smooth":
                    row["irregularities.rssi"] = []
                cases.append(row)
    doc = {"name": "train_type_study", "description": "freight against passenger train over the RSSI (calibrated deck)",
           "base": BASE, "set": dict(QUICK["set"]) if quick else {}, "cases": cases}
    return load_sweep(doc, output=out / "studies" / "train_type_study"), speeds


def train_rows(summaries: dict, speeds) -> list:
    rows = []
    for train in TRAINS:
        for v in speeds:
            r, s = summaries.get(f"{train}_v{v:g}_rssi"), summaries.get(f"{train}_v{v:g}_smooth")
            if r is None or s is None:
                continue
            acc_r, acc_rf = peak_deck(r)
            acc_s, acc_sf = peak_deck(s)
            rows.append({"train": train, "speed_kmh": v, "static_wheel_load_N": r["static_wheel_load_N"],
                         "force_rssi_N": r["max_wheel_rail_force_N"], "force_smooth_N": s["max_wheel_rail_force_N"],
                         "force_increase": r["max_wheel_rail_force_N"] / s["max_wheel_rail_force_N"] - 1.0,
                         "acc_rssi_mps2": acc_r, "acc_smooth_mps2": acc_s, "acc_effect_mps2": acc_r - acc_s,
                         "acc_en1990_rssi_mps2": acc_rf, "acc_en1990_smooth_mps2": acc_sf,
                         "connection_rssi_N": r["max_local_interface_force_train_N"],
                         "connection_smooth_N": s["max_local_interface_force_train_N"],
                         "body_acc_rssi_mps2": max(r["max_body_acc_mps2"].values()),
                         "contact_loss_steps_rssi": float(r["contact_loss_steps"])})
    return rows


def plot_trains(rows: list, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 4.2))
    for k, train in enumerate(TRAINS):
        sel = [r for r in rows if r["train"] == train]
        v = [r["speed_kmh"] for r in sel]
        c = f"C{k}"
        a1.plot(v, [r["force_rssi_N"] / 1e3 for r in sel], "-o", color=c, label=f"{train}, RSSI")
        a1.plot(v, [r["force_smooth_N"] / 1e3 for r in sel], "--s", color=c, mfc="none", label=f"{train}, smooth")
        a2.plot(v, [r["acc_en1990_rssi_mps2"] for r in sel], "-o", color=c, label=f"{train}, RSSI")
        a2.plot(v, [r["acc_en1990_smooth_mps2"] for r in sel], "--s", color=c, mfc="none", label=f"{train}, smooth")
        a3.plot(v, [r["connection_rssi_N"] / 1e3 for r in sel], "-o", color=c, label=f"{train}, RSSI")
        a3.plot(v, [r["connection_smooth_N"] / 1e3 for r in sel], "--s", color=c, mfc="none", label=f"{train}, smooth")
    a1.set_ylabel("peak wheel-rail force (kN)")
    a2.set_ylabel("peak deck acceleration, EN 1990 filtered (m/s²)")
    a3.set_ylabel("largest ballast-deck connection force, train (kN)")
    for a in (a1, a2, a3):
        a.set_xlabel("speed (km/h)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Freight against passenger train, RSSI 60 mm x 1.5 mm at L/4, calibrated 16 m deck", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def report(rows: list, run_line: str, quick: bool) -> str:
    lines = ["# Freight against passenger train over the RSSI", "",
             "The paper's future work: other trains. Three passenger cars (the paper's, 97.85 kN per wheel and rail) "
             "against three loaded Sgmmns freight wagons on Y25 bogies (110.4 kN; ttbi_studies/freight_wagon.py: the "
             "wagon's mass and geometry from its maker's specification, the bogie's axle spacing from the Y25's; its "
             "bogie and wheelset masses and spring rates are the passenger car's scaled, as no published values were "
             "found). Calibrated 16 m deck, RSSI (60 mm x 1.5 mm cavity) at x = 4 m.", ""]
    if quick:
        lines += ["**Quick run** (one car each, 30 m approaches, one speed): not the study's cases.", ""]
    lines += ["| train | speed (km/h) | static wheel load (kN) | wheel-rail force RSSI / smooth (kN) | rise | deck acc. raw "
              "RSSI / smooth (m/s²) | EN 1990 RSSI / smooth (m/s²) | largest connection force, train, RSSI / smooth "
              "(kN) | car body (m/s²) | contact loss steps |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['train']} | {r['speed_kmh']:g} | {r['static_wheel_load_N'] / 1e3:.2f} | "
                     f"{r['force_rssi_N'] / 1e3:.1f} / {r['force_smooth_N'] / 1e3:.1f} | {100 * r['force_increase']:+.0f} % | "
                     f"{r['acc_rssi_mps2']:.4f} / {r['acc_smooth_mps2']:.4f} | "
                     f"{r['acc_en1990_rssi_mps2']:.4f} / {r['acc_en1990_smooth_mps2']:.4f} | "
                     f"{r['connection_rssi_N'] / 1e3:.1f} / {r['connection_smooth_N'] / 1e3:.1f} | "
                     f"{r['body_acc_rssi_mps2']:.3f} | {r['contact_loss_steps_rssi']:.0f} |")
    lines += ["", "![Wheel-rail force, deck acceleration and connection force against speed](figures/train_types.png)",
              "", what_changes(rows), "", run_line, ""]
    return "\n".join(lines)


def what_changes(rows: list) -> str:
    if not rows:
        return "No case finished."
    mean = {}
    for train in TRAINS:
        sel = [r for r in rows if r["train"] == train]
        if sel:
            mean[train] = {key: float(np.mean([r[key] for r in sel]))
                           for key in ("force_rssi_N", "force_increase", "acc_en1990_rssi_mps2", "acc_effect_mps2")}
    parts = [f"{t}: peak wheel-rail force {m['force_rssi_N'] / 1e3:.0f} kN ({100 * m['force_increase']:+.0f} % over "
             f"the smooth rail), EN 1990 deck acceleration {m['acc_en1990_rssi_mps2']:.4f} m/s², RSSI effect on the raw "
             f"deck peak {m['acc_effect_mps2']:+.4f} m/s²" for t, m in mean.items()]
    return "What changes (means over the speeds): " + "; ".join(parts) + "."


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="ttbi-train-type-study",
                                description="Freight against passenger train over the RSSI (docs/studies.md).")
    p.add_argument("--output", "-o", default="output/train_type_study", help="output folder (a rerun continues it)")
    p.add_argument("--quick", action="store_true", help="one speed, one car each (for tests)")
    add_cluster_options(p)
    args = p.parse_args(argv)
    started, load_before = _dt.datetime.now(), load_average()
    out = Path(args.output)
    sweep, speeds = train_sweep(out, args.quick)
    runner, outcome = run_sweeps([sweep], out, args)
    if outcome == 2:
        return 2
    if outcome.interrupted:
        return 130
    rows = train_rows(done_summaries(runner, sweep), speeds)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    if rows:
        plot_trains(rows, out / "figures" / "train_types.png")
    atomic_write_text(out / "results.csv", rows_csv(rows))
    atomic_write_text(out / "report.md", report(rows, run_facts(outcome, started, load_before), args.quick))
    print(f"train type study: {len(rows)} train/speed pairs; report {out / 'report.md'}")
    return 0 if outcome.failed == 0 and len(rows) == len(TRAINS) * len(speeds) else 1


if __name__ == "__main__":
    sys.exit(main())
