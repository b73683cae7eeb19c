"""The twin's message vocabulary in one place (no ROS import at module level): topic and service
names, message types, QoS profiles and the EN 1990 deck acceleration limits.

The in-process bag, the live nodes, the recorder, the player, the analysis and the dashboard all
take their names from here, so they always agree (docs/recording.md, docs/dashboard.md).
"""

from __future__ import annotations

from typing import Any

# --------------------------------------------------------------------------------------------
# message types ('pkg/msg/Name')
# --------------------------------------------------------------------------------------------

IMU_TYPE = "sensor_msgs/msg/Imu"
POINT_TYPE = "geometry_msgs/msg/PointStamped"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
WHEEL_FORCES_TYPE = "ttbi_interfaces/msg/WheelRailForces"
INTERFACE_FORCE_TYPE = "ttbi_interfaces/msg/InterfaceForce"
RSSI_ESTIMATE_TYPE = "ttbi_interfaces/msg/RssiEstimate"
FUSED_ESTIMATE_TYPE = "ttbi_interfaces/msg/FusedRssiEstimate"

# --------------------------------------------------------------------------------------------
# topics and services
# --------------------------------------------------------------------------------------------

CLOCK_TOPIC = "/clock"
INTERFACE_TOPIC = "/ttbi/bridge/interface_force"
WHEEL_FORCE_TOPIC = "/ttbi/contact/wheel_rail_force"
#: The inspection's RSSI estimate after each train passage (ttbi_interfaces/msg/RssiEstimate).
RSSI_ESTIMATE_TOPIC = "/ttbi/inspect/estimate"
#: The inspection's passes fused and the depth's trend over them, after each train passage
#: (ttbi_interfaces/msg/FusedRssiEstimate).
FUSED_ESTIMATE_TOPIC = "/ttbi/inspect/fused"

#: Prefixes of the per-station and per-car topics (the station or car name follows).
ACCEL_TOPIC_PREFIX = "/ttbi/bridge/accel/"
DISPLACEMENT_TOPIC_PREFIX = "/ttbi/bridge/displacement/"
VEHICLE_TOPIC_PREFIX = "/ttbi/vehicle/"
BODY_ACCEL_SUFFIX = "/body_accel"

#: The namespace of every topic of the twin but /clock.
TTBI_TOPIC_PREFIX = "/ttbi/"
#: Every topic of the twin but /clock, as a topic pattern ('**' across name levels).
TTBI_TOPICS_PATTERN = TTBI_TOPIC_PREFIX + "**"
#: The deck accelerometers, as a topic pattern ('*' within one name level).
DECK_ACCEL_PATTERN = ACCEL_TOPIC_PREFIX + "*"

#: The waitset transport's request and reply topics, one pair per node (ttbi_io.lockstep): outside
#: /ttbi, so that the recorder takes them only when asked (the twin's --record-exchange).
LOCKSTEP_TOPIC_PREFIX = "/ttbi_lockstep/"
LOCKSTEP_TOPICS_PATTERN = LOCKSTEP_TOPIC_PREFIX + "**"
#: The step services' MODE_PING (VehicleStep.srv, TrackBridgeStep.srv; ttbi_io.lockstep checks
#: that both have it).
STEP_MODE_PING = 4

VEHICLE_STEP_SERVICE = "/ttbi/vehicle/step"
VEHICLE_HANDSHAKE_SERVICE = "/ttbi/vehicle/handshake"
TRACK_BRIDGE_STEP_SERVICE = "/ttbi/track_bridge/step"
TRACK_BRIDGE_HANDSHAKE_SERVICE = "/ttbi/track_bridge/handshake"


def accel_topic(station: str) -> str:
    """Deck accelerometer at a sensor station: sensor_msgs/Imu, linear_acceleration.z (m/s^2)."""
    return f"{ACCEL_TOPIC_PREFIX}{station}"


def displacement_topic(station: str) -> str:
    """Deck displacement at a sensor station: geometry_msgs/PointStamped, point.z (m)."""
    return f"{DISPLACEMENT_TOPIC_PREFIX}{station}"


def body_accel_topic(car: str) -> str:
    """Car body vertical acceleration: sensor_msgs/Imu, linear_acceleration.z (m/s^2)."""
    return f"{VEHICLE_TOPIC_PREFIX}{car}{BODY_ACCEL_SUFFIX}"


#: The MCAP header's library name of the project's bags (ttbi_io.bag writes it; ttbi_io.bag_reader
#: recognises a checkpointed file by it). It keeps the name the writer had when it lived in
#: ttbi_common, so the bags stay byte for byte what they were.
BAG_WRITER_LIBRARY = "ttbi_common.bag"

# --------------------------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------------------------

#: History depth of the sensor and result topics: about 2 s of the twin's densest output, so
#: that a recorder that falls briefly behind loses nothing, and one that subscribes with
#: transient-local durability while the run starts (DDS discovery takes a moment) still gets
#: the first samples. Writers keep the last SENSOR_QOS_DEPTH and never wait for a reader.
SENSOR_QOS_DEPTH = 5000
#: History depth of the lockstep services (one request at a time).
SERVICE_QOS_DEPTH = 10

#: ROS 2 "infinite" duration as rosbag2 writes it in QoS profiles.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
#: The offered QoS profile recorded for a topic unless the bag writer is given another: what
#: ``ros2 bag record`` stores for a default reliable, volatile publisher (history and depth are
#: not visible through discovery, hence 'unknown' and 0). rosbag2 metadata v9 form.
DEFAULT_QOS_PROFILE: dict[str, Any] = {
    "history": "unknown",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(INFINITE_DURATION),
    "lifespan": dict(INFINITE_DURATION),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(INFINITE_DURATION),
    "avoid_ros_namespace_conventions": False,
}
#: The offered QoS profile of the twin's sensor and result topics (:func:`sensor_qos`: reliable,
#: transient-local) as ``ros2 bag record`` and ttbi_record.recorder store it from discovery; the
#: in-process bag records its topics with it, so that a player offers what the twin offers and a
#: transient-local subscriber (the dashboard) matches.
SENSOR_QOS_PROFILE: dict[str, Any] = {**DEFAULT_QOS_PROFILE, "durability": "transient_local"}


def sensor_qos(depth: int = SENSOR_QOS_DEPTH, durability: str = "transient_local"):
    """The rclpy QoSProfile of the sensor and result topics: reliable, KEEP_LAST ``depth``,
    transient-local (or ``durability`` 'volatile'). Publishers and subscribers of the twin, the
    dashboard and the synthetic source all use it. Imports rclpy."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    policies = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL, "volatile": DurabilityPolicy.VOLATILE}
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      durability=policies[durability])


def service_qos():
    """The rclpy QoSProfile of the lockstep services: reliable, KEEP_LAST SERVICE_QOS_DEPTH."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SERVICE_QOS_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE)

