"""Measured passes made from twin runs, for the tests and the studies: the track-bridge node's
sensor noise, and bags of deck accelerations.

Sensor noise is added exactly as the track-bridge node adds it to what it publishes
(ttbi_bridge.track_bridge_node: ``numpy.random.default_rng(noise_seed)``, at each sample one
``normal(0, accel_noise_std_mps2, n_stations)`` draw in station order), so a bag written here
holds what a live twin with those node parameters would publish. A bag may say when its pass
was (``recorded_utc``: custom_data and log times as the runner's bags have them) and carry
other custom data (e.g. the bridge's ``bridge_sha256``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ttbi_io.bag import Rosbag2Writer
from ttbi_io.bag_metadata import RECORDED_UTC_KEY, parse_utc, utc_iso
from ttbi_io.cdr import encode_imu_z, encode_point_stamped, split_ns
from ttbi_io.constants import IMU_TYPE, POINT_TYPE, accel_topic, displacement_topic

from ..estimator.twin_runs import AccelRecord


def add_node_noise(acc_mps2: np.ndarray, std_mps2: float, seed: int) -> np.ndarray:
    """The track-bridge node's sensor noise: one normal(0, std, n_stations) draw per sample."""
    acc = np.array(acc_mps2, dtype=float, copy=True)
    if std_mps2 <= 0.0:
        return acc
    rng = np.random.default_rng(int(seed))
    for k in range(acc.shape[0]):
        acc[k] = acc[k] + rng.normal(0.0, std_mps2, acc.shape[1])
    return acc


def write_accel_bag(folder: Path, rec: AccelRecord, *, stations=None, every: int = 1,
                    with_positions: bool = True, recorded_utc=None, custom_data: dict | None = None) -> Path:
    """A rosbag2/MCAP bag with /ttbi/bridge/accel/<station> (sensor_msgs/Imu) of ``stations``
    (default all), every ``every``-th sample, and (``with_positions``) the stations' displacement
    topics, whose point.x carries each station's position (m; point.z is written as 0).

    ``recorded_utc`` (an ISO 8601 text or an aware datetime): when the pass was; it goes into
    metadata.yaml custom_data (recorded_utc) and the log times are that time plus the samples'
    simulation time, as in the runner's bags (without it they are the simulation time, from the
    epoch). ``custom_data``: more key/values for metadata.yaml."""
    names = list(rec.stations) if stations is None else list(stations)
    cols = [rec.stations.index(n) for n in names]
    extra = dict(custom_data or {})
    log_t0_ns = 0
    if recorded_utc is not None:
        when = recorded_utc if not isinstance(recorded_utc, str) else parse_utc(recorded_utc)
        log_t0_ns = int(round(when.timestamp() * 1000.0)) * 1_000_000      # to the millisecond, as utc_iso
        extra[RECORDED_UTC_KEY] = utc_iso(log_t0_ns)
    with Rosbag2Writer(Path(folder), compression=None) as bag:
        if extra:
            bag.set_custom_data(extra)
        for n in names:
            bag.add_topic(accel_topic(n), IMU_TYPE)
            if with_positions:
                bag.add_topic(displacement_topic(n), POINT_TYPE)
        for k in range(0, rec.t_s.size, max(1, int(every))):
            sec, nsec, ns = split_ns(float(rec.t_s[k]))
            msgs = []
            for n, c in zip(names, cols):
                msgs.append((accel_topic(n), encode_imu_z(sec, nsec, f"bridge/{n}", float(rec.acc_mps2[k, c]))))
                if with_positions:
                    msgs.append((displacement_topic(n), encode_point_stamped(sec, nsec, "bridge",
                                                                             float(rec.station_x_m[c]), 0.0, 0.0)))
            bag.write_serialized_many(msgs, log_t0_ns + ns)
    return Path(folder)
