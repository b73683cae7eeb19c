"""Micro-benchmark of the hand-written CDR encoders (ttbi_io.cdr) against mcap_ros2's dynamic
encoder and against what Rosbag2Writer.write spends (dict check and conversion + dynamic encoder);
then the lockstep exchange's messages (ttbi_io.flat_cdr) against rclpy's serialize_message and
deserialize_message of the rosidl objects.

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
    lockstep_messages()


def lockstep_messages() -> None:
    """The step messages of one exchange of the default scenario (12 wheels, 48 interface DOFs):
    ttbi_io.flat_cdr's encode (of a FlatMessage holding numpy arrays) and decode (to numpy
    views), against the rosidl path of the executor transport: the rosidl object built from the
    same numpy arrays (ttbi_io.ros_support.float_array, index_array, as ttbi_twin.ros_proxies
    does) and serialize_message; deserialize_message and its arrays as numpy (ros_support.as_numpy).
    Best of 5 blocks of 5000 calls."""
    import timeit

    from rclpy.serialization import deserialize_message, serialize_message
    from ttbi_interfaces.srv import TrackBridgeStep, VehicleStep

    from .flat_cdr import CdrLayout
    from .ros_support import as_numpy, float_array, index_array

    rng = np.random.default_rng(2)
    dofs = np.arange(100, 148, dtype=np.uint32)
    cases = [
        ("TrackBridgeStep_Request", TrackBridgeStep.Request,
         dict(request_number=7, step=12, dt_s=5e-4, interface_dofs=dofs, interface_loads_n=rng.normal(size=48),
              commit_before=True, commit_interface_dofs=dofs, commit_interface_loads_n=rng.normal(size=48),
              commit_dt_s=5e-4)),
        ("TrackBridgeStep_Response", TrackBridgeStep.Response,
         dict(request_number=7, ok=True, interface_disp_m=rng.normal(size=48))),
        ("VehicleStep_Request", VehicleStep.Request,
         dict(request_number=7, step=12, dt_s=5e-4, wheel_forces_n=rng.normal(size=12), commit_before=True,
              commit_wheel_forces_n=rng.normal(size=12), commit_dt_s=5e-4)),
        ("VehicleStep_Response", VehicleStep.Response,
         dict(request_number=7, ok=True, wheel_disp_m=rng.normal(size=12))),
    ]
    print(f"\n{'step message':26s} {'flat_cdr encode / decode µs':>28s} "
          f"{'rosidl build+serialize / deserialize+numpy µs':>47s}")
    for name, msg_class, fields in cases:
        layout = CdrLayout(msg_class)
        flat = layout.new()
        flat.__dict__.update(fields)
        data = layout.encode(flat)
        arrays = [k for k, v in fields.items() if isinstance(v, np.ndarray)]

        def rosidl_encode():
            msg = msg_class()
            for key, value in fields.items():
                if isinstance(value, np.ndarray):
                    value = index_array(value) if value.dtype == np.uint32 else float_array(value)
                setattr(msg, key, value)
            return serialize_message(msg)

        def rosidl_decode():
            msg = deserialize_message(data, msg_class)
            return [as_numpy(getattr(msg, key)) for key in arrays]

        assert deserialize_message(data, msg_class) == deserialize_message(rosidl_encode(), msg_class), name
        n = 5000
        best = [min(timeit.repeat(f, number=n, repeat=5)) / n * 1e6
                for f in (lambda: layout.encode(flat), lambda: layout.decode(data), rosidl_encode, rosidl_decode)]
        print(f"{name:26s} {best[0]:13.2f} / {best[1]:6.2f}    {best[2]:27.2f} / {best[3]:6.2f}")


if __name__ == "__main__":  # pragma: no cover
    main()
