"""The dashboard's ROS 2 node: raw subscriptions to the twin's sensor topics feeding the
aggregator (docs/dashboard.md). Imports rclpy; ttbi_dashboard.dashboard_node imports this module
only when it starts the node, so that ``--help`` works without rclpy."""

from __future__ import annotations

import math

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from ttbi_interfaces.msg import WheelRailForces
from ttbi_io.cdr import (CdrError, decode_clock, decode_imu_z, decode_point_stamped, decode_stamp,
                         decode_wheel_rail_forces)
from ttbi_io.constants import (ACCEL_TOPIC_PREFIX, CLOCK_TOPIC, CLOCK_TYPE, DISPLACEMENT_TOPIC_PREFIX, IMU_TYPE,
                               POINT_TYPE, TTBI_TOPIC_PREFIX, WHEEL_FORCE_TOPIC, WHEEL_FORCES_TYPE, sensor_qos)
from ttbi_io.msg_definitions import MessageTypeError, message_class

from .aggregator import Aggregator
from .dashboard_node import PARAMETERS, bridge_length_from_scenario

DRAIN_MAX = 500          # messages taken per callback beyond the one the executor hands over

# Reliable + transient-local, as the twin publishes: all samples (the shown peak is the true
# peak), and the recent history of a run already going. Keep-last: a reader never makes a
# writer wait.
_QOS = sensor_qos()


class DashboardNode(Node):
    """Subscribes (raw, sensor QoS) to the deck sensors, the wheel-rail forces and /clock, and
    feeds the aggregator (and the Foxglove bridge, if any) from the executor's callbacks."""

    def __init__(self, parameter_overrides=None):
        super().__init__("ttbi_dashboard", parameter_overrides=parameter_overrides or [])
        for name, (default, _, _) in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        length = float(p["bridge_length_m"])
        if length <= 0 and p["scenario"]:
            length = bridge_length_from_scenario(p["scenario"])
        self.aggregator = Aggregator(window_s=float(p["window_s"]), buckets=int(p["buckets"]),
                                     limit_mps2=float(p["limit_mps2"]), stale_s=float(p["stale_s"]),
                                     bridge_length_m=length)
        self.foxglove = None
        if int(p["foxglove_port"]) >= 0:
            from .foxglove_bridge import FoxgloveBridge
            self.foxglove = FoxgloveBridge(p["foxglove_host"], int(p["foxglove_port"]))
            self.get_logger().info(f"foxglove: ws://{p['foxglove_host']}:{self.foxglove.port} "
                                   "(subprotocols foxglove.sdk.v1 and foxglove.websocket.v1)")
        self.subs = {}
        self._subscribe(CLOCK_TOPIC, Clock, self.on_clock, CLOCK_TYPE)
        self._subscribe(WHEEL_FORCE_TOPIC, WheelRailForces, self.on_wheels, WHEEL_FORCES_TYPE)
        self.discover()
        self.create_timer(float(p["discovery_period_s"]), self.discover)

    # ---------------------------------------------------------- subscriptions
    def _subscribe(self, topic, msg_cls, callback, type_name) -> None:
        self.subs[topic] = self._draining_subscription(msg_cls, topic, callback)
        if self.foxglove is not None:
            self.foxglove.add_topic(topic, type_name)

    def _draining_subscription(self, msg_cls, topic, callback):
        """A raw subscription whose callback also takes what else is queued (up to DRAIN_MAX).

        The executor takes one message per subscription per wait; with ~20 topics at the twin's
        full rate the wait set is rebuilt for every message and the node tops out at a few
        thousand messages a second. Taking the queue in the callback: tens of thousands.
        """
        holder = []

        def on_message(data):
            callback(data)
            sub = holder[0]
            for _ in range(DRAIN_MAX):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                callback(taken[0])

        holder.append(self.create_subscription(msg_cls, topic, on_message, _QOS, raw=True))
        return holder[0]

    def discover(self) -> None:
        for topic, type_names in self.get_topic_names_and_types():
            if topic in self.subs:
                continue
            if topic.startswith(ACCEL_TOPIC_PREFIX) and IMU_TYPE in type_names:
                station = topic[len(ACCEL_TOPIC_PREFIX):]
                self.aggregator.channel(station, topic)
                self._subscribe(topic, Imu, lambda data, s=station, tp=topic: self.on_accel(s, tp, data),
                                IMU_TYPE)
            elif topic.startswith(DISPLACEMENT_TOPIC_PREFIX) and POINT_TYPE in type_names:
                station = topic[len(DISPLACEMENT_TOPIC_PREFIX):]
                self._subscribe(topic, PointStamped, lambda data, s=station, tp=topic: self.on_disp(s, tp, data),
                                POINT_TYPE)
            elif self.foxglove is not None and topic.startswith(TTBI_TOPIC_PREFIX) and len(type_names) == 1:
                self._forward_only(topic, type_names[0])
            else:
                continue
            self.get_logger().info(f"subscribed to {topic}")

    def _forward_only(self, topic: str, type_name: str) -> None:
        """A /ttbi topic the page does not show (body accelerations, interface force): Foxglove only."""
        try:
            msg_cls = message_class(type_name)
        except MessageTypeError:
            msg_cls = None
        if msg_cls is None:
            self.get_logger().warning(f"foxglove: not forwarding {topic}: no Python class for {type_name}")
        if msg_cls is None or not self.foxglove.add_topic(topic, type_name):
            self.subs[topic] = None            # do not try again
            return

        def forward(data, tp=topic):
            try:
                t = decode_stamp(data)
            except CdrError:
                t = None
            self._fox(tp, data, t)

        self.subs[topic] = self._draining_subscription(msg_cls, topic, forward)

    # ---------------------------------------------------------- callbacks (executor thread)
    def _fox(self, topic, data, t) -> None:
        if self.foxglove is not None:
            self.foxglove.log(topic, data, None if t is None or t < 0 else int(round(t * 1e9)))

    def _bad(self, topic, exc) -> None:
        self.aggregator.decode_errors += 1
        if self.aggregator.decode_errors <= 5:
            self.get_logger().warning(f"{topic}: cannot decode a message: {exc}")

    def on_accel(self, station, topic, data) -> None:
        try:
            t, a = decode_imu_z(data)
        except CdrError as exc:
            return self._bad(topic, exc)
        self.aggregator.add_accel(station, t, a, topic)
        self._fox(topic, data, t)

    def on_disp(self, station, topic, data) -> None:
        try:
            t, x, z = decode_point_stamped(data)
        except CdrError as exc:
            return self._bad(topic, exc)
        if math.isfinite(x) and math.isfinite(z):
            self.aggregator.add_disp(station, t, x, z)
        self._fox(topic, data, t)

    def on_clock(self, data) -> None:
        try:
            t = decode_clock(data)
        except CdrError as exc:
            return self._bad(CLOCK_TOPIC, exc)
        self.aggregator.add_clock(t)
        self._fox(CLOCK_TOPIC, data, t)

    def on_wheels(self, data) -> None:
        try:
            t, ids, xs, fs, touch = decode_wheel_rail_forces(data)
        except CdrError as exc:
            return self._bad(WHEEL_FORCE_TOPIC, exc)
        if all(math.isfinite(v) for v in xs) and all(math.isfinite(v) for v in fs):
            self.aggregator.add_wheels(t, ids, xs, fs, touch)
        self._fox(WHEEL_FORCE_TOPIC, data, t)

    def destroy_node(self):
        if self.foxglove is not None:
            self.foxglove.stop()
            self.foxglove = None
        return super().destroy_node()
