"""The dashboard's ROS 2 node: raw subscriptions to the twin's sensor topics feeding the
aggregator (docs/dashboard.md). Imports rclpy; ttbi_dashboard.dashboard_node imports this module
only when it starts the node, so that ``--help`` works without rclpy."""

from __future__ import annotations

import math

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from ttbi_interfaces.msg import FusedRssiEstimate, InterfaceForce, RssiEstimate, WheelRailForces
from ttbi_io.cdr import (CdrError, decode_clock, decode_imu_z, decode_interface_force, decode_point_stamped,
                         decode_stamp, decode_wheel_rail_forces)
from ttbi_contact.assessment.en1990 import EN1990_BALLASTED_LIMIT_MPS2
from ttbi_io.constants import (ACCEL_TOPIC_PREFIX, CLOCK_TOPIC, CLOCK_TYPE, DISPLACEMENT_TOPIC_PREFIX,
                               FUSED_ESTIMATE_TOPIC, FUSED_ESTIMATE_TYPE, IMU_TYPE, INTERFACE_FORCE_TYPE, INTERFACE_TOPIC, POINT_TYPE, RSSI_ESTIMATE_TOPIC,
                               RSSI_ESTIMATE_TYPE, TTBI_TOPIC_PREFIX, WHEEL_FORCE_TOPIC, WHEEL_FORCES_TYPE, sensor_qos)
from ttbi_io.msg_definitions import MessageTypeError, message_class
from ttbi_io.rclpy_waitset import take_raw_held

from .aggregator import Aggregator
from .identified_info import identified_info
from .parameters import PARAMETERS
from .scenario_info import scenario_info

DRAIN_MAX = 500          # messages taken per callback beyond the one the executor hands over

# Reliable + transient-local, as the twin publishes: all samples (the shown peak is the true
# peak), and the recent history of a run already going. Keep-last: a reader never makes a
# writer wait.
_QOS = sensor_qos()
# The inspection's estimates: reliable, volatile (matches a volatile or a transient-local writer).
_ESTIMATE_QOS = sensor_qos(depth=10, durability="volatile")
ESTIMATE_FIELDS = ("pass_number", "error", "rssi_present", "score", "threshold", "position_m", "position_sigma_m",
                   "kind", "depth_m", "depth_sigma_m", "length_m", "length_min_m", "length_max_m", "speed_mps",
                   "pass_end_utc_s")
FUSED_FIELDS = tuple(f for f in FusedRssiEstimate.get_fields_and_field_types() if f != "header")


def _plain(value):
    """A message field for the page's JSON: numbers and strings as they are, NaN as None, arrays as lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (str, bool, int)):
        return value
    return [_plain(v) for v in value]


class DashboardNode(Node):
    """Subscribes (raw, sensor QoS) to the deck sensors, the wheel-rail forces and /clock, and
    feeds the aggregator (and the Foxglove bridge, if any) from the executor's callbacks."""

    def __init__(self, parameter_overrides=None):
        super().__init__("ttbi_dashboard", parameter_overrides=parameter_overrides or [])
        for name, (default, _, _) in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        for name, low in (("history_s", float(p["window_s"])), ("f1_hz", 0.0), ("f3_hz", 0.0), ("limit_mps2", 0.0)):
            if not float(p[name]) >= low:
                raise ValueError(f"{PARAMETERS[name][1]}: got {p[name]}; at least {low:g}")
        scenario = scenario_info(p["scenario"]) if p["scenario"] else None
        self.identified = identified_info(p["identified"]) if p["identified"] else None
        limit = float(p["limit_mps2"]) or (scenario["limit_mps2"] if scenario else EN1990_BALLASTED_LIMIT_MPS2)
        self.aggregator = Aggregator(window_s=float(p["window_s"]), buckets=int(p["buckets"]),
                                     limit_mps2=limit, stale_s=float(p["stale_s"]),
                                     bridge_length_m=float(p["bridge_length_m"]), history_s=float(p["history_s"]),
                                     scenario=scenario)
        self.foxglove = None
        if int(p["foxglove_port"]) >= 0:
            from .foxglove_bridge import FoxgloveBridge
            self.foxglove = FoxgloveBridge(p["foxglove_host"], int(p["foxglove_port"]))
            self.get_logger().info(f"foxglove: ws://{p['foxglove_host']}:{self.foxglove.port} "
                                   "(subprotocols foxglove.sdk.v1 and foxglove.websocket.v1)")
        self.subs = {}
        self._subscribe(CLOCK_TOPIC, Clock, self.on_clock, CLOCK_TYPE)
        self._subscribe(WHEEL_FORCE_TOPIC, WheelRailForces, self.on_wheels, WHEEL_FORCES_TYPE)
        self._subscribe(INTERFACE_TOPIC, InterfaceForce, self.on_interface, INTERFACE_FORCE_TYPE)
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
                data = take_raw_held(sub)
                if data is None:
                    break
                callback(data)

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
            elif topic == RSSI_ESTIMATE_TOPIC and RSSI_ESTIMATE_TYPE in type_names:
                self.subs[topic] = self.create_subscription(RssiEstimate, topic, self.on_estimate, _ESTIMATE_QOS)
                if self.foxglove is not None:
                    self.foxglove.add_topic(topic, RSSI_ESTIMATE_TYPE)
            elif topic == FUSED_ESTIMATE_TOPIC and FUSED_ESTIMATE_TYPE in type_names:
                self.subs[topic] = self.create_subscription(FusedRssiEstimate, topic, self.on_fused, _ESTIMATE_QOS)
                if self.foxglove is not None:
                    self.foxglove.add_topic(topic, FUSED_ESTIMATE_TYPE)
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

    def on_interface(self, data) -> None:
        try:
            t, total, _, _ = decode_interface_force(data)
        except CdrError as exc:
            return self._bad(INTERFACE_TOPIC, exc)
        if math.isfinite(total):
            self.aggregator.add_interface(t, total)
        self._fox(INTERFACE_TOPIC, data, t)

    def on_estimate(self, msg) -> None:
        """The inspection's RSSI estimate (a message object: one per train passage)."""
        estimate = {name: getattr(msg, name) for name in ESTIMATE_FIELDS}
        estimate["t"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.aggregator.set_estimate({k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                                      for k, v in estimate.items()})
        if self.foxglove is not None:
            from rclpy.serialization import serialize_message
            self._fox(RSSI_ESTIMATE_TOPIC, serialize_message(msg), estimate["t"])

    def on_fused(self, msg) -> None:
        """The inspection's passes fused and the depth's trend (a message object: one per train
        passage): its fields, arrays as lists, NaN as None; ``t`` its stamp (UTC, s)."""
        fused = {name: _plain(getattr(msg, name)) for name in FUSED_FIELDS}
        fused["t"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.aggregator.set_fused(fused)
        if self.foxglove is not None:
            from rclpy.serialization import serialize_message
            self._fox(FUSED_ESTIMATE_TOPIC, serialize_message(msg), fused["t"])

    def destroy_node(self):
        if self.foxglove is not None:
            self.foxglove.stop()
            self.foxglove = None
        return super().destroy_node()
