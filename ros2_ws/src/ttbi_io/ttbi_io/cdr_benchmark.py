"""Micro-benchmark of the hand-written CDR encoders (ttbi_io.cdr) against mcap_ros2's dynamic
encoder and against what Rosbag2Writer.write spends (dict check and conversion + dynamic encoder).

    python -m ttbi_io.cdr_benchmark
"""

from __future__ import annotations

import numpy as np

from .cdr import (encode_clock, encode_imu_z, encode_interface_force, encode_point_stamped,
                  encode_wheel_rail_forces)
from .constants import CLOCK_TYPE, IMU_TYPE, INTERFACE_FORCE_TYPE, POINT_TYPE, WHEEL_FORCES_TYPE


def main() -> None:
    import timeit

    from mcap_ros2._dynamic import serialize_dynamic

    from .bag import _check_message, _parse_schema_fields, find_message_definition

    def dyn(msg_type: str):
        return serialize_dynamic(msg_type, find_message_definition(msg_type))[msg_type]

    rng = np.random.default_rng(1)
    wheel_ids = [f"car{c}/bogie{b}/axle{a}" for c in range(3) for b in range(2) for a in range(2)]
    n_w = len(wheel_ids)
    cpos = [rng.normal(size=k) for k in rng.integers(0, 4, n_w)]
    cfrc = [rng.normal(size=p.size) * 1e4 for p in cpos]
    xw = rng.normal(size=n_w)
    fw = rng.normal(size=n_w)
    counts = [int(p.size) for p in cpos]
    touch = [c > 0 for c in counts]
    links = rng.normal(size=200)
    lforces = rng.normal(size=200)
    stamp = {"sec": 12, "nanosec": 345_000_000}
    not_provided = [-1.0] + [0.0] * 8

    cases = [
        ("Clock", CLOCK_TYPE,
         lambda: encode_clock(12, 345_000_000), {"clock": stamp}),
        ("Imu (z only)", IMU_TYPE,
         lambda: encode_imu_z(12, 345_000_000, "bridge/midspan", 0.123),
         {"header": {"stamp": stamp, "frame_id": "bridge/midspan"},
          "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
          "orientation_covariance": not_provided, "angular_velocity_covariance": not_provided,
          "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 0.123},
          "linear_acceleration_covariance": [0.0] * 9}),
        ("PointStamped", POINT_TYPE,
         lambda: encode_point_stamped(12, 345_000_000, "bridge", 12.5, 0.0, -1e-3),
         {"header": {"stamp": stamp, "frame_id": "bridge"},
          "point": {"x": 12.5, "y": 0.0, "z": -1e-3}}),
        ("InterfaceForce (200 links)", INTERFACE_FORCE_TYPE,
         lambda: encode_interface_force(12, 345_000_000, "bridge", 1e6, links, lforces),
         {"header": {"stamp": stamp, "frame_id": "bridge"}, "total_force_n": 1e6,
          "positions_m": links.tolist(), "forces_n": lforces.tolist()}),
        (f"WheelRailForces ({n_w} wheels)", WHEEL_FORCES_TYPE,
         lambda: encode_wheel_rail_forces(12, 345_000_000, "track", wheel_ids, xw, fw, counts,
                                          cpos, cfrc, touch),
         {"header": {"stamp": stamp, "frame_id": "track"},
          "wheels": [{"wheel_id": w, "position_m": float(xw[i]), "force_n": float(fw[i]),
                      "contact_points": counts[i], "contact_positions_m": cpos[i].tolist(),
                      "contact_forces_n": cfrc[i].tolist(), "in_contact": touch[i]}
                     for i, w in enumerate(wheel_ids)]}),
    ]
    print(f"{'message':28s} {'fast µs':>8s} {'dynamic µs':>11s} {'speed-up':>9s}"
          f" {'write() µs':>11s} {'speed-up':>9s}")
    for name, msg_type, fast, msg in cases:
        enc = dyn(msg_type)
        short = "/".join(msg_type.split("/msg/"))
        tables = _parse_schema_fields(msg_type, find_message_definition(msg_type))
        assert fast() == enc(msg), name

        def write_path(msg=msg, enc=enc, short=short, tables=tables):
            return enc(_check_message(msg, short, tables, "bench"))

        n_fast, n_dyn = 20_000, 1_000
        t_fast = min(timeit.repeat(fast, number=n_fast, repeat=5)) / n_fast * 1e6
        t_dyn = min(timeit.repeat(lambda: enc(msg), number=n_dyn, repeat=5)) / n_dyn * 1e6
        t_write = min(timeit.repeat(write_path, number=n_dyn, repeat=5)) / n_dyn * 1e6
        print(f"{name:28s} {t_fast:8.2f} {t_dyn:11.2f} {t_dyn / t_fast:8.0f}x"
              f" {t_write:11.2f} {t_write / t_fast:8.0f}x")
    print("dynamic: mcap_ros2 serialize_dynamic on a ready dict; write(): what "
          "Rosbag2Writer.write spends (dict check/conversion + dynamic encoder), "
          "not counting building the dict")


if __name__ == "__main__":  # pragma: no cover
    main()
