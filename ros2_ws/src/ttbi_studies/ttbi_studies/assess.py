"""The EN 1991-2 6.4.6 dynamic check of a bridge with the ten HSLM-A trains, on Dask.

    python -m ttbi_studies.assess SCENARIO --line-speed KMH [--trains A1-A10] [--start-speed KMH]
                                  [--output DIR] [--workers N | --scheduler ADDR | --serial]
                                  [--interaction-damping] [--keep-track-lengths] [--quiet]
    scripts/assess.sh SCENARIO --line-speed KMH ...      (the same)

Every chosen train (moving forces of P / 2 per rail, hslm_cases.py) runs over its speed grid
(hslm_speeds.py: 40 m/s, or --start-speed, to 1.2 x the line speed, refined around each
resonant speed v = n0 D / i) as one sweep per train on the sweep machinery (execute, store: a
rerun into the same DIR skips finished cases). Then, into DIR::

    report.md              verdict, the check's inputs, results per train, figures (hslm_report)
    results.json           every number of the report (SI units; speeds in km/h)
    results.csv            one row per train and speed: EN 1990 peak, station, raw peak, y_dyn,
                           y_stat, 1 + phi'_dyn
    figures/               acceleration.png, amplification.png, governing_pass.png
    assessed_scenario.yaml the bridge as assessed (the sweeps' base)
    studies/hslm_<train>/  the sweeps (results.csv, cases/*.json)

and prints the verdict. Exit status: 0 when every case ran (the verdict, PASS or FAIL, is in the
output); 1 when some case failed; 2 for a bad argument, scenario or unreachable scheduler;
130 when interrupted (a rerun continues).
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import io
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from ttbi_common.machine import describe_machine, load_average
from ttbi_common.output_lock import OutputLockedError, acquire_output_lock
from ttbi_common.scenario import ScenarioError, load_scenario_file
from ttbi_vehicle.hslm import HSLM_NAMES

from . import hslm_cases as hc
from .execute import SchedulerUnreachable, SweepRunner, dask_client, run_case
from .hslm_results import deflection_station, envelope, governing, static_peak_m, train_curve
from .hslm_speeds import DESIGN_SPEED_FACTOR, EN1991_START_MPS
from .store import atomic_write_text

MAX_LINE_SPEED_KMH = 500.0
"""Largest line speed accepted (km/h): 1.2 x it stays within the vehicle's 600 km/h."""


def parse_trains(text: str) -> list:
    """'A1-A10', 'A1,A3,A5', 'A2-A4,A9' -> the train names in table order; ScenarioError otherwise."""
    chosen = set()
    for part in str(text).replace(" ", "").split(","):
        m = re.fullmatch(r"(A\d+)(?:-(A\d+))?", part)
        if not m or m.group(1) not in HSLM_NAMES or (m.group(2) and m.group(2) not in HSLM_NAMES):
            raise ScenarioError("--trains", text, "expected HSLM-A names A1 ... A10, a range A1-A10 or a comma list "
                                "such as A1,A3,A5")
        first = HSLM_NAMES.index(m.group(1))
        last = HSLM_NAMES.index(m.group(2)) if m.group(2) else first
        if last < first:
            raise ScenarioError("--trains", text, f"the range {part} runs backwards; write it A{first + 1}-... "
                                "with the lower number first")
        chosen.update(HSLM_NAMES[first:last + 1])
    return [n for n in HSLM_NAMES if n in chosen]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ttbi-assess", description="EN 1991-2 dynamic check of a bridge with the "
                                "HSLM-A trains (docs/assessment.md).")
    p.add_argument("scenario", help="scenario YAML file or bundled name (its track, bridge and sensors are assessed)")
    p.add_argument("--line-speed", type=float, required=True, help="maximum line speed at the site (km/h)")
    p.add_argument("--trains", default="A1-A10", help="HSLM-A trains, e.g. A1-A10 (default), A1,A3 or A2-A4")
    p.add_argument("--start-speed", type=float, default=None,
                   help=f"lowest speed (km/h; default {3.6 * EN1991_START_MPS:g}, EN 1991-2 6.4.6.2(3): 40 m/s)")
    p.add_argument("--output", "-o", help="output folder (default output/assess/<scenario name>); a rerun "
                   "into it skips finished cases")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", "-n", type=int, help="local worker processes (default: CPUs available)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    where.add_argument("--serial", action="store_true", help="run the cases one by one in this process")
    p.add_argument("--interaction-damping", action="store_true",
                   help="add EN 1991-2 Figure 6.15's additional damping (vehicle-bridge interaction, spans < 30 m)")
    p.add_argument("--keep-track-lengths", action="store_true",
                   help="keep the scenario's approach and exit lengths (default: the rule of docs/model.md)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    return p


def _check_args(args) -> tuple:
    """(trains, v_start km/h, v_max km/h); ScenarioError naming the option otherwise."""
    if not (np.isfinite(args.line_speed) and 0.0 < args.line_speed <= MAX_LINE_SPEED_KMH):
        raise ScenarioError("--line-speed", args.line_speed, f"must be in (0, {MAX_LINE_SPEED_KMH:g}] km/h")
    v_max = DESIGN_SPEED_FACTOR * args.line_speed
    v_start = 3.6 * EN1991_START_MPS if args.start_speed is None else args.start_speed
    if not (np.isfinite(v_start) and 1.0 <= v_start < v_max):
        raise ScenarioError("--start-speed", v_start, f"must be >= 1 km/h and below the Maximum Design Speed "
                            f"1.2 x --line-speed = {v_max:g} km/h")
    if args.workers is not None and args.workers < 1:
        raise ScenarioError("--workers", args.workers, "must be >= 1")
    return parse_trains(args.trains), v_start, v_max


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(type(obj).__name__)


def prepare(args) -> dict:
    """Everything before a case runs: the arguments and the scenario checked, the bridge as
    assessed built once (its loaded frequencies, deflection station, static peaks), the speed
    grids and sweeps. ScenarioError on the first problem."""
    from ttbi_contact.runner.simulation import build_simulation, resolve_scenario

    trains, v_start, v_max = _check_args(args)
    path = resolve_scenario(args.scenario)
    given = load_scenario_file(path)
    scenario = hc.assessed_scenario(given, args.keep_track_lengths, args.interaction_damping)
    sim = build_simulation(scenario)
    tb = sim.track_bridge
    f1, _, f3 = tb.loaded_bridge_frequencies_Hz(3)
    zeta = float(tb.bridge.damping_ratio)
    plans = hc.train_plans(trains, v_start, v_max, f1, zeta)
    hc.check_cases(scenario, plans)
    station_index = deflection_station(tb)
    out = Path(args.output) if args.output else Path("output") / "assess" / Path(path).stem
    ballasted = tb.track.model == "ballasted"
    from ttbi_contact.assessment.en1990 import (EN1990_BALLASTED_LIMIT_MPS2, EN1990_DIRECT_FASTENED_LIMIT_MPS2,
                                                en1990_cutoff_hz)
    info = {"scenario": str(scenario.get("name", Path(path).stem))[:-len("_hslm")], "scenario_path": str(path),
            "description": given.get("description", ""), "span_m": float(tb.bridge.length_m),
            "f1_Hz": float(f1), "f3_Hz": float(f3), "cutoff_Hz": en1990_cutoff_hz(f1, f3),
            "damping_ratio": zeta, "damping_modes": list(tb.bridge.damping_modes),
            "scenario_damping_ratio": float((given["bridge"].get("damping") or {}).get("ratio", 0.02)),
            "interaction_damping": bool(args.interaction_damping),
            "additional_damping_percent": hc.additional_damping_percent(tb.bridge.length_m),
            "track": "ballasted track" if ballasted else "direct fastening",
            "limit_mps2": EN1990_BALLASTED_LIMIT_MPS2 if ballasted else EN1990_DIRECT_FASTENED_LIMIT_MPS2,
            "track_lengths": (f"approach {-tb.rail_line.start_m:.1f} m and exit {tb.rail_line.end_m - tb.bridge.length_m:.1f} m "
                              + ("(the scenario's)" if args.keep_track_lengths else "(the rule of docs/model.md)"))
            if ballasted else "none (the forces act on the bridge beam)",
            "step_s": float(scenario["solver"]["coarse_step_s"]),
            "sample_rate_Hz": float(tb.sensors.sample_rate_Hz), "trains": trains, "line_speed_kmh": float(args.line_speed),
            "max_speed_kmh": float(v_max), "start_speed_kmh": float(v_start),
            "deflection_station": tb.station_names[station_index],
            "static_peak_m": {n: static_peak_m(tb, n, station_index) for n in trains}}
    return {"info": info, "scenario": scenario, "plans": plans, "out": out, "sim": sim}


def run_cases(sweeps: list, args):
    """Run the pending cases; the outcome, or 2 for an unreachable scheduler."""
    runner = SweepRunner(sweeps, log=None if args.quiet else sys.stderr)
    pending, _ = runner.plan()
    if args.serial or not pending:
        return runner, runner.run_serial()
    try:
        with dask_client(args.scheduler, args.workers) as client:
            return runner, runner.run_dask(client)
    except SchedulerUnreachable as exc:
        print(f"error: --scheduler: {exc}", file=sys.stderr)
        return runner, 2


def governing_pass(scenario: dict, gov: dict, out: Path, info: dict) -> str | None:
    """Run the governing case again with its histories (in this process) and draw it; the figure's path."""
    from ttbi_contact.assessment.en1990 import en1990_filter
    from ttbi_common.sampling import sample_rate_hz
    from .hslm_figures import plot_governing_pass

    if "train" not in gov:
        return None
    s = json.loads(json.dumps(scenario))
    s["vehicle"] = dict(s["vehicle"], hslm=gov["train"], speed_kmh=gov["speed_kmh"])
    res = run_case(s, None, ("histories",))
    if res["status"] != "done":
        return None
    h = res["histories"]
    names = res["summary"]["verdict"]["deck"]["stations"]
    k = [d["station"] for d in names].index(gov["station"])
    t = h["sample_t_s"]
    acc = h["bridge_acc_mps2"][:, k]
    filtered = en1990_filter(acc, sample_rate_hz(t), info["cutoff_Hz"])
    path = out / "figures" / "governing_pass.png"
    plot_governing_pass(t, acc, filtered, h["bridge_disp_m"][:, k], gov["station"], path,
                        f"governing pass: HSLM-{gov['train']} at {gov['speed_kmh']:.2f} km/h on {info['scenario']}")
    return str(path)


def results_csv(curves: list) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["train", "speed_kmh", "en1990_peak_mps2", "station", "raw_peak_mps2", "y_dyn_m", "y_stat_m",
                "amplification"])
    for c in curves:
        for i, v in enumerate(c.speeds_kmh):
            w.writerow([c.name, repr(float(v)), repr(float(c.acc_mps2[i])), c.acc_station[i] or "",
                        repr(float(c.raw_acc_mps2[i])), repr(float(c.disp_m[i])), repr(c.static_m),
                        repr(float(c.amplification[i]))])
    return buf.getvalue()


def format_verdict(info: dict, gov: dict) -> str:
    verdict = "PASS" if gov["passed"] else ("FAIL" if gov["complete"] else "INCOMPLETE")
    if "train" not in gov:
        return f"verdict: {verdict} (no case finished)"
    amp = gov["amplification"]
    return (f"verdict: {verdict}, EN 1991-2 dynamic check with HSLM-{'/'.join(info['trains'])} "
            f"({info['start_speed_kmh']:g} to {info['max_speed_kmh']:g} km/h): governing HSLM-{gov['train']} at "
            f"{gov['speed_kmh']:.2f} km/h, peak deck acceleration {gov['acc_mps2']:.4f} m/s^2 at {gov['station']} "
            f"(EN 1990 A2.4.4.2.1, low-pass {info['cutoff_Hz']:.2f} Hz) against {gov['limit_mps2']:g} m/s^2; "
            f"largest dynamic amplification 1 + phi'dyn = {amp.get('amplification', float('nan')):.3f} "
            f"(HSLM-{amp.get('train', '-')} at {amp.get('speed_kmh', float('nan')):.2f} km/h)")


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    t0, wall0, load_before = _dt.datetime.now(), time.monotonic(), load_average()
    try:
        plan = prepare(args)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    info, out = plan["info"], plan["out"]
    try:
        lock = acquire_output_lock(out)
    except (OutputLockedError, ValueError) as exc:
        print(f"error: --output: {exc}", file=sys.stderr)
        return 2
    try:
        scenario_path = hc.write_assessed_scenario(out, plan["scenario"])
        sweeps = hc.train_sweeps(out, scenario_path, plan["plans"])
        runner, outcome = run_cases(hc.all_sweeps(sweeps), args)
        if outcome == 2:
            return 2
        if outcome.interrupted:
            print("interrupted; rerun the same command to continue", file=sys.stderr)
            return 130
        resonances = {p.name: p.resonances_kmh for p in plan["plans"]}
        curves = [train_curve(name, sweeps[name], runner.records[sweeps[name].name], info["deflection_station"],
                              info["static_peak_m"][name], resonances[name]) for name in info["trains"]]
        env = envelope(curves)
        gov = governing(curves, info["limit_mps2"])
        info["run"] = {"date": t0.strftime("%Y-%m-%d %H:%M"), "machine": describe_machine(), "wall_time_s": outcome.wall_time_s,
                       "ran": outcome.done + outcome.failed, "skipped": outcome.skipped, "workers": outcome.workers,
                       "load_before": load_before, "load_after": load_average()}
        figures = _figures(out, curves, env, gov, info, plan["scenario"])
        from .hslm_report import write_report
        write_report(out, info, curves, gov, figures)
        atomic_write_text(out / "results.csv", results_csv(curves))
        atomic_write_text(out / "results.json", json.dumps(
            {"info": info, "governing": gov, "envelope": env, "figures": figures,
             "trains": {c.name: {"speeds_kmh": c.speeds_kmh, "en1990_peak_mps2": c.acc_mps2, "station": c.acc_station,
                                 "raw_peak_mps2": c.raw_acc_mps2, "y_dyn_m": c.disp_m, "y_stat_m": c.static_m,
                                 "amplification": c.amplification, "resonances_kmh": c.resonances_kmh,
                                 "failed": c.failed} for c in curves}},
            indent=1, default=_json_default, allow_nan=True) + "\n")
        print(format_verdict(info, gov))
        print(f"report {out / 'report.md'}; figures in {out / 'figures'}; {outcome.done} case(s) run, "
              f"{outcome.skipped} skipped, {outcome.failed} failed; the cases took {outcome.wall_time_s:.1f} s, "
              f"the whole check {time.monotonic() - wall0:.1f} s")
        return 0 if outcome.failed == 0 and gov["complete"] else 1
    finally:
        lock.release()


def _figures(out: Path, curves, env, gov, info, scenario) -> dict:
    from .hslm_figures import plot_acceleration, plot_amplification
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    title = (f"{info['scenario']}: HSLM-A over {info['start_speed_kmh']:g}-{info['max_speed_kmh']:g} km/h, "
             f"n0 = {info['f1_Hz']:.2f} Hz, {100 * info['damping_ratio']:.3g} % damping")
    files = {"acceleration": str(plot_acceleration(curves, env, gov, fig_dir / "acceleration.png", title)),
             "amplification": str(plot_amplification(curves, env, fig_dir / "amplification.png", title))}
    governing_figure = governing_pass(scenario, gov, out, info) if gov["complete"] else None
    if governing_figure:
        files["governing"] = governing_figure
    return files


if __name__ == "__main__":
    sys.exit(main())
