"""The dashboard node: live bridge accelerometers in a browser (and optionally in Foxglove).

    python -m ttbi_dashboard.dashboard_node [--port 8765] [--host 127.0.0.1] [--window 2.0]
        [--scenario FILE_OR_NAME] [--limit 3.5] [--f1 HZ --f3 HZ] [--history 600] [--frame-rate 20]
        [--bridge-length M] [--identified FILE] [--foxglove-port 8766] [--ros-args -p port:=8765 ...]

Subscribes to every /ttbi/bridge/accel/<station> (sensor_msgs/Imu, found by a discovery timer:
any station the twin or a replay publishes), /ttbi/bridge/displacement/<station>
(geometry_msgs/PointStamped), /ttbi/contact/wheel_rail_force (ttbi_interfaces/WheelRailForces),
/ttbi/bridge/interface_force (ttbi_interfaces/InterfaceForce) and /clock, all as serialized
messages (``raw=True``: a sample costs a struct unpack, not a
Python message), reliable and transient-local (a dashboard that joins a running twin gets its
recent history; it never slows the twin: the twin's writers keep the last 5000 and do not wait).

It also takes the inspection's estimate from /ttbi/inspect/estimate once that topic is
ttbi_interfaces/RssiEstimate, and its passes fused with the depth's trend from /ttbi/inspect/fused
once that one is ttbi_interfaces/FusedRssiEstimate (both reliable, volatile: they match any
reliable writer).

Aggregation (aggregator.py) runs in the callbacks, under a lock; the analysis of the run
(analysis.py: EN 1990 verdict, spectra, exceedances) in a thread of its own; the web server
(web.py, tornado) in another, sending each browser a compact frame 20 times a second. The executor is spun in the main thread with ``spin_once`` (not
``spin_until_future_complete``, docs/design.md "rclpy latency"). Ctrl-C or SIGTERM: the web server
closes its sockets, the node is destroyed, exit code 0. A port already in use: exit code 2.

Every option is also a ROS parameter of the same name (``port``, ``host``, ``window_s``,
``buckets``, ``limit_mps2``, ``frame_rate_hz``, ``stale_s``, ``bridge_length_m``, ``scenario``,
``history_s``, ``f1_hz``, ``f3_hz``, ``identified``, ``foxglove_port``, ``foxglove_host``,
``discovery_period_s``); a command-line option wins over ``--ros-args -p``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

from .parameters import PARAMETERS



def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ttbi_dashboard.dashboard_node",
        description="Live web dashboard of the TTBI bridge accelerometers (ROS 2 node). Open the printed URL "
                    "in a browser. Topics: /ttbi/bridge/accel/* (discovered), /ttbi/bridge/displacement/*, "
                    "/ttbi/contact/wheel_rail_force, /clock on $ROS_DOMAIN_ID. Every option is also a ROS "
                    "parameter (--ros-args -p port:=8765 ...).",
        epilog="Ctrl-C stops it. See docs/dashboard.md.")
    for name, (default, flag, text) in PARAMETERS.items():
        parser.add_argument(flag, dest=name, type=type(default), default=None, help=text)
    return parser


def split_ros_args(argv: list) -> tuple[list, list]:
    """(our options, the ROS part from --ros-args on) of a command line."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return list(argv), []


def _make_node_class():
    """The node class (in ttbi_dashboard.node, imported late so that ``--help`` works without
    importing rclpy)."""
    from .node import DashboardNode

    return DashboardNode


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ours, ros_part = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] [%(name)s]: %(message)s")

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from .analysis import AnalysisWorker
    from .web import DashboardServer

    overrides = [Parameter(name, value=getattr(args, name)) for name in PARAMETERS
                 if getattr(args, name) is not None]
    rclpy.init(args=["ttbi_dashboard"] + ros_part,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = threading.Event()

    def request_stop(_signum, _frame):
        stop.set()

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node = server = worker = None
    try:
        try:
            node = _make_node_class()(overrides)
        except (ValueError, OSError, RuntimeError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        p = node.params
        scenario = node.aggregator.scenario
        info = {"node": node.get_fully_qualified_name(), "domain_id": os.environ.get("ROS_DOMAIN_ID", "0"),
                "bridge_length_m": node.aggregator.bridge_length_m or None,
                "scenario": scenario["name"] if scenario else None,
                "foxglove_port": node.foxglove.port if node.foxglove is not None else None}
        worker = AnalysisWorker(node.aggregator, float(p["f1_hz"]) or None, float(p["f3_hz"]) or None,
                                identified=node.identified)
        worker.start()
        server = DashboardServer(node.aggregator, host=p["host"], port=int(p["port"]),
                                 frame_rate_hz=float(p["frame_rate_hz"]), info=info)
        try:
            server.start()
        except OSError as exc:
            print(f"error: cannot listen on {p['host']}:{p['port']}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        if not (p["host"].startswith("127.") or p["host"] in ("localhost", "::1")):
            print(f"warning: serving on {p['host'] or 'every address'}: other machines can open the page "
                  "(it has no authentication)", file=sys.stderr, flush=True)
        host = p["host"] if ":" not in p["host"] else f"[{p['host']}]"
        print(f"dashboard: serving http://{host}:{server.port}/ (ROS_DOMAIN_ID {info['domain_id']}); "
              "Ctrl-C stops it", flush=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        print("dashboard: stopping", flush=True)
        return 0
    finally:
        if worker is not None:
            worker.stop()
        if server is not None:
            server.stop()
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)


if __name__ == "__main__":
    raise SystemExit(main())
