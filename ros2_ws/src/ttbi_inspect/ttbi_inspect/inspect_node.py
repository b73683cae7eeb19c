"""Live inspection: the deck accelerometers of a running twin or a replay in, an estimate out
after each train.

    python -m ttbi_inspect.inspect_node --ros-args -p scenario:=NAME_OR_YAML
        [-p refine:=true] [-p idle_s:=2.0] [-p output_topic:=/ttbi/inspect/estimate]

Subscribes to every /ttbi/bridge/accel/<station> topic it discovers (sensor_msgs/Imu,
linear_acceleration.z, header stamps in simulation time) and collects the samples of a pass.
A pass is over when no sample arrived for ``idle_s`` s (wall time) or when the stamps start
again from an earlier time (a new run or a replay's loop); the node then runs
ttbi_inspect.inspect.analyse on it with the scenario's train, span and bridge model and
publishes the estimate as JSON in a std_msgs/String on ``output_topic`` (the same keys as the
CLI's output, plus "pass": the pass's number), and logs one line "estimate: {...}". A pass
that the inspection refuses (one station, too low a sample rate) is published as
{"error": "..."}.
"""

from __future__ import annotations

import json
import time

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from ttbi_common.scenario import ScenarioError
from ttbi_io.constants import IMU_TYPE, sensor_qos

from . import inspect as inspect_cli
from . import twin_runs
from .measurement import ACCEL_PREFIX, from_series, scenario_positions, station_position_from_name



class InspectNode(Node):
    def __init__(self):
        super().__init__("ttbi_inspect")
        self.declare_parameter("scenario", twin_runs.BASE_SCENARIO)
        self.declare_parameter("refine", True)
        self.declare_parameter("idle_s", 2.0)
        self.declare_parameter("output_topic", "/ttbi/inspect/estimate")
        self.base = twin_runs.base_scenario(str(self.get_parameter("scenario").value))
        self.speed, self.axles = twin_runs.axle_layout(self.base)
        self.span = float(self.base["bridge"]["length_m"])
        self.refine = bool(self.get_parameter("refine").value)
        self.idle_s = float(self.get_parameter("idle_s").value)
        self.pub = self.create_publisher(String, str(self.get_parameter("output_topic").value), 10)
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
        self.last_stamp = None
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
        est["pass"] = self.passes
        text = json.dumps(est)
        self.pub.publish(String(data=text))
        self.get_logger().info("estimate: " + text)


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
