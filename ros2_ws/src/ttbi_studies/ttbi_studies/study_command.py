"""What the one-command studies share: the cluster options, running their sweeps (execute.py)
into a locked output folder, reading the finished cases, and the run's facts for a report."""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

from ttbi_common.machine import describe_machine, load_average
from ttbi_common.output_lock import OutputLockedError, acquire_output_lock

from .execute import SchedulerUnreachable, SweepRunner, dask_client


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", "-n", type=int, help="local worker processes (default: CPUs available)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    where.add_argument("--serial", action="store_true", help="run the cases one by one in this process")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress lines")


def run_sweeps(sweeps: list, out: Path, args):
    """Run the sweeps' pending cases with the output folder locked; (runner, outcome), the
    outcome 2 for a refused folder or an unreachable scheduler (the message printed)."""
    if args.workers is not None and args.workers < 1:
        print(f"error: --workers: got {args.workers}; must be >= 1", file=sys.stderr)
        return None, 2
    try:
        lock = acquire_output_lock(out)
    except (OutputLockedError, ValueError) as exc:
        print(f"error: --output: {exc}", file=sys.stderr)
        return None, 2
    try:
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
    finally:
        lock.release()


def done_summaries(runner: SweepRunner, sweep) -> dict:
    """case label -> the summary of each finished case of the sweep."""
    recs = runner.records.get(sweep.name, {})
    return {c.label: recs[c.case_id]["summary"] for c in sweep.cases
            if c.case_id in recs and recs[c.case_id].get("status") == "done"}


def run_facts(outcome, started: _dt.datetime, load_before: str) -> str:
    """One line for a report: when, where, how many cases, how long, the load."""
    return (f"Run: {started.strftime('%Y-%m-%d %H:%M')} on {describe_machine()}; "
            f"{outcome.done + outcome.failed} case(s) run, {outcome.skipped} finished earlier, {outcome.failed} failed; "
            f"{outcome.wall_time_s:.1f} s for the cases on {outcome.workers} worker(s); load average {load_before} "
            f"before, {load_average()} after.")


def peak_deck(summary: dict) -> tuple:
    """(largest raw peak deck acceleration, largest EN 1990-filtered one) over the stations (m/s^2)."""
    raw = max(summary["max_bridge_acc_mps2"].values())
    filtered = max(s["filtered_peak_mps2"] for s in summary["verdict"]["deck"]["stations"])
    return raw, filtered
