"""Live inspection: the deck accelerometers of a running twin or a replay in, an estimate out
after each train.

    python -m ttbi_inspect.inspect_node --ros-args -p scenario:=NAME_OR_YAML
        [-p refine:=true] [-p idle_s:=2.0] [-p output_topic:=/ttbi/inspect/estimate]

Subscribes to every /ttbi/bridge/accel/<station> topic it discovers (sensor_msgs/Imu,
linear_acceleration.z, header stamps in simulation time) and collects the samples of a pass.
A pass is over when no sample arrived for ``idle_s`` s (wall time) or when the stamps start
again from an earlier time (a new run or a replay's loop); the node then runs
ttbi_inspect.inspect.analyse on it with the scenario's train, span and bridge model and
publishes the estimate as a ttbi_interfaces/msg/RssiEstimate on ``output_topic`` (default
ttbi_io.constants.RSSI_ESTIMATE_TOPIC; :func:`estimate_message`: header stamp = simulation time
of the pass's last sample, frame "bridge"), and logs one line "estimate: {...}" with the JSON
of the CLI's output plus "pass". A pass that the inspection refuses (one station, too low a
sample rate) is published with its reason in ``error``.
"""

from __future__ import annotations

import json
import math
import time

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import Imu
from ttbi_interfaces.msg import RssiEstimate

from ttbi_common.scenario import ScenarioError
from ttbi_io.constants import IMU_TYPE, RSSI_ESTIMATE_TOPIC, sensor_qos
from ttbi_io.cdr import split_ns

from . import inspect as inspect_cli
from . import twin_runs
from .measurement import ACCEL_PREFIX, from_series, scenario_positions, station_position_from_name


FRAME_ID = "bridge"
_FLOAT_FIELDS = ("score", "threshold", "position_m", "position_sigma_m", "depth_m", "depth_sigma_m",
                 "length_m", "length_min_m", "length_max_m", "speed_mps")


def estimate_message(est: dict, pass_number: int, stamp_s: float) -> RssiEstimate:
    """The RssiEstimate of one pass from the CLI's estimate ``est`` (or {"error": ...}): stamp
    ``stamp_s`` (s, simulation time of the pass's last sample). A value the estimate does not
    have (no RSSI, first stage only, a refused pass) is NaN, never a number that could be read
    as a position or a depth."""
    msg = RssiEstimate()
    sec, nsec, _ = split_ns(float(stamp_s))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
    msg.header.frame_id = FRAME_ID
    msg.pass_number = int(pass_number)
    for name in _FLOAT_FIELDS:
        setattr(msg, name, math.nan)
    if est.get("error"):
        msg.error = str(est["error"])
        return msg
    msg.rssi_present = bool(est["rssi_present"])
    msg.kind = est.get("kind") or ""
    values = dict(est, speed_mps=est["speed_kmh"] / 3.6)
    if est.get("length_range_m"):
        values["length_min_m"], values["length_max_m"] = est["length_range_m"]
    for name in _FLOAT_FIELDS:
        if values.get(name) is not None:
            setattr(msg, name, float(values[name]))
    return msg


class InspectNode(Node):
    def __init__(self):
        super().__init__("ttbi_inspect")
        self.declare_parameter("scenario", twin_runs.BASE_SCENARIO)
        self.declare_parameter("refine", True)
        self.declare_parameter("idle_s", 2.0)
        self.declare_parameter("output_topic", RSSI_ESTIMATE_TOPIC)
        self.base = twin_runs.base_scenario(str(self.get_parameter("scenario").value))
        self.speed, self.axles = twin_runs.axle_layout(self.base)
        self.span = float(self.base["bridge"]["length_m"])
        self.refine = bool(self.get_parameter("refine").value)
        self.idle_s = float(self.get_parameter("idle_s").value)
        self.pub = self.create_publisher(RssiEstimate, str(self.get_parameter("output_topic").value), 10)
        # the sensor QoS, volatile: matches the twin's transient-local publishers and a player's volatile ones
        self.qos = sensor_qos(durability="volatile")
        self.subs = {}
        self.series = {}             # station -> ([t_s], [acc_mps2])
        self.last_wall = None
        self.last_stamp = None
        self.passes = 0
        self.create_timer(0.5, self._tick)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic.startswith(ACCEL_PREFIX) and IMU_TYPE in types and topic not in self.subs:
                name = topic[len(ACCEL_PREFIX):]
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

    def _tick(self) -> None:
        self._discover()
        if self.series and self.last_wall is not None and time.monotonic() - self.last_wall > self.idle_s:
            self._finish_pass()

    def _finish_pass(self) -> None:
        series, self.series = {k: v for k, v in self.series.items() if v[0]}, {}
        last_stamp, self.last_stamp = max((max(ts) for ts, _ in series.values()), default=0.0), None
        self.passes += 1
        known = scenario_positions(self.base)
        try:
            positions = {}
            for name in series:
                x = known.get(name, station_position_from_name(name, self.span))
                if x is None:
                    raise ScenarioError(f"{ACCEL_PREFIX}{name}", name, "a station of the scenario or named "
                                        "x_<mm>mm / span_<k>_8")
                positions[name] = x
            meas = from_series(series, positions, where="topics")
            est = inspect_cli.analyse(meas, self.speed, list(self.axles), self.span, self.base, refine=self.refine)
        except ScenarioError as exc:
            est = {"error": str(exc)}
        self.pub.publish(estimate_message(est, self.passes, last_stamp))
        est["pass"] = self.passes
        self.get_logger().info("estimate: " + json.dumps(est))


def main(argv=None) -> int:
    rclpy.init(args=argv)
    node = InspectNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    main()
