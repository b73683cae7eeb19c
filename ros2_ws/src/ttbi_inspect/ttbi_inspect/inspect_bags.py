"""Inspect train passes: is there an RSSI on the span, where, how deep (docs/inspect.md).

    python -m ttbi_inspect.inspect_bags BAG [BAG ...] [--scenario S [--speed-kmh V | --speed-unknown] [--train-given]
                                                   | --speed-kmh V --axles=X0,X1,... --span-m L]
                                        [--model MODEL.json | --build-model [--workers N]] [--no-refine]
                                        [--json OUT] [--report DIR [--overwrite]]

BAG: a rosbag2/MCAP bag with /ttbi/bridge/accel/<station> (sensor_msgs/Imu; two or more
stations, sample rate >= 500 Hz), or a folder whose subfolders are such bags. The scenario (a
YAML file or a bundled name) gives the train's speed and axle positions at t = 0 of the bag, the
span and the bridge model for the second stage; without it, --speed-kmh, --axles=... (m, at
t = 0; '=' because the positions are negative) and --span-m give what the first stage needs and
the second stage is skipped. With a scenario the train's speed, speed change and axle positions
are estimated from the deck signals (a speed given is where the search starts, not the truth;
--train-given takes it as exact). The finder model (``--model``, else the bundled one, else one
made for the scenario's train, track and bridge in the cache, else with --build-model one built
now: model_on_demand.py) must have been made for the scenario's train, track and bridge.

One bag: prints the estimate as JSON (and writes it to OUT). Several: one row per pass, the
passes' evidence fused and the depth's trend (inspect_passes.py, passes_report.py); OUT gets
{"passes", "fused", "trend"}, DIR report.md, passes.csv and trend.png. Exit 0 on an answer
(defect or none), 2 on bad input (for several bags: bags of different bridges, or no pass that
could be inspected; a pass refused on its own is a row with its reason).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ttbi_common.output_lock import OutputLockedError, acquire_output_lock, prepare_output_folder
from ttbi_common.scenario import ScenarioError

from . import inspect_passes, passes_report
from .estimator import twin_runs
from .estimator.finder import estimate_pass
from .estimator.kinematics import layout_kinematics, scenario_kinematics
from .estimator.measurement import read_bag
from .model.finder_model import FinderModelMismatch
from .model_on_demand import build_hint, finder_model_for


def _parse_axles(text: str) -> list:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError("--axles", text, "comma-separated axle positions at t = 0 in m") from None
    if not values:
        raise ScenarioError("--axles", text, "at least one axle position (m)")
    return values


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m ttbi_inspect.inspect_bags", description=__doc__.split("\n\n")[0])
    p.add_argument("bags", nargs="+", metavar="BAG", help="a bag, or a folder of bags (each subfolder a bag)")
    p.add_argument("--scenario", help="scenario YAML or bundled name: train, span and bridge model")
    p.add_argument("--speed-kmh", type=float,
                   help="train speed (km/h): with --scenario a prior of the speed estimated from the signals; "
                        "without, the first stage's speed")
    p.add_argument("--speed-unknown", action="store_true",
                   help="with --scenario: no speed known beforehand (the search starts from the deck's ringing envelope)")
    p.add_argument("--train-given", action="store_true",
                   help="the speed and axle positions given are exact (an axle counter's): not estimated")
    p.add_argument("--axles", help="axle positions at t = 0 of the bag (m, comma-separated), without --scenario")
    p.add_argument("--span-m", type=float, help="span length (m), without --scenario")
    p.add_argument("--model", help="finder model JSON (default: the bundled one, else the cache's for the scenario)")
    p.add_argument("--build-model", action="store_true",
                   help="build a finder model for the scenario when neither the bundled one nor the cache has one "
                        "(Dask local cluster; kept in the cache)")
    p.add_argument("--workers", type=int, help="Dask workers of --build-model (default: the CPUs)")
    p.add_argument("--no-refine", action="store_true", help="first stage only")
    p.add_argument("--json", help="write the estimate (several bags: the passes, fused and trend) to this file")
    p.add_argument("--report", help="several bags: write report.md, passes.csv and trend.png into this folder")
    p.add_argument("--overwrite", action="store_true", help="replace an earlier report in --report's folder")
    return p


def _inputs(args):
    """(base scenario or None, the train's kinematics as known beforehand or None, span m) from the
    command line: with a scenario, its train at its speed from its start (``--speed-kmh`` another
    speed, ``--speed-unknown`` no speed at all); without, --speed-kmh, --axles and --span-m."""
    if args.scenario is not None:
        base = twin_runs.base_scenario(args.scenario)
        span = float(base["bridge"]["length_m"])
        if args.speed_unknown:
            return base, None, span
        return base, scenario_kinematics(base, None if args.speed_kmh is None else args.speed_kmh / 3.6), span
    if args.speed_kmh is None or args.axles is None or args.span_m is None:
        raise ScenarioError("--scenario", None, "a scenario, or all of --speed-kmh, --axles and --span-m")
    if not 1.0 <= args.speed_kmh <= 500.0:
        raise ScenarioError("--speed-kmh", args.speed_kmh, "a train speed in [1, 500] km/h")
    if not args.span_m > 1.0:
        raise ScenarioError("--span-m", args.span_m, "a span length > 1 m")
    return None, layout_kinematics(args.speed_kmh / 3.6, _parse_axles(args.axles)), float(args.span_m)


def _say(text: str) -> None:
    print(f"inspect: {text}", file=sys.stderr, flush=True)


def _check_options(args, many: bool) -> None:
    if args.workers is not None and not 1 <= args.workers <= 64:
        raise ScenarioError("--workers", args.workers, "a number of Dask workers in 1..64")
    if args.model and args.build_model:
        raise ScenarioError("--build-model", "with --model", "one of them: a model given, or one built for the scenario")
    if not many and args.report:
        raise ScenarioError("--report", args.report, "two or more bags (the report is of many passes; one bag: --json)")
    if many and args.scenario is None:
        raise ScenarioError("--scenario", None, "a scenario for two or more bags: each pass's train is estimated from "
                                                "its deck signals and the passes are refined with the twin's bridge")


def _one_pass(args, path, model, base, train, span) -> int:
    """The one-bag command: the estimate as JSON."""
    meas = read_bag(str(path), base, span)
    estimate = estimate_pass(model, meas, train, span, base, refine=not args.no_refine, train_given=args.train_given)
    text = json.dumps(estimate.to_json(), indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


def _many_passes(args, paths, model, base, train, span) -> int:
    """Several bags: the rows, the fused estimate and the trend (module doc); exit 2 when no pass
    could be inspected (the rows say why)."""
    passes = inspect_passes.read_passes(paths, base, span)
    inspect_passes.check_one_bridge(passes, span)
    inspect_passes.inspect_passes(passes, model, train, span, base, refine=not args.no_refine,
                                  train_given=args.train_given, progress=_say)
    if not any(p.estimate is not None for p in passes):
        print(passes_report.table_text(inspect_passes.ManyPasses(passes, None, None, "", False)))
        raise ScenarioError("bags", f"{len(passes)} bags, none inspected",
                            "at least one pass that can be inspected (each row above says why it was refused)")
    result = inspect_passes.fuse_passes(passes, model, base, refine=not args.no_refine)
    print(passes_report.table_text(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result.to_json(), indent=2) + "\n")
    if args.report:
        context = (f"Scenario {base.get('name', args.scenario)} ({args.scenario}); finder model: {model.made_for}; "
                   f"threshold {model.threshold:g}.")
        written = passes_report.write_report(Path(args.report), result, context)
        _say("report: " + ", ".join(str(w) for w in written))
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    lock = None
    try:
        paths = inspect_passes.bag_paths(args.bags)
        many = len(paths) > 1
        _check_options(args, many)
        base, train, span = _inputs(args)
        if args.report:                  # the output folder's rule before the model and the passes (exit 2)
            if Path(args.report).exists() and not Path(args.report).is_dir():
                raise ScenarioError("--report", args.report, "a folder path, not a file")
            lock = acquire_output_lock(args.report)
            prepare_output_folder(args.report, args.overwrite, option="--report")
        try:
            model = finder_model_for(base, args.model, args.build_model, args.workers, say=_say)
        except FinderModelMismatch as exc:
            print(f"error: {exc}", file=sys.stderr)
            print(f"  ({build_hint()})", file=sys.stderr)
            return 2
        if not many:
            return _one_pass(args, paths[0], model, base, train, span)
        return _many_passes(args, paths, model, base, train, span)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OutputLockedError as exc:
        print(f"error: --report: {exc}", file=sys.stderr)
        return 2
    finally:
        if lock is not None:
            lock.release()


if __name__ == "__main__":
    sys.exit(main())
