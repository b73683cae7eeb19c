"""What the recorder and the player share on the ROS side: message classes by type name, QoS
profiles to and from rosbag2's metadata form, signal handling."""

from __future__ import annotations

import signal
from typing import Any, Callable

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from ttbi_io.constants import INFINITE_DURATION as INFINITE  # rosbag2's spelling of an infinite duration
from ttbi_io.msg_definitions import MessageTypeError, message_class  # noqa: F401 - the recorder's and player's
_INFINITE_NS = 9223372036854775807


def _duration_dict(d: Duration | None) -> dict:
    ns = int(d.nanoseconds) if d is not None else _INFINITE_NS
    if ns >= _INFINITE_NS or ns < 0:
        return dict(INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _duration(value: Any) -> Duration | None:
    if not isinstance(value, dict):
        return None
    sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
    if sec >= INFINITE["sec"]:
        return None
    return Duration(seconds=sec, nanoseconds=nsec)


_HISTORY = {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all",
            HistoryPolicy.SYSTEM_DEFAULT: "system_default"}
_RELIABILITY = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort",
                ReliabilityPolicy.SYSTEM_DEFAULT: "system_default"}
_DURABILITY = {DurabilityPolicy.VOLATILE: "volatile", DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
               DurabilityPolicy.SYSTEM_DEFAULT: "system_default"}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: "automatic", LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
               LivelinessPolicy.SYSTEM_DEFAULT: "system_default"}


def qos_to_dict(q: QoSProfile) -> dict:
    """A (discovered) QoS profile in rosbag2 metadata v9 form."""
    return {
        "history": _HISTORY.get(q.history, "unknown"),
        "depth": int(q.depth),
        "reliability": _RELIABILITY.get(q.reliability, "unknown"),
        "durability": _DURABILITY.get(q.durability, "unknown"),
        "deadline": _duration_dict(q.deadline),
        "lifespan": _duration_dict(q.lifespan),
        "liveliness": _LIVELINESS.get(q.liveliness, "unknown"),
        "liveliness_lease_duration": _duration_dict(q.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions),
    }


def _policy(value: Any, names: dict, numbers: dict):
    """A policy from rosbag2 metadata: a name (v9) or an enum number (older versions)."""
    if isinstance(value, str):
        for policy, name in names.items():
            if name == value.lower():
                return policy
        return None
    if isinstance(value, int):
        return numbers.get(value)
    return None


def replay_qos(offered: list, depth: int) -> QoSProfile:
    """The QoS a player offers for a topic recorded with these offered profiles: reliable unless a
    recorded publisher was best effort, transient-local if every recorded publisher was (as
    rosbag2 play adapts), KEEP_LAST ``depth``; deadline/lifespan/liveliness as recorded."""
    reliabilities, durabilities = [], []
    first = offered[0] if offered else {}
    for p in offered or []:
        if not isinstance(p, dict):
            continue
        reliabilities.append(_policy(p.get("reliability"), _RELIABILITY,
                                     {1: ReliabilityPolicy.RELIABLE, 2: ReliabilityPolicy.BEST_EFFORT}))
        durabilities.append(_policy(p.get("durability"), _DURABILITY,
                                    {1: DurabilityPolicy.TRANSIENT_LOCAL, 2: DurabilityPolicy.VOLATILE}))
    reliability = (ReliabilityPolicy.BEST_EFFORT if ReliabilityPolicy.BEST_EFFORT in reliabilities
                   else ReliabilityPolicy.RELIABLE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL
                  if durabilities and all(d == DurabilityPolicy.TRANSIENT_LOCAL for d in durabilities)
                  else DurabilityPolicy.VOLATILE)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability, durability=durability)
    if isinstance(first, dict):
        for key in ("deadline", "lifespan"):
            d = _duration(first.get(key))
            if d is not None and d.nanoseconds > 0:
                setattr(qos, key, d)
    return qos


def install_stop_handlers(on_stop: Callable[[int], None]) -> dict:
    """SIGINT and SIGTERM call ``on_stop(signum)``; returns the previous handlers."""
    previous = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        previous[s] = signal.signal(s, lambda signum, _frame: on_stop(signum))
    return previous
