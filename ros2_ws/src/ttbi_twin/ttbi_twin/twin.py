"""Run the whole digital twin on one scenario: three nodes in three processes over DDS.

    python -m ttbi_twin.twin [SCENARIO] [--output DIR] [--domain-id N] [--pace X]
                                [--peer-timeout S] [--call-timeout S] [--transport waitset|executor]
                                [--wheel-forces sample|step] [--cpus split|none] [--record-exchange]

Starts the vehicle and track-bridge nodes and the coordinator as separate processes (the nodes
could equally run on other hosts of the same DDS domain: scripts/start_node.sh), waits for
the run to end, stops the nodes it started (SIGINT, by PID) and prints the summary. Ctrl-C
stops the run after the current step; the summary says it is incomplete. DDS stays on this
machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). One run per output folder: the launcher
holds OUTPUT/.lock (ttbi_common.output_lock) for the run; a second one into the same folder
is refused with exit 2, naming the PID that holds it. A folder that holds an earlier run is
refused the same way unless --overwrite is given (the rule of run_scenario.sh too:
ttbi_common.output_lock.prepare_output_folder); nothing is started before these checks.

Every exit says what happened. A coordinator, node or recorder that ends other than cleanly is
named on stderr with the signal that ended it or its exit status ("the coordinator was killed by
SIGKILL (exit status -9)"). Exit code: the coordinator's (128 + N when signal N ended it, as a
shell reports it); 1 when the coordinator finished but the recorder died or failed, so the bag
is cut short: then summary.json gets ``"recording": {"complete": false, ...}`` naming the
recorder's end, and stderr says so. The recorder's bag stays readable after a kill (its file
holds complete, indexed chunks and a footer up to the last flush: docs/recording.md); the
launcher then runs ttbi_record.repair on it, which rewrites it only if it is damaged (a kill
inside the one write of a flush) and says which.

By default it also records every /ttbi topic and /clock into OUTPUT/bag with the recorder
(ttbi_record; --no-record to skip); --record-exchange adds the lockstep topics (the step
services' requests and replies of the waitset transport, published reliable for the recorder:
ttbi_io.lockstep), which ttbi_record.exchange reads back. With --dashboard PORT it serves the
live dashboard (ttbi_dashboard) on http://127.0.0.1:PORT/. Those tools sit above this package, so
they are started as processes by module name, never imported.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ttbi_common.output_lock import OutputLockedError, acquire_output_lock, prepare_output_folder
from ttbi_common.scenario import ScenarioError, load_scenario_file
from ttbi_io.bag_metadata import set_bag_custom_data, utc_iso
from ttbi_contact.runner.simulation import build_simulation, bundled_scenarios, check_scenario, resolve_scenario

from ttbi_io.constants import CLOCK_TOPIC, LOCKSTEP_TOPICS_PATTERN, TTBI_TOPICS_PATTERN
from ttbi_io.lockstep import DEFAULT_TRANSPORT, TRANSPORT_WAITSET, TRANSPORTS
from .cpu_pinning import CPU_PINNINGS, DEFAULT_PINNING, cpu_sets, pin_before_exec
from .cpu_pinning import describe as describe_cpus

RECORDER_MODULE = "ttbi_record.recorder"
REPAIR_MODULE = "ttbi_record.repair"
DASHBOARD_MODULE = "ttbi_dashboard.dashboard_node"

NODE_MODULES = {
    "vehicle": "ttbi_vehicle.vehicle_node",
    "track_bridge": "ttbi_bridge.track_bridge_node",
    "coordinator": "ttbi_twin.coordinator_node",
}


def node_command(kind: str, scenario: Path, params: dict | None = None) -> list:
    """The command line that starts one node of the twin."""
    cmd = [sys.executable, "-m", NODE_MODULES[kind], "--ros-args", "-p", f"scenario:={scenario}"]
    for key, value in (params or {}).items():
        cmd += ["-p", f"{key}:={value}"]
    return cmd


def twin_environment(domain_id: int | None) -> dict:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_DOMAIN_ID", "42")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def stop_processes(procs: list, timeout_s: float = 10.0, interrupted: bool = False) -> None:
    """SIGINT, then SIGTERM, then SIGKILL: stop processes this launcher started. Each signal goes
    to all of them before the launcher waits, so that they shut down side by side;
    ``interrupted``: their SIGINT was sent already, only wait for it (``timeout_s``)."""
    for k, (sig, wait) in enumerate(((signal.SIGINT, timeout_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0))):
        running = [p for p in procs if p.poll() is None]
        if not running:
            return
        if k > 0 or not interrupted:
            for proc in running:
                proc.send_signal(sig)
        deadline = time.monotonic() + wait
        for proc in running:
            try:
                proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                pass


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """:func:`stop_processes` for one process."""
    stop_processes([proc], timeout_s)


def _bag_custom_data(scenario: Path, recorded_utc: str) -> dict:
    """What the bag's metadata.yaml says about the run (ttbi_contact.runner.run_output.bag_custom_data: the
    bridge and its frequencies, the stations, the RSSI, the run's wall-clock start ``recorded_utc``),
    from a local build of the scenario. Imported here, not at the top: the output module brings
    scipy.signal (0.4 s), which the launcher needs only for this."""
    from ttbi_contact.runner.run_output import bag_custom_data
    return bag_custom_data(build_simulation(load_scenario_file(scenario)), recorded_utc)


def describe_exit(code: int | None) -> str:
    """How a process ended, from its Popen return code: 'was killed by SIGKILL (exit status -9)',
    'exited with status 2', 'is still running'."""
    if code is None:
        return "is still running"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"was killed by {name} (exit status {code})"
    return f"exited with status {code}"


def shell_code(code: int) -> int:
    """A Popen return code as an exit code: 128 + N for a process that signal N ended."""
    return 128 - code if code < 0 else code


def _start_tools(args, scenario: Path, out: Path, logs: Path, env: dict) -> dict:
    """The recorder (into OUTPUT/bag of the emptied output folder) and the dashboard, as asked."""
    tools = {}
    if not args.no_record:
        bag = out / "bag"
        topics = [TTBI_TOPICS_PATTERN, CLOCK_TOPIC] + ([LOCKSTEP_TOPICS_PATTERN] if args.record_exchange else [])
        tools["recorder"] = subprocess.Popen([sys.executable, "-m", RECORDER_MODULE, "--output", str(bag),
                                              "--topics", *topics],
                                             env=env, stdout=open(logs / "recorder.log", "w"),
                                             stderr=subprocess.STDOUT)
        print(f"twin: recording to {bag}", file=sys.stderr)
    else:
        print("twin: no bag (--no-record)", file=sys.stderr)
    if args.dashboard is not None:
        tools["dashboard"] = subprocess.Popen(
            [sys.executable, "-m", DASHBOARD_MODULE, "--port", str(args.dashboard), "--scenario", str(scenario),
             *(["--foxglove-port", str(args.foxglove_port)] if args.foxglove_port is not None else [])],
            env=env, stdout=open(logs / "dashboard.log", "w"), stderr=subprocess.STDOUT)
        print(f"twin: dashboard on http://127.0.0.1:{args.dashboard}/", file=sys.stderr)
    return tools


def _wait_for_coordinator(coordinator: subprocess.Popen, recorder: subprocess.Popen | None, bag: Path,
                          interrupted: dict) -> None:
    """Wait until the coordinator ends, passing SIGINT/SIGTERM on to it; say at once when the
    recorder dies meanwhile."""
    def forward(signum, _frame):
        interrupted["signal"] = signum
        if coordinator.poll() is None:
            coordinator.send_signal(signal.SIGINT)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    told = False
    try:
        while coordinator.poll() is None:
            if recorder is not None and not told and recorder.poll() is not None:
                told = True
                print(f"twin: error: the recorder {describe_exit(recorder.returncode)} during the run: "
                      f"the bag {bag} ends there; the run goes on", file=sys.stderr, flush=True)
            try:
                coordinator.wait(timeout=0.1)         # returns as soon as the coordinator ends
            except subprocess.TimeoutExpired:
                pass
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _finish_recording(recorder: subprocess.Popen, bag: Path, log: Path, scenario: Path, recorded_utc: str) -> tuple:
    """Stop the recorder (on SIGINT it takes what is still on its way, then finalises the bag),
    meanwhile make the bag's custom data (``recorded_utc``: when the run started, ISO 8601 UTC);
    say how the recording ended: (record, custom data)."""
    died = recorder.poll() is not None
    if not died:
        recorder.send_signal(signal.SIGINT)
    custom_data = _bag_custom_data(scenario, recorded_utc)
    stop_processes([recorder], timeout_s=30.0, interrupted=True)
    code = recorder.returncode
    complete = code == 0 and not died
    if complete:
        print(f"twin: bag written to {bag}", file=sys.stderr)
    else:
        when = "during the run" if died else "when asked to stop"
        print(f"twin: error: the recorder {describe_exit(code)} {when}: the bag {bag} is cut short (not "
              f"finalised; it holds what was flushed before: docs/recording.md; log {log})", file=sys.stderr)
    record = {"bag": str(bag), "complete": complete, "recorder_exit_status": code,
              "recorder_end": "finished" if complete else describe_exit(code)}
    if not complete and (bag / "metadata.yaml").is_file():
        record["repair"] = _repair_bag(bag)
    return record, custom_data


def _repair_bag(bag: Path) -> str:
    """Run the recorder package's repair on a bag cut short (by module name: a tool above this
    package); returns what it said."""
    try:
        done = subprocess.run([sys.executable, "-m", REPAIR_MODULE, str(bag)], capture_output=True, text=True,
                              timeout=600, env=dict(os.environ))
    except (OSError, subprocess.TimeoutExpired) as exc:
        said = f"repair failed: {exc}"
    else:
        said = (done.stdout.strip() or done.stderr.strip() or f"repair exited with status {done.returncode}")
    print(f"twin: {said}", file=sys.stderr)
    return said


def _add_to_summary(out: Path, recording: dict) -> None:
    """Add the recording's outcome to the coordinator's summary.json (if it wrote one)."""
    path = out / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    summary["recording"] = recording
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, path)


def _report_coordinator(code: int, out: Path) -> int:
    """Name a coordinator that did not end cleanly; the launcher's exit code for its return code."""
    if code < 0:
        written = "" if (out / "summary.json").is_file() else "; no summary.json written"
        print(f"twin: error: the coordinator {describe_exit(code)}{written}", file=sys.stderr)
    elif code != 0:
        print(f"twin: the coordinator {describe_exit(code)} (its messages are above)", file=sys.stderr)
    return shell_code(code)


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog="ttbi-twin", description="Run the TTBI digital twin (three ROS 2 nodes).")
    parser.add_argument("scenario", nargs="?", default=None,
                        help=f"YAML file or bundled name (default: the paper's base model); bundled: "
                             f"{', '.join(sorted(bundled_scenarios()))}")
    parser.add_argument("--output", "-o", default="output/twin",
                        help="folder for summary.json, histories.npz and the bag (default output/twin)")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier run in the output folder")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID or 42)")
    parser.add_argument("--pace", type=float, default=0.0,
                        help="simulation time per wall time (0: as fast as possible, 1: real time)")
    parser.add_argument("--peer-timeout", type=float, default=300.0,
                        help="s to wait for the nodes to appear (default 300: on a busy machine a node can take minutes to load its kernels)")
    parser.add_argument("--call-timeout", type=float, default=5.0, help="s before a silent node counts as lost")
    parser.add_argument("--transport", choices=TRANSPORTS, default=DEFAULT_TRANSPORT,
                        help="how the lockstep exchange travels: waitset (default; the step services' messages over "
                             "a topic pair per node, no executor) or executor (the step services through rclpy's "
                             "executor)")
    parser.add_argument("--cpus", choices=CPU_PINNINGS, default=DEFAULT_PINNING,
                        help="split (default): pin the three processes to cores (ttbi_twin.cpu_pinning: on two cores "
                             "coordinator and vehicle on one, track-bridge on the other); none: the OS places them")
    parser.add_argument("--wheel-forces", choices=("sample", "step"), default="sample",
                        help="publish the wheel-rail forces at every sensor sample (default) or at every step")
    parser.add_argument("--log-dir", default=None, help="where the nodes' logs go (default: OUTPUT-logs)")
    parser.add_argument("--accel-noise", type=float, default=0.0,
                        help="std of the Gaussian noise on the published deck accelerations, m/s^2")
    parser.add_argument("--disp-noise", type=float, default=0.0,
                        help="std of the Gaussian noise on the published deck displacements, m")
    parser.add_argument("--noise-seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--no-record", action="store_true", help="do not record the topics into OUTPUT/bag")
    parser.add_argument("--record-exchange", action="store_true",
                        help="also record the lockstep exchange (the waitset transport's /ttbi_lockstep topics: every "
                             "step request and reply, typed) into the bag; read it back with ttbi_record.exchange")
    parser.add_argument("--dashboard", type=int, default=None, metavar="PORT",
                        help="also serve the live dashboard on http://127.0.0.1:PORT/ (kept running until Ctrl-C)")
    parser.add_argument("--foxglove-port", type=int, default=None, metavar="PORT",
                        help="with --dashboard: the dashboard also serves the topics to Foxglove / Lichtblick "
                             "on ws://127.0.0.1:PORT")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = _parse_args(argv)
    try:
        scenario = resolve_scenario(args.scenario).resolve()
        check_scenario(load_scenario_file(scenario))      # refuse bad input before starting anything
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for name in ("pace", "accel_noise", "disp_noise"):
        if getattr(args, name) < 0:
            print(f"error: --{name.replace('_', '-')}: got {getattr(args, name)}; must be >= 0", file=sys.stderr)
            return 2
    if args.record_exchange and (args.no_record or args.transport != TRANSPORT_WAITSET):
        why = "--no-record" if args.no_record else f"--transport {args.transport} (it has no lockstep topics)"
        print(f"error: --record-exchange: got it with {why}; it records the waitset transport's topics into the bag",
              file=sys.stderr)
        return 2
    if args.foxglove_port is not None and args.dashboard is None:
        print(f"error: --foxglove-port: got {args.foxglove_port}; needs --dashboard PORT (the dashboard serves it)",
              file=sys.stderr)
        return 2
    out = Path(args.output).resolve()
    try:
        lock = acquire_output_lock(out)                  # one run per output folder, until exit
    except (OutputLockedError, ValueError) as exc:
        print(f"error: --output: {exc}", file=sys.stderr)
        return 2
    try:
        prepare_output_folder(out, args.overwrite)       # an earlier run's outputs only with --overwrite
    except ScenarioError as exc:
        lock.release()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    logs = Path(args.log_dir).resolve() if args.log_dir else out.parent / (out.name + "-logs")
    logs.mkdir(parents=True, exist_ok=True)
    env = twin_environment(args.domain_id)
    print(f"twin: scenario {scenario}, ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']}, node logs in {logs}", file=sys.stderr)
    try:
        return _run(args, scenario, out, logs, env)
    finally:
        lock.release()


def _run(args, scenario: Path, out: Path, logs: Path, env: dict) -> int:
    """Start the tools and the three nodes, wait for the coordinator, stop everything, report."""
    nodes = {}
    tools = {}
    interrupted = {"signal": None}
    code = 1
    recording = None
    started_utc = utc_iso(time.time_ns())           # the run's wall-clock start, for the bag's recorded_utc
    try:
        tools = _start_tools(args, scenario, out, logs, env)
        lockstep = {"transport": args.transport, "record_exchange": str(args.record_exchange).lower()}
        node_params = {"vehicle": dict(lockstep),
                       "track_bridge": {"accel_noise_std_mps2": float(args.accel_noise), **lockstep,
                                        "disp_noise_std_m": float(args.disp_noise), "noise_seed": args.noise_seed}}
        cores = cpu_sets(args.cpus)
        if args.cpus != "none":
            print(f"twin: --cpus {args.cpus}: {describe_cpus(cores)}", file=sys.stderr)
        for kind in ("vehicle", "track_bridge"):
            log = open(logs / f"{kind}.log", "w")
            nodes[kind] = subprocess.Popen(node_command(kind, scenario, node_params[kind]), env=env, stdout=log,
                                           stderr=subprocess.STDOUT, preexec_fn=pin_before_exec(cores[kind]))
        coordinator = subprocess.Popen(
            node_command("coordinator", scenario, {"output": out, "pace": args.pace,
                                                   "peer_timeout_s": args.peer_timeout,
                                                   "call_timeout_s": args.call_timeout,
                                                   **lockstep,
                                                   "wheel_forces": args.wheel_forces}), env=env,
            preexec_fn=pin_before_exec(cores["coordinator"]))
        _wait_for_coordinator(coordinator, tools.get("recorder"), out / "bag", interrupted)
        code = _report_coordinator(coordinator.returncode, out)
    finally:
        if "recorder" in tools:
            # Before the nodes: it takes what is still on its way from their publishers, then
            # finalises the bag.
            recording, custom_data = _finish_recording(tools["recorder"], out / "bag", logs / "recorder.log",
                                                       scenario, started_utc)
            if (out / "bag" / "metadata.yaml").is_file():
                set_bag_custom_data(out / "bag", custom_data)
            _add_to_summary(out, recording)
        stop_processes(list(nodes.values()))
        if "dashboard" in tools:
            if interrupted["signal"] is None and code == 0:
                print("twin: run complete; the dashboard keeps showing it until Ctrl-C", file=sys.stderr)
                try:
                    while tools["dashboard"].poll() is None:
                        time.sleep(0.2)
                except KeyboardInterrupt:
                    pass
            stop_process(tools["dashboard"])
    for kind, proc in nodes.items():
        if proc.returncode not in (0, -signal.SIGINT, None):
            print(f"twin: the {kind} node {describe_exit(proc.returncode)} (log {logs / (kind + '.log')})",
                  file=sys.stderr)
    if code == 0 and recording is not None and not recording["complete"]:
        return 1
    return code


if __name__ == "__main__":
    raise SystemExit(main())
