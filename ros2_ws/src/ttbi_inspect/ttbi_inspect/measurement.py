"""The measurement: deck accelerations of one train pass read from a bag, checked for what the
inspection needs (at least two stations, a sample rate of at least 500 Hz, known positions).

Station positions come from the bag's /ttbi/bridge/displacement/<station> topics (point.x is
the station's position, README "Topics"), else from the scenario's sensor stations of that
name, else from the name itself (``x_<mm>mm``, ``span_<k>_8`` on a span of known length).
Problems are ScenarioError (``<field>: got <value>; <allowed>``), which the CLI prints and
exits 2 on.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ttbi_common.scenario import ScenarioError
from ttbi_io.bag_reader import BagReadError, open_bag
from ttbi_io.constants import ACCEL_TOPIC_PREFIX, IMU_TYPE, accel_topic, displacement_topic
from ttbi_record.decode import vector_series

from .detect import MIN_SAMPLE_RATE_HZ

ACCEL_PREFIX = ACCEL_TOPIC_PREFIX        # /ttbi/bridge/accel/<station>


@dataclass
class Measurement:
    t_s: np.ndarray
    acc_mps2: np.ndarray            # samples x stations
    stations: list                  # [{name, position_m}]

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / float(np.median(np.diff(self.t_s)))


def station_position_from_name(name: str, span_m: float | None) -> float | None:
    m = re.fullmatch(r"x_(\d+)mm", name)
    if m:
        return int(m.group(1)) / 1000.0
    m = re.fullmatch(r"span_(\d+)_8", name)
    if m and span_m is not None:
        return int(m.group(1)) * span_m / 8.0
    return None


def check_series(stations: list, t_s: np.ndarray, where: str = "bag") -> None:
    """The checks of a measurement: two or more stations, fs >= 500 Hz, enough samples."""
    names = [s["name"] for s in stations]
    if len(names) < 2:
        raise ScenarioError(f"{where}.{ACCEL_PREFIX}*", names,
                            "at least 2 accelerometer stations: one station cannot tell the deck's "
                            "response from the noise of that one sensor")
    if t_s is None or t_s.size < 8:
        raise ScenarioError(f"{where}.{ACCEL_PREFIX}{names[0]}", f"{0 if t_s is None else t_s.size} samples",
                            "at least 8 samples at common time stamps")
    fs = 1.0 / float(np.median(np.diff(t_s)))
    if fs < MIN_SAMPLE_RATE_HZ - 1e-6:
        raise ScenarioError(f"{where}.sample_rate_Hz", round(fs, 3),
                            f"at least {MIN_SAMPLE_RATE_HZ:g} Hz: the impacts ring the deck at 40-200 Hz")


def read_bag(path: str, scenario: dict | None = None, span_m: float | None = None) -> Measurement:
    try:
        bag = open_bag(path)
    except BagReadError as exc:
        raise ScenarioError("bag", str(path), f"a readable rosbag2/MCAP bag ({exc})") from None
    topics = sorted(t for t, info in bag.topics.items()
                    if t.startswith(ACCEL_PREFIX) and info.type == IMU_TYPE and info.count > 0)
    if not topics:
        raise ScenarioError("bag", f"{path} with topics {sorted(bag.topics)}",
                            f"deck accelerometer topics {ACCEL_PREFIX}<station> (sensor_msgs/Imu) with messages")
    known = scenario_positions(scenario)
    series, positions = {}, {}
    for topic in topics:
        name = topic[len(ACCEL_PREFIX):]
        t, _, v = vector_series(bag, topic)
        series[name] = (t, v[:, 2])
        positions[name] = _position(bag, name, known, span_m)
    return from_series(series, positions)


def scenario_positions(scenario: dict | None) -> dict:
    """Station name -> position (m) of the stations a scenario lists (none for the default ones)."""
    known = {}
    for st in ((scenario or {}).get("sensors") or {}).get("stations") or []:
        if isinstance(st, dict) and "position_m" in st:
            known[st.get("name", f"x_{int(round(st['position_m'] * 1000))}mm")] = float(st["position_m"])
    return known


def from_series(series: dict, positions: dict, where: str = "bag") -> Measurement:
    """A checked Measurement from name -> (t_s, acc_mps2) series (on their common time stamps)."""
    names = sorted(series)
    t = None
    for n in names:
        ti = np.asarray(series[n][0], dtype=float)
        t = ti if t is None else np.intersect1d(t, ti)
    cols = []
    for n in names:
        ti, vi = (np.asarray(a, dtype=float) for a in series[n])
        order = np.argsort(ti, kind="stable")
        cols.append(np.interp(t, ti[order], vi[order]))
    stations = [{"name": n, "position_m": float(positions[n])} for n in names]
    check_series(stations, t, where)
    return Measurement(t, np.column_stack(cols), stations)


def _position(bag, name: str, known: dict, span_m: float | None) -> float:
    topic = displacement_topic(name)
    if topic in bag.topics and bag.topics[topic].count > 0:
        _, _, v = vector_series(bag, topic)
        return float(v[0, 0])
    if name in known:
        return known[name]
    x = station_position_from_name(name, span_m)
    if x is None:
        raise ScenarioError(f"bag.{accel_topic(name)}", name,
                            f"a station whose position is known: {topic} in the bag, the scenario's "
                            "sensors.stations, or a name x_<mm>mm or span_<k>_8")
    return x
