"""The in-process runner: one scenario, all subsystems in this process, outputs to a folder.

    python -m ttbi_contact.runner [SCENARIO] --output DIR [--overwrite] [--quiet]

SCENARIO is a YAML file or the name of a bundled scenario (default: the paper's base model).
The STM solver (stm.StaggeredTimeMarching) walks the run's step schedule (schedule.py: coarse
steps, split into fine steps while a wheel is near an RSSI; sensor samples on coarse-step
boundaries); this module records it and writes the outputs.

Progress goes to stderr about once a second. Ctrl-C (SIGINT) or SIGTERM stop the run after
the current step: the bag is finalised and summary.json says ``"complete": false``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ttbi_common.output_lock import OutputLockedError, acquire_output_lock, prepare_output_folder
from ttbi_common.scenario import ScenarioError

from ..assessment.verdict import format_verdict
from ..solver.stm import StaggeredTimeMarching
from .run_output import RunRecorder, write_histories, write_summary
from .simulation import Simulation, bundled_scenarios, load_simulation


@dataclass
class RunResult:
    summary: dict
    histories: dict
    output_dir: Path | None


def _progress_line(t: float, t_end: float, steps: int, iterations: int, wall: float) -> str:
    mean_it = iterations / max(steps, 1)
    return (f"t = {t:7.4f} / {t_end:.4f} s ({100 * t / t_end:5.1f} %)  steps {steps:6d}  "
            f"mean iterations {mean_it:4.2f}  wall {wall:6.1f} s")


class _ProgressLines:
    """The progress hook of StaggeredTimeMarching.run: a line on stderr about once a second."""

    def __init__(self, wall0: float):
        self.wall0 = wall0
        self.last_report = wall0

    def __call__(self, stm: StaggeredTimeMarching) -> None:
        now = time.perf_counter()
        if now - self.last_report >= 1.0:
            print(_progress_line(stm.t, stm.schedule.end_t_s, stm.n_steps, stm.n_iterations, now - self.wall0),
                  file=sys.stderr, flush=True)
            self.last_report = now


def run_simulation(sim: Simulation, output_dir: Path | None = None, *, progress: bool = False,
                   stop_requested=lambda: False, compression: str | None = "zstd", write_bag: bool = True,
                   listeners=()) -> RunResult:
    """The whole run (StaggeredTimeMarching.run: static start, then every scheduled step),
    recorded (run_output.RunRecorder); returns the summary and the histories.

    ``stop_requested`` is polled after every coarse step (for Ctrl-C and for the twin).
    ``listeners`` get ``on_step(t, dt, state, iterations)`` after every committed step and
    ``on_sample(t)`` after every sensor sample, after the recorder (the twin's coordinator
    publishes from them).
    """
    wall0 = time.perf_counter()
    recorder = RunRecorder(sim, output_dir, compression, write_bag)
    try:
        error = sim.stm.run([recorder, *listeners], stop_requested, _ProgressLines(wall0) if progress else None)
    finally:
        recorder.close()
    recorder.collect_deferred()      # readings still on their way from remote subsystems (the twin)
    wall = time.perf_counter() - wall0
    summary = recorder.summary(error is None, wall, error)
    histories = recorder.arrays()
    if output_dir is not None:
        summary["output_dir"] = str(output_dir)
        write_histories(output_dir, histories)
        write_summary(output_dir, summary)
    if progress:
        print(_progress_line(summary["simulated_time_s"], sim.run.duration_s, summary["steps"],
                             int(sum(recorder.iterations)), wall), file=sys.stderr, flush=True)
    return RunResult(summary, histories, output_dir)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="ttbi-run", description="Run a TTBI scenario in one process.")
    parser.add_argument("scenario", nargs="?", default=None,
                        help="scenario YAML file or bundled name (default: the paper's base model); "
                             f"bundled: {', '.join(sorted(bundled_scenarios()))}")
    parser.add_argument("--output", "-o", default="output/run", help="output folder (default: output/run)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd",
                        help="MCAP chunk compression (default zstd)")
    args = parser.parse_args(argv)
    try:
        sim = load_simulation(args.scenario)          # everything is validated before any output
        if Path(args.output).exists() and not Path(args.output).is_dir():
            raise ScenarioError("--output", str(args.output), "expected a folder path, not a file")
        lock = acquire_output_lock(args.output)  # one run per folder, held while it runs
    except (ScenarioError, OutputLockedError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        return _run_locked(sim, args)
    finally:
        lock.release()


def _run_locked(sim, args) -> int:
    """Prepare the output folder, run with Ctrl-C/SIGTERM stopping after the current step, print
    the summary; the exit status of :func:`main`."""
    try:
        out = prepare_output_folder(args.output, args.overwrite)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stop = {"flag": False}

    def request_stop(signum, _frame):
        stop["flag"] = True
        print(f"\n{signal.Signals(signum).name}: stopping after the current step ...", file=sys.stderr, flush=True)

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        result = run_simulation(sim, out, progress=not args.quiet, stop_requested=lambda: stop["flag"],
                                compression=None if args.compression == "none" else args.compression)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    s = result.summary
    print(format_summary(s))
    if not s["complete"]:
        print(f"run incomplete: {s.get('error', '')}", file=sys.stderr)
        return 130 if stop["flag"] else 1
    return 0


def format_summary(s: dict) -> str:
    """The end-of-run report of a run's summary ``s`` (the in-process runner's and the twin
    coordinator's): the run, its peaks, the verdict (verdict.py), what it wrote (the folder the
    run wrote to: summary["output_dir"])."""
    lines = [f"scenario {s['scenario']}: {'complete' if s['complete'] else 'INCOMPLETE'}, "
             f"{s['simulated_time_s']:.4f} s simulated in {s['wall_time_s']:.2f} s wall, {s['steps']} steps "
             f"({s['fine_steps']} fine), mean iterations {s['mean_iterations']:.2f}"]
    if s.get("vehicle_acceleration_mps2"):       # a constant-speed run's report stays as it was
        lines.append(f"  vehicle speed          {3.6 * s['vehicle_speed_mps']:9.2f} km/h at t = 0, acceleration "
                     f"{s['vehicle_acceleration_mps2']:+.3f} m/s^2, {3.6 * s['vehicle_speed_end_mps']:.2f} km/h "
                     "at the end")
    if s["max_wheel_rail_force_N"] is not None:
        lines.append(f"  static wheel load      {s['static_wheel_load_N'] / 1e3:9.2f} kN")
        lines.append(f"  wheel-rail force       max {s['max_wheel_rail_force_N'] / 1e3:9.2f} kN, "
                     f"min {s['min_wheel_rail_force_N'] / 1e3:9.2f} kN")
    if s["max_interface_force_N"] is not None:
        lines.append(f"  ballast-deck force max {s['max_interface_force_N'] / 1e3:9.2f} kN")
    for name, acc in s["max_bridge_acc_mps2"].items():
        lines.append(f"  {name:14s} max |acc| {acc:8.4f} m/s^2   max |disp| "
                     f"{s['max_bridge_disp_m'][name] * 1e3:7.3f} mm")
    if s["complete"]:
        lines += format_verdict(s.get("verdict"))
    else:
        lines.append("verdict: none (the run is incomplete)")
    lines += _outputs_lines(s)
    return "\n".join(lines)


def _outputs_lines(s: dict) -> list:
    """What the run wrote, as it is: the files in its output folder, and the bag (this process's
    own, or, for the twin's coordinator, none: a recorder of the live topics writes it)."""
    folder = s.get("output_dir")
    lines = [f"  outputs: {Path(folder) / 'summary.json'}, {Path(folder) / 'histories.npz'}" if folder
             else "  outputs: none written (no output folder)"]
    if s.get("bag"):
        lines.append(f"  bag: {s['bag']} ({sum(s.get('bag_message_counts', {}).values())} messages)")
    elif s.get("twin"):
        lines.append("  bag: none from the coordinator; a recorder of the live topics writes it "
                     "(scripts/run_twin.sh records into OUTPUT/bag unless --no-record)")
    else:
        lines.append("  bag: none")
    return lines


if __name__ == "__main__":
    sys.exit(main())
