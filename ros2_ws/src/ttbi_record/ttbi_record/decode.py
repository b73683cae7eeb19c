"""Decode CDR messages of a bag (no ROS import): the sensor values with ttbi_io.cdr's decoders,
anything else with the dynamic decoder of mcap_ros2 built from the bag's own ros2msg schemas
(also the fallback for bytes ttbi_io.cdr does not read), flattened to columns for CSV.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from mcap_ros2._dynamic import generate_dynamic
from ttbi_io import cdr
from ttbi_io.bag_reader import Bag, BagReadError
from ttbi_io.constants import IMU_TYPE, POINT_TYPE


class DecodeError(BagReadError):
    pass


def malformed(topic: str, msg_type: str, index: int, log_time_ns: int, exc: Exception) -> DecodeError:
    """The error for a message that does not decode: names the topic, the message's index on it
    (0 = first) and its log time."""
    why = str(exc) or type(exc).__name__
    return DecodeError(f"{topic}: message {index} (log time {log_time_ns} ns) does not decode as {msg_type}: "
                       f"{why[:200]}")


class Decoders:
    """One dynamic decoder per topic type, built from the schema stored in the bag."""

    def __init__(self, bag: Bag):
        self.bag = bag
        self._cache: dict[str, Callable[[bytes], Any]] = {}

    def for_topic(self, topic: str) -> Callable[[bytes], Any]:
        info = self.bag.topics[topic]
        dec = self._cache.get(info.type)
        if dec is None:
            if info.schema_encoding != "ros2msg" or not info.schema:
                raise DecodeError(f"{topic}: the bag holds no ros2msg schema for {info.type} "
                                  f"(schema encoding {info.schema_encoding!r}): cannot decode it")
            try:
                table = generate_dynamic(info.type, info.schema)
            except Exception as exc:  # noqa: BLE001 - a schema the parser refuses
                raise DecodeError(f"{topic}: cannot parse the schema of {info.type}: {exc}") from None
            dec = table.get(info.type) or table.get(info.type.replace("/msg/", "/"))
            if dec is None:
                raise DecodeError(f"{topic}: schema for {info.type} does not define it")
            self._cache[info.type] = dec
        return dec


def _fast_vector(msg_type: str) -> Callable[[bytes], tuple]:
    return cdr.decode_imu_linear_acceleration if msg_type == IMU_TYPE else cdr.decode_point


def _vector_columns(bag: Bag, topics, decoders: Decoders) -> dict:
    """{topic: (t_s, log_time_ns, values (n, 3)) or the DecodeError of its first malformed
    message} of Imu / PointStamped topics, in one read of the bag."""
    getters = {t: ((lambda m: m.linear_acceleration) if bag.topics[t].type == IMU_TYPE else (lambda m: m.point))
               for t in topics}
    fast = {t: _fast_vector(bag.topics[t].type) for t in topics}
    columns = {t: ([], [], []) for t in topics}
    failed: dict[str, DecodeError] = {}
    for m in (bag.messages(list(topics)) if topics else ()):
        topic = m.topic
        if topic in failed:
            continue
        try:
            ts, *value = fast[topic](m.data)
        except cdr.CdrError:                   # odd data: the generic decoder
            try:
                msg = decoders.for_topic(topic)(m.data)
                ts = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                g = getters[topic](msg)
                value = (g.x, g.y, g.z)
            except DecodeError as exc:
                failed[topic] = exc
                continue
            except Exception as exc:  # noqa: BLE001 - whatever the bytes make the decoder raise
                failed[topic] = malformed(topic, bag.topics[topic].type, len(columns[topic][0]), m.log_time, exc)
                continue
        t, log, v = columns[topic]
        t.append(ts)
        v.append(value)
        log.append(m.log_time)
    return {topic: failed.get(topic) or (np.array(t, dtype=float), np.array(log, dtype=np.int64),
                                         np.array(v, dtype=float).reshape(-1, 3))
            for topic, (t, log, v) in columns.items()}


def vector_series_many(bag: Bag, topics, decoders: Decoders | None = None) -> dict:
    """{topic: (t_s from header stamps, log_time_ns, values (n, 3))} of Imu (linear_acceleration)
    or PointStamped (point) topics. All Imu and PointStamped topics of the bag are decoded in one
    read of it, the first time one is asked for, and kept (as arrays) with the bag, so that a
    tool asking for one topic after the other reads the bag once. Raises the DecodeError of the
    first topic (in the order given) that does not decode."""
    topics = list(topics)
    for topic in topics:
        if bag.topics[topic].type not in (IMU_TYPE, POINT_TYPE):
            raise DecodeError(f"{topic} is a {bag.topics[topic].type}, not an Imu or PointStamped")
    cache = bag.derived.setdefault("vector_series", {})
    if any(t not in cache for t in topics):
        every = [t for t, info in bag.topics.items() if info.type in (IMU_TYPE, POINT_TYPE) and t not in cache]
        cache.update(_vector_columns(bag, every, decoders or Decoders(bag)))
    for topic in topics:
        if isinstance(cache[topic], Exception):
            raise cache[topic]
    return {topic: cache[topic] for topic in topics}


def vector_series(bag: Bag, topic: str, decoders: Decoders | None = None):
    """(t_s from header stamps, log_time_ns, values (n, 3)) of an Imu (linear_acceleration) or a
    PointStamped (point) topic (see :func:`vector_series_many`)."""
    return vector_series_many(bag, [topic], decoders)[topic]


def flatten(value: Any, prefix: str = "", out: dict | None = None) -> dict:
    """Nested decoded message -> {dotted.name: scalar}; arrays as name.0, name.1, ...; byte arrays
    as hex strings."""
    out = {} if out is None else out
    slots = getattr(value, "__slots__", None)
    if slots is not None:
        for name in slots:
            flatten(getattr(value, name), f"{prefix}{name}.", out)
    elif isinstance(value, (bytes, bytearray)):
        out[prefix[:-1]] = bytes(value).hex()
    elif isinstance(value, (list, tuple, np.ndarray)):
        for i, item in enumerate(value):
            flatten(item, f"{prefix}{i}.", out)
    else:
        out[prefix[:-1]] = value.item() if hasattr(value, "item") else value
    return out
