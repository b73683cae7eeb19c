"""Live inspection: the deck accelerometers of a running twin or a replay in, an estimate out
after each train, and the passes so far fused with the depth's trend over them.

    python -m ttbi_inspect.inspect_node --ros-args -p scenario:=NAME_OR_YAML
        [-p model:=MODEL.json] [-p refine:=true] [-p idle_s:=2.0] [-p output_topic:=/ttbi/inspect/estimate]
        [-p fused_topic:=/ttbi/inspect/fused] [-p history_size:=200] [-p fuse_max_passes:=20]

Subscribes to every /ttbi/bridge/accel/<station> topic it discovers (sensor_msgs/Imu,
linear_acceleration.z, header stamps in simulation time) and collects the samples of a pass.
A pass is over when no sample arrived for ``idle_s`` s (wall time) or when the stamps start
again from an earlier time (a new run or a replay's loop). Its time is the wall-clock UTC time
at which the node received its last sample (``time.time()``, s since the Unix epoch): when the
pass ended as the node saw it, not when the train passed a real bridge (a replay's passes get
the times of the replay).

Each pass is then inspected in a thread of its own, so that the executor keeps taking the
samples of the next train meanwhile (an inspection with its twin runs takes a few seconds on
the one-car train): the finder runs on it (ttbi_inspect.estimator.finder.estimate_pass, with
the finder model ``model``, default the bundled one, and the scenario's train, span and bridge
model) and the estimate is published as a ttbi_interfaces/msg/RssiEstimate on ``output_topic``
(default ttbi_io.constants.RSSI_ESTIMATE_TOPIC; :func:`estimate_message`: header stamp =
simulation time of the pass's last sample, frame "bridge", ``pass_end_utc_s`` the pass's time)
and logged as one line "estimate: {...}" with the JSON of the CLI's output plus "pass". A pass
that the inspection refuses (one station, too low a sample rate, a scenario the model was not
made for) is published with its reason in ``error`` and is not kept.

Every inspected pass is kept (pass_history.PassHistory, at most ``history_size``, the oldest
dropped first), and after each the most recent ``fuse_max_passes`` of them are fused (their
combs summed, each refined again at the fused position: one or two twin runs per pass, so this
bounds the cost) with the depth's trend over them, published as a
ttbi_interfaces/msg/FusedRssiEstimate on ``fused_topic`` (default
ttbi_io.constants.FUSED_ESTIMATE_TOPIC; :func:`fused_message`) and logged as one line
"fused: {...}" (pass_history.HistoryFusion.to_json: the passes fused, the twin runs and wall
time it took, the fused estimate with each pass at the fused position, the trend).

Ctrl-C (or SIGTERM through rclpy's handler) stops the node: an inspection under way stops
before its next twin run, nothing half-made is published, exit status 0. A bad parameter (a
scenario that does not load, history_size or fuse_max_passes below 1, idle_s not positive, a
value of another type than the parameter's default) is an error naming it, exit status 2.
"""

from __future__ import annotations

import json
import math
import queue
import sys
import threading
import time
import traceback
from datetime import datetime, timezone

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import Imu
from ttbi_interfaces.msg import FusedRssiEstimate, RssiEstimate

from ttbi_common.scenario import ScenarioError
from ttbi_io.cdr import split_ns
from ttbi_io.constants import ACCEL_TOPIC_PREFIX, FUSED_ESTIMATE_TOPIC, IMU_TYPE, RSSI_ESTIMATE_TOPIC, sensor_qos

from .estimator import twin_runs
from .estimator.finder import estimate_pass
from .estimator.fusion import PassRecord
from .estimator.kinematics import scenario_kinematics
from .estimator.measurement import from_series, scenario_positions, station_position
from .estimator.pass_estimate import PassEstimate
from .model.finder_model import default_model, load_model
from .pass_history import HistoryFusion, PassHistory


FRAME_ID = "bridge"
_FLOAT_FIELDS = ("score", "threshold", "position_m", "position_sigma_m", "depth_m", "depth_sigma_m",
                 "length_m", "length_min_m", "length_max_m", "speed_mps", "pass_end_utc_s")
_FUSED_FLOAT_FIELDS = ("score", "threshold", "first_stage_position_m", "position_m", "position_sigma_m", "depth_m",
                       "depth_sigma_m", "depth_min_m", "depth_max_m", "length_m", "length_min_m", "length_max_m",
                       "trend_rate_m_per_s", "trend_rate_sigma_m_per_s", "trend_p_value", "trend_alpha",
                       "trend_depth_at_mean_m", "trend_mean_utc_s")

PARAMETERS = {
    "scenario": (twin_runs.BASE_SCENARIO, "scenario YAML or bundled name: the train (layout, speed prior), span "
                 "and bridge model the passes are inspected with (its RSSI is ignored)"),
    "model": ("", "finder model JSON (default: the bundled one, made for the calibrated deck with the one-car train)"),
    "refine": (True, "run the second stage (the twin's template fitted: position, kind, depth, length) on each pass "
               "and refit every fused pass at the fused position; false: first stages only"),
    "idle_s": (2.0, "a pass is over when no accelerometer sample came for this long, wall s (> 0)"),
    "output_topic": (RSSI_ESTIMATE_TOPIC, "topic of each pass's ttbi_interfaces/msg/RssiEstimate"),
    "fused_topic": (FUSED_ESTIMATE_TOPIC, "topic of the ttbi_interfaces/msg/FusedRssiEstimate published after each "
                    "inspected pass: the passes fused and the depth's trend"),
    "history_size": (200, "inspected passes kept, at most (the oldest dropped first; >= 1)"),
    "fuse_max_passes": (20, "passes fused after each pass, at most: the most recent ones (each is refitted at the "
                        "fused position, one or two twin runs, so this bounds the cost; >= 1)"),
}
"""name -> (default, description): the node's ROS parameters."""


def _stamp(msg, t_s: float) -> None:
    sec, nsec, _ = split_ns(float(t_s))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
    msg.header.frame_id = FRAME_ID


def estimate_message(est: PassEstimate | None, pass_number: int, stamp_s: float, error: str = "",
                     end_utc_s: float = math.nan) -> RssiEstimate:
    """The RssiEstimate of one pass from its estimate ``est``, or of a refused pass (``est`` None,
    ``error`` why): stamp ``stamp_s`` (s, simulation time of the pass's last sample), ``end_utc_s``
    the wall-clock UTC time the pass ended (s since the Unix epoch). A value the estimate does not
    have (no RSSI, first stage only, a refused pass) is NaN, never a number that could be read as
    a position or a depth."""
    msg = RssiEstimate()
    _stamp(msg, stamp_s)
    msg.pass_number = int(pass_number)
    for name in _FLOAT_FIELDS:
        setattr(msg, name, math.nan)
    msg.pass_end_utc_s = float(end_utc_s)
    if est is None:
        msg.error = str(error)
        return msg
    msg.rssi_present = bool(est.rssi_present)
    msg.kind = est.kind or ""
    msg.score, msg.threshold = float(est.detection.score), float(est.detection.threshold)
    msg.speed_mps = float(est.train.speed_mps)
    if est.rssi_present:
        msg.position_m, msg.position_sigma_m = float(est.position_m), float(est.position_sigma_m)
    if est.size is not None:
        msg.depth_m, msg.depth_sigma_m, msg.length_m = est.size.depth_m, est.size.depth_sigma_m, est.size.length_m
        msg.length_min_m, msg.length_max_m = (float(v) for v in est.size.length_range_m)
    return msg


def fused_message(fusion: HistoryFusion) -> FusedRssiEstimate:
    """The FusedRssiEstimate of one fusion over the history (PassHistory.fuse): header stamp = the
    newest fused pass's end time (wall-clock UTC), the fused estimate and trend where they were
    made (NaN where not), and per fused pass (labels are pass numbers) its number, end time,
    speed and, where the passes were refitted at the fused position, its position and depth there."""
    msg = FusedRssiEstimate()
    records = fusion.records
    _stamp(msg, records[-1].time_s if records else 0.0)
    for name in _FUSED_FLOAT_FIELDS:
        setattr(msg, name, math.nan)
    msg.error = fusion.error
    msg.passes_in_history, msg.passes_fused = int(fusion.passes_in_history), len(records)
    msg.pass_numbers = [int(r.label) for r in records]
    msg.pass_end_utc_s = [float(r.time_s) for r in records]
    msg.pass_speed_mps = [float(r.estimate.train.speed_mps) for r in records]
    per_pass = {name: [math.nan] * len(records) for name in
                ("pass_position_m", "pass_position_sigma_m", "pass_depth_m", "pass_depth_sigma_m",
                 "pass_depth_min_m", "pass_depth_max_m")}
    f = fusion.fused
    if f is not None:
        msg.rssi_present = bool(f.rssi_present)
        msg.score, msg.threshold, msg.first_stage_position_m = float(f.score), float(f.threshold), f.first_stage_x_m
        msg.kind = f.kind or ""
        if f.position_m is not None:
            msg.position_m, msg.position_sigma_m = float(f.position_m), float(f.position_sigma_m)
        if f.size is not None:
            msg.depth_m, msg.depth_sigma_m = float(f.size.depth_m), float(f.size.depth_sigma_m)
            msg.depth_min_m, msg.depth_max_m = (float(v) for v in f.size.depth_range_m)
            msg.length_m = float(f.size.length_m)
            msg.length_min_m, msg.length_max_m = (float(v) for v in f.size.length_range_m)
        index = {r.label: k for k, r in enumerate(records)}
        for p in f.at_fused:
            k = index[p.label]
            per_pass["pass_position_m"][k], per_pass["pass_position_sigma_m"][k] = p.refinement.x_m, p.refinement.x_sigma_m
            per_pass["pass_depth_m"][k], per_pass["pass_depth_sigma_m"][k] = p.size.depth_m, p.size.depth_sigma_m
            per_pass["pass_depth_min_m"][k], per_pass["pass_depth_max_m"][k] = p.size.depth_range_m
    for name, values in per_pass.items():
        setattr(msg, name, [float(v) for v in values])
    tr = fusion.trend
    if tr is not None:
        msg.trend_passes = int(tr.passes)
        msg.trend_rate_m_per_s, msg.trend_rate_sigma_m_per_s = float(tr.rate_m_per_s), float(tr.rate_sigma_m_per_s)
        msg.trend_p_value, msg.trend_alpha, msg.growing = float(tr.p_value), float(tr.alpha), bool(tr.growing)
        msg.trend_depth_at_mean_m, msg.trend_mean_utc_s = float(tr.depth_at_mean_time_m), float(tr.t_mean_s)
    return msg


class InspectionStopped(Exception):
    """The node is stopping: the inspection under way ends before its next twin run."""


class InspectNode(Node):
    """Collects each pass's samples on the executor thread and inspects the passes, one after the
    other, in a worker thread (module doc)."""

    def __init__(self):
        super().__init__("ttbi_inspect")
        for name, (default, description) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=description))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.idle_s = float(p["idle_s"])
        if not self.idle_s > 0.0:
            raise ScenarioError("idle_s", p["idle_s"], "a wall time in s above 0")
        self.model = load_model(str(p["model"])) if p["model"] else default_model()
        self.base = twin_runs.base_scenario(str(p["scenario"]))
        self.train = scenario_kinematics(self.base)
        self.span = float(self.base["bridge"]["length_m"])
        self.refine = bool(p["refine"])
        self.history = PassHistory(self.model, p["history_size"], p["fuse_max_passes"], refine=self.refine,
                                   run=self._run)
        self.pub = self.create_publisher(RssiEstimate, str(p["output_topic"]), 10)
        self.fused_pub = self.create_publisher(FusedRssiEstimate, str(p["fused_topic"]), 10)
        # the sensor QoS, volatile: matches the twin's transient-local publishers and a player's volatile ones
        self.qos = sensor_qos(durability="volatile")
        self.subs = {}
        self.series = {}             # station -> ([t_s], [acc_mps2])
        self.last_wall = None        # monotonic time of the last sample
        self.last_utc = None         # wall-clock UTC time of the last sample, s since the Unix epoch
        self.last_stamp = None
        self.passes = 0
        self._queue = queue.Queue()
        self._stopping = threading.Event()
        self._worker = threading.Thread(target=self._work, name="inspection", daemon=True)
        self._worker.start()
        self.create_timer(0.5, self._tick)

    # ------------------------------------------------------------------ collecting (executor thread)
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic.startswith(ACCEL_TOPIC_PREFIX) and IMU_TYPE in types and topic not in self.subs:
                name = topic[len(ACCEL_TOPIC_PREFIX):]
                self.subs[topic] = self.create_subscription(Imu, topic, lambda m, n=name: self._sample(n, m), self.qos)
                self.get_logger().info(f"subscribed to {topic}")

    def _sample(self, name: str, msg: Imu) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.last_stamp is not None and t < self.last_stamp - 0.5 and self.series:
            self._finish_pass()      # the stamps start again: a new run
        ts, vs = self.series.setdefault(name, ([], []))
        ts.append(t)
        vs.append(msg.linear_acceleration.z)
        self.last_stamp = t if self.last_stamp is None else max(self.last_stamp, t)
        self.last_wall = time.monotonic()
        self.last_utc = time.time()

    def _tick(self) -> None:
        self._discover()
        if self.series and self.last_wall is not None and time.monotonic() - self.last_wall > self.idle_s:
            self._finish_pass()

    def _finish_pass(self) -> None:
        """Hand the pass collected so far to the worker and start the next one."""
        series, self.series = {k: v for k, v in self.series.items() if v[0]}, {}
        last_stamp, self.last_stamp = max((max(ts) for ts, _ in series.values()), default=0.0), None
        self.passes += 1
        samples = max((len(ts) for ts, _ in series.values()), default=0)
        ended = datetime.fromtimestamp(self.last_utc, timezone.utc).isoformat(timespec="milliseconds")
        self.get_logger().info(f"pass {self.passes} ended at {ended}: {len(series)} stations, {samples} samples; "
                               f"inspecting ({self._queue.qsize()} passes waiting before it)")
        self._queue.put((self.passes, series, last_stamp, self.last_utc))

    # ------------------------------------------------------------------ inspecting (worker thread)
    def _run(self, scenario: dict):
        """A twin run of the inspection (twin_runs.run_accel), unless the node is stopping."""
        if self._stopping.is_set():
            raise InspectionStopped()
        return twin_runs.run_accel(scenario)

    def _work(self) -> None:
        while not self._stopping.is_set():
            try:
                item = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                self._inspect(*item)
            except InspectionStopped:
                self._say_stopping(f"stopping: pass {item[0]} not finished")
                return
            except Exception:        # a defect of the inspection: say so and take the next pass
                if self._stopping.is_set():
                    return
                self.get_logger().error(f"pass {item[0]}: the inspection failed:\n{traceback.format_exc()}")

    def _say_stopping(self, text: str) -> None:
        """Log ``text`` while stopping: through the node's logger while its context is up (after
        Ctrl-C rclpy's handler has shut it down, and /rosout takes nothing more), else to stderr."""
        if self.context.ok():
            self.get_logger().info(text)
        else:
            print(f"[ttbi_inspect]: {text}", file=sys.stderr, flush=True)

    def _publish(self, publisher, msg) -> None:
        if self._stopping.is_set():
            raise InspectionStopped()
        publisher.publish(msg)

    def _inspect(self, number: int, series: dict, last_stamp: float, end_utc_s: float) -> None:
        """Inspect one pass, publish its estimate, keep it, fuse the history and publish that."""
        known = scenario_positions(self.base)
        try:
            positions = {name: station_position(name, self.span, known, where="topics") for name in series}
            meas = from_series(series, positions, where="topics")
            est = estimate_pass(self.model, meas, self.train, self.span, self.base, refine=self.refine, run=self._run)
        except ScenarioError as exc:
            self._publish(self.pub, estimate_message(None, number, last_stamp, str(exc), end_utc_s))
            self.get_logger().info("estimate: " + json.dumps({"error": str(exc), "pass": number}))
            return
        self._publish(self.pub, estimate_message(est, number, last_stamp, end_utc_s=end_utc_s))
        self.get_logger().info("estimate: " + json.dumps(dict(est.to_json(), **{"pass": number})))
        self.history.add(PassRecord(str(number), end_utc_s, meas, self.base, est))
        if len(self.history) > self.history.fuse_max_passes:
            self.get_logger().info(f"fusing the most recent {self.history.fuse_max_passes} of {len(self.history)} "
                                   "passes kept (fuse_max_passes)")
        fusion = self.history.fuse()
        self._publish(self.fused_pub, fused_message(fusion))
        self.get_logger().info("fused: " + json.dumps(fusion.to_json()))

    def stop(self, timeout_s: float = 30.0) -> None:
        """Stop the worker: an inspection under way ends before its next twin run."""
        self._stopping.set()
        self._worker.join(timeout_s)
        if self._worker.is_alive():
            self.get_logger().warning(f"the inspection did not stop within {timeout_s:g} s; leaving it")


def main(argv=None) -> int:
    rclpy.init(args=argv)
    try:
        node = InspectNode()
    except (ScenarioError, InvalidParameterTypeException) as exc:
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
