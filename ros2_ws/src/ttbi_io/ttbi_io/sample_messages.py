"""CDR bytes of the twin's sensor and result messages (no ROS import).

The in-process runner writes these bytes into its bag and the live nodes publish the very same
bytes (rclpy publishes serialized messages as they are), so a bag of a live run and a bag of
an in-process run of one scenario hold identical messages. Units: s, m, m/s^2, N.
"""

from __future__ import annotations

import numpy as np

from . import cdr
from .cdr import split_ns
from .constants import (CLOCK_TOPIC, INTERFACE_TOPIC, WHEEL_FORCE_TOPIC, accel_topic, body_accel_topic,
                        displacement_topic)


def clock_message(t_s: float):
    """(topic, bytes) of /clock at simulation time t."""
    sec, nsec, _ = split_ns(t_s)
    return CLOCK_TOPIC, cdr.encode_clock(sec, nsec)


def bridge_sample_messages(t_s: float, station_names, station_x_m, acc_mps2, disp_m,
                           deck_x_m=None, deck_forces_N=None):
    """(topic, bytes) of every bridge sensor at one sample: deck accelerometers (Imu), deck
    displacement (PointStamped), and, on a ballasted track, the ballast-deck interface force."""
    sec, nsec, _ = split_ns(t_s)
    out = []
    for name, x, a, d in zip(station_names, station_x_m, acc_mps2, disp_m):
        out.append((accel_topic(name), cdr.encode_imu_z(sec, nsec, f"bridge/{name}", float(a))))
        out.append((displacement_topic(name), cdr.encode_point_stamped(sec, nsec, "bridge", float(x), 0.0,
                                                                        float(d))))
    if deck_x_m is not None and len(deck_x_m):
        forces = np.asarray(deck_forces_N, dtype=float)
        out.append((INTERFACE_TOPIC, cdr.encode_interface_force(sec, nsec, "bridge", float(forces.sum()),
                                                                deck_x_m, forces)))
    return out


def vehicle_sample_messages(t_s: float, car_ids, body_acc_mps2):
    """(topic, bytes) of every car body accelerometer at one sample."""
    sec, nsec, _ = split_ns(t_s)
    return [(body_accel_topic(c), cdr.encode_imu_z(sec, nsec, f"{c}/body", float(a)))
            for c, a in zip(car_ids, body_acc_mps2)]


def wheel_force_message(t_s: float, wheel_ids, wheel_x_m, state):
    """(topic, bytes) of the wheel-rail forces of all wheels at one committed step.

    ``state`` is a ttbi_contact ContactState (any object with wheel_force_N, point_x_m,
    point_force_N and point_wheel); the points that carry force are listed under their wheel.
    """
    sec, nsec, _ = split_ns(t_s)
    n = len(wheel_ids)
    # A dozen wheels with one or two points each: plain lists are faster than numpy slices here.
    point_x = [[] for _ in range(n)]
    point_f = [[] for _ in range(n)]
    for w, x, f in zip(state.point_wheel.tolist(), state.point_x_m.tolist(), state.point_force_N.tolist()):
        if f > 0.0:
            point_x[w].append(x)
            point_f[w].append(f)
    counts = [len(points) for points in point_x]
    return WHEEL_FORCE_TOPIC, cdr.encode_wheel_rail_forces(
        sec, nsec, "track", wheel_ids, wheel_x_m, state.wheel_force_N, counts, point_x, point_f,
        [c > 0 for c in counts])
