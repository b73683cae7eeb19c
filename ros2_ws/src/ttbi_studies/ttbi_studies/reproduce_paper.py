"""Reproduce the RSSI bridge paper's figures 6 and 8 to 14 on two bridge families, with a contact-model
ablation, and write a finding-by-finding report.

    python -m ttbi_studies.reproduce_paper --output DIR [--quick] [--workers N | --scheduler ADDR | --serial]

Runs the studies of ttbi_studies.paper_studies through the sweep machinery (all sweeps at once
on one Dask cluster; a rerun into the same DIR skips finished cases, so it only re-plots), then
writes into DIR::

    report.md        the findings table (paper says / we get / reproduced / why / shown by), the
                     ablation, frequencies and critical speeds, band split, interface forces, Figure 8
    results.json     every number the report quotes (SI units), machine-readable
    figures/         fig06_contact_path.png, fig08_validation.png, ablation_contact.png,
                     calibration_deck_mass.png, and per bridge family fig09 ... fig14, f11c_force_band,
                     mode2_places, f12_interface (<name>_<family>.png)
    studies/paper_<study>/   the sweep folders (results.csv, cases/*.json, histories)

Modules: paper_studies (what runs), paper_results and paper_validation (the numbers),
paper_explanations (the quantities behind the findings we do not reproduce), paper_figures,
paper_maps and paper_explain_figures (the plots), paper_findings (the verdicts), paper_report
(report.md).

``--quick``: a coarse subset on a one-car model (paper_studies.QUICK_SET), for tests; its numbers
are not the paper's cases and the report says so.

Exit status 0 when every case ran; 1 when some failed (the report marks what is missing);
2 for a bad argument or an unreachable scheduler; 130 when interrupted.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
import time
from pathlib import Path

import numpy as np

from ttbi_common.machine import describe_machine, load_average
from ttbi_common.scenario import ScenarioError

from . import paper_studies as ps
from .execute import SchedulerUnreachable, SweepRunner, dask_client
from .paper_explanations import explain_family
from .paper_results import ablation_results, family_results, missing_cases
from .spec import load_sweep
from .store import atomic_write_text

FIGURES = {"fig06": "fig06_contact_path.png", "fig08": "fig08_validation.png",
           "ablation": "ablation_contact.png", "calibration": "calibration_deck_mass.png"}
FAMILY_FIGURES = {"fig09": "fig09_time_histories", "fig10": "fig10_deck_spectra", "fig11": "fig11_max_bridge_acc",
                  "fig12": "fig12_interface_force", "fig13": "fig13_rssi_length", "fig14": "fig14_rssi_amplitude",
                  "f11c": "f11c_force_band", "mode2": "mode2_places", "f12": "f12_interface"}


RUN_ORDER = ("fig08_biggs", "fig08_sinusoidal", "fig09", "calibration", "fig14", "ablation_b", "ablation_c",
             "mode2", "mode2_paper_f2", "fig13", "f12_ablation", "grid_smooth", "speed_length", "calibrated_grid", "grid")
"""Sweeps are submitted in this order (by the end of their key): the short studies first, so that
an interrupted or late run has them; the grids, the largest, last."""


def available_families() -> list:
    """The bridge families whose bundled base scenario exists."""
    from ttbi_contact.runner.simulation import bundled_scenarios
    names = set(bundled_scenarios())
    return [f for f in ps.FAMILIES.values() if f.base in names]


def figure_names(families) -> dict:
    """figure key -> file name of everything the reproduction draws for these families."""
    out = dict(FIGURES)
    for fam in families:
        out.update({f"{k}_{fam.key}": f"{stem}_{fam.key}.png" for k, stem in FAMILY_FIGURES.items()})
    return out


def build_sweeps(output: Path, quick: bool, families, paper_grid: bool = False) -> dict:
    """study key -> validated Sweep writing into output/studies/<sweep name>."""
    from .calibration import calibration_sweep
    docs = ps.paper_sweeps(quick, families, paper_grid)
    docs["calibration"] = calibration_sweep(quick)
    order = sorted(docs, key=lambda k: next(i for i, s in enumerate(RUN_ORDER) if k.endswith(s)))
    return {key: load_sweep(docs[key], output=output / "studies" / docs[key]["name"]) for key in order}


def family_sweeps(sweeps: dict, family) -> dict:
    """The sweeps of one family, keyed without the family prefix."""
    keys = list(ps.STUDY_NAMES) + [f"ablation_{v}" for v in ps.VARIANTS]
    return {k: sweeps[family.prefix + k] for k in keys if family.prefix + k in sweeps}


def calibration_results(sweep, fig_dir: Path) -> dict:
    """The deck-mass calibration curve (ttbi_studies.calibration) and its figure."""
    from . import calibration
    curve = calibration.calibration_curve(sweep)
    if not any(curve["curves"].values()):
        return {"error": "no calibration case finished", **curve}
    calibration.plot_calibration(curve, fig_dir / FIGURES["calibration"])
    return {"figure": FIGURES["calibration"], **curve}


def compute_all(sweeps: dict, families) -> tuple[dict, dict]:
    """(results, data) of every study: the families, the ablation, Figures 6 and 8."""
    from .paper_figures import figure6_data
    from .paper_validation import fig08_results

    fig6 = figure6_data()
    res = {"missing_cases": missing_cases(sweeps), "families": {}, "ablation": {}}
    data = {"fig06": fig6, "families": {}}
    res["fig06_depth_m"] = {f"{r:.2f}": d["depth_m"] for r, d in fig6["radii"].items()}
    res["fig06_two_point_positions"] = {f"{r:.2f}": len(d["two_point_x_m"]) for r, d in fig6["radii"].items()}
    for fam in families:
        fs = family_sweeps(sweeps, fam)
        r, d = family_results(fam, fs)
        explain_family(fs, r, d)
        r["fig06_depth_m"] = res["fig06_depth_m"]["0.45"]
        res["families"][fam.key], data["families"][fam.key] = r, d
        res["ablation"][fam.key] = ablation_results(fs)
    data["fig08"] = fig08_results(sweeps, res)
    return res, data


def make_figures(out: Path, res: dict, data: dict, families) -> dict:
    """Write the PNG figures that have data; return key -> file name."""
    import matplotlib
    matplotlib.use("Agg")
    from . import paper_explain_figures as pe
    from . import paper_figures as pf
    from . import paper_maps as pm
    from .paper_findings import follow_length_m

    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    names = figure_names(families)
    files = {}

    def draw(key, fn, *args):
        fn(*args, fig_dir / names[key])
        files[key] = names[key]

    draw("fig06", pf.plot_figure6, data["fig06"])
    if data.get("fig08"):
        draw("fig08", pf.plot_figure8, data["fig08"], res.get("fig08", {}))
    if any(res["ablation"].values()):
        draw("ablation", pf.plot_ablation, res["ablation"], {k: r["title"] for k, r in res["families"].items()})
    for fam in families:
        r, d, k = res["families"][fam.key], data["families"][fam.key], fam.key
        title = fam.title
        if d["fig09"]:
            files[f"fig09_{k}"] = names[f"fig09_{k}"]
            pf.plot_figure9(d["fig09"], fig_dir / names[f"fig09_{k}"], title)
            files[f"fig10_{k}"] = names[f"fig10_{k}"]
            pf.plot_figure10(d["fig09"], r["frequencies_Hz"], fig_dir / names[f"fig10_{k}"], title,
                             r.get("frequencies_source", "loaded"))
        if np.isfinite(d["grid"]["acc_mps2"]).any():
            files[f"fig11_{k}"] = names[f"fig11_{k}"]
            pm.plot_figure11(d["grid"], fig_dir / names[f"fig11_{k}"], r.get("critical_speeds", []), title)
            files[f"fig12_{k}"] = names[f"fig12_{k}"]
            pm.plot_figure12(d["grid"], fig_dir / names[f"fig12_{k}"], title)
        if d["fig13"]["rows"]:
            files[f"fig13_{k}"] = names[f"fig13_{k}"]
            pm.plot_figure13(d["fig13"], fig_dir / names[f"fig13_{k}"], title, follow_m=follow_length_m(0.5e-3, 0.45))
        if d["fig14"]["rows"]:
            files[f"fig14_{k}"] = names[f"fig14_{k}"]
            pm.plot_figure14(d["fig14"], fig_dir / names[f"fig14_{k}"], title)
        for key, ready, plot in (("f11c", r.get("f11c_grid"), pe.plot_f11c), ("mode2", r.get("mode2"), pe.plot_mode2),
                                 ("f12", r.get("f12_definitions"), pe.plot_f12)):
            if ready:
                files[f"{key}_{k}"] = names[f"{key}_{k}"]
                plot(r, fig_dir / names[f"{key}_{k}"], title)
    return files


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(type(obj).__name__)


def _parse(argv):
    p = argparse.ArgumentParser(prog="ttbi-reproduce-paper", description="Reproduce the paper's figures 6, 8-14 on "
                                "two bridge families with a contact-model ablation, and write a report.")
    p.add_argument("--output", "-o", required=True, help="output folder (a rerun into it skips finished cases)")
    p.add_argument("--quick", action="store_true", help="coarse subset on a one-car model (for tests)")
    p.add_argument("--paper-grid", action="store_true",
                   help="the light family's grid at the paper's 10 km/h steps (153 cases; about 5 min more)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", "-n", type=int, help="local worker processes (default: CPUs available)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler")
    where.add_argument("--serial", action="store_true", help="run the cases one by one in this process")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: write the figures and the report from the cases finished so far")
    return p.parse_args(argv)


def _run(sweeps: dict, args):
    """Run the pending cases; returns the outcome, or an exit status (2) for an unreachable scheduler."""
    runner = SweepRunner(list(sweeps.values()), log=None if args.quiet else sys.stderr)
    pending, _ = runner.plan()
    if args.serial or not pending:
        return runner.run_serial()
    try:
        with dask_client(args.scheduler, args.workers) as client:
            return runner.run_dask(client)
    except SchedulerUnreachable as exc:
        print(f"error: --scheduler: {exc}", file=sys.stderr)
        return 2


def _report_only(sweeps: dict):
    """The outcome of running nothing: the finished cases count as skipped (nothing is written
    into the sweep folders, so this may read a folder another run is still filling)."""
    from .execute import SweepOutcome
    from .paper_results import load_study, ok
    done = sum(ok(rec) for sw in sweeps.values() for _, rec in load_study(sw))
    return SweepOutcome(total=sum(len(sw.cases) for sw in sweeps.values()), skipped=done)


def main(argv=None) -> int:
    args = _parse(argv)
    out = Path(args.output)
    t0, wall0, load_before = _dt.datetime.now(), time.monotonic(), load_average()
    families = available_families()
    try:
        sweeps = build_sweeps(out, args.quick, families, args.paper_grid)
    except ScenarioError as exc:                 # would be a bug in paper_studies
        print(f"error: {exc}", file=sys.stderr)
        return 2
    outcome = _report_only(sweeps) if args.report_only else _run(sweeps, args)
    if outcome == 2:
        return 2
    if outcome.interrupted:
        print("interrupted; rerun the same command to continue", file=sys.stderr)
        return 130
    res, data = compute_all(sweeps, families)
    res["quick"] = args.quick
    res["grid_speeds_kmh"] = {f.key: ps.grid_speeds(f, args.quick, args.paper_grid) for f in families}
    files = make_figures(out, res, data, families)
    res["calibration"] = calibration_results(sweeps["calibration"], out / "figures")
    if res["calibration"].get("figure"):
        files["calibration"] = res["calibration"]["figure"]
    run_info = {"date": t0.strftime("%Y-%m-%d %H:%M"), "machine": describe_machine(), "wall_time_s": outcome.wall_time_s,
                "ran": outcome.done + outcome.failed, "skipped": outcome.skipped, "workers": outcome.workers,
                "load_before": load_before, "load_after": load_average(), "total_s": time.monotonic() - wall0}
    res["run"], res["figures"] = run_info, files
    from .paper_report import write_report
    write_report(out, res, args.quick, sweeps, files, run_info)
    atomic_write_text(out / "results.json", json.dumps(res, indent=1, default=_json_default) + "\n")
    print(f"report {out / 'report.md'}; figures in {out / 'figures'}; "
          f"{outcome.done} case(s) run, {outcome.skipped} skipped, {outcome.failed} failed")
    return 0 if not res["missing_cases"] else 1


if __name__ == "__main__":
    sys.exit(main())
