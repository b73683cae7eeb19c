"""The vehicle's motion along the track: uniformly accelerated, x(t) = x0 + v0 t + a t^2 / 2.

A scenario gives the speed at t = 0, v0 (m/s: ``vehicle.speed_kmh`` or ``speed_mps``), and a
constant longitudinal acceleration a (m/s^2: ``vehicle.acceleration_mps2``, default 0; negative
when braking). Every wheel moves with the vehicle: wheel i is at x_i(t) = x_i0 + v0 t + a t^2 / 2
(m), at the speed v(t) = v0 + a t (m/s), the kinematics of uniformly accelerated motion. The
scenario checks (ttbi_contact.runner.scenario_bounds.check_vehicle_motion) keep v(t) at or above
the lowest speed accepted over the whole run, so that every wheel's position grows with t.

Only the wheels' positions follow the acceleration: the vertical dynamics of the cars are the
same as at constant speed (docs/model.md: the longitudinal inertia of braking, the load it moves
from one bogie to the other, is not modelled).

With a = 0 each function gives, bit for bit, what constant-speed motion gave before the
acceleration existed: v0 t + 0.0 is v0 t, and the time to cover a distance is d / v0.
"""

from __future__ import annotations

import math


def travel_m(speed_mps, acceleration_mps2, t_s):
    """Distance travelled from t = 0 to t_s (m): v0 t + a t^2 / 2 (t_s a float or an array, s)."""
    return speed_mps * t_s + 0.5 * acceleration_mps2 * t_s * t_s


def speed_at_mps(speed_mps: float, acceleration_mps2: float, t_s):
    """The speed at t_s (m/s): v0 + a t."""
    return speed_mps + acceleration_mps2 * t_s


def step_travel_m(speed_mps: float, acceleration_mps2: float, t_s: float, dt_s: float) -> float:
    """Distance travelled from t_s to t_s + dt_s (m): the speed at the middle of the step times
    its length, (v0 + a (t + dt/2)) dt, which is x(t + dt) - x(t) of uniformly accelerated motion
    exactly (and v0 dt with a = 0)."""
    return (speed_mps + acceleration_mps2 * (t_s + 0.5 * dt_s)) * dt_s


def travel_time_s(speed_mps: float, acceleration_mps2: float, distance_m: float) -> float:
    """The first time t >= 0 (s) at which the vehicle has travelled ``distance_m`` (m, >= 0), the
    positive root of v0 t + a t^2 / 2 = d; math.inf when a braking vehicle stops before it
    (v0^2 + 2 a d < 0). The root is taken as 2 d / (v0 + sqrt(v0^2 + 2 a d)), which loses no
    digits when a is small; d / v0 with a = 0."""
    if acceleration_mps2 == 0.0:
        return distance_m / speed_mps
    discriminant = speed_mps * speed_mps + 2.0 * acceleration_mps2 * distance_m
    if discriminant < 0.0:
        return math.inf
    return 2.0 * distance_m / (speed_mps + math.sqrt(discriminant))
