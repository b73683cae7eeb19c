"""The ``vehicle`` section of a scenario file: checks and defaults.

Three kinds of moving subsystem:
- ``train``: identical 10-DOF half-cars (paper 2.1), run independently (no coupler forces),
  Hertz wheel-rail contact (paper 2.5);
- ``sprung_mass``: one mass on a linear spring whose lower end follows the rail (the moving
  sprung mass benchmark of paper 3.2; the spring is the contact element);
- ``moving_force``: constant vertical forces (no dynamics), for the closed-form check of the
  bridge model;
- ``hslm``: one of the EN 1991-2 HSLM-A trains (hslm.py) with its axle geometry, as moving
  forces of P / 2 per rail (``model: moving_forces``, the default), or as the 10-DOF railcars of
  ``train`` placed on the same bogies (``model: railcar``; hslm_railcars.py).
x = 0 is the start of the bridge; the vehicle moves towards +x from its speed at t = 0 with a
constant acceleration (``acceleration_mps2``, default 0: constant speed; longitudinal_motion.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ttbi_common.scenario import ScenarioError, check_keys, get_choice, get_int, get_number, get_section

from .hslm_railcars import parse_hslm
from .railcar import RailcarParameters

VEHICLE_TYPES = ("train", "sprung_mass", "moving_force", "hslm")

SPEED_RANGE_KMH = (1.0, 600.0)
"""Speeds accepted (km/h): walking pace to beyond the fastest trains."""
ACCELERATION_RANGE_MPS2 = (-3.0, 3.0)
"""Longitudinal accelerations accepted (m/s^2; negative: braking): a bound of this project, above the
service braking and traction of main-line trains (about 1 m/s^2). The speed must also stay at or
above the lowest speed accepted over the whole run (ttbi_contact.runner.scenario_bounds)."""
WHEEL_RADIUS_RANGE_M = (0.1, 1.5)
"""Wheel radii accepted (m): the Hertz coefficient's fit and every railway wheel lie inside."""
MAX_CARS = 20
"""Most cars in a train (a 500 m train of 25 m cars). The track model does not grow with the
train (ttbi_bridge.track_foundation carries the wheels beyond it); what a long train costs is
its wheels' share of every step and their histories, bounded in ttbi_contact.runner.scenario_bounds."""
CAR_LENGTH_RANGE_M = (0.5, 50.0)
"""Bogie centre distance, wheelbase and gap between cars accepted (m)."""

_CAR_KEYS = {
    "car_body_mass_kg": "car_body_mass_kg",
    "car_body_pitch_inertia_kgm2": "car_body_pitch_inertia_kgm2",
    "bogie_mass_kg": "bogie_mass_kg",
    "bogie_pitch_inertia_kgm2": "bogie_pitch_inertia_kgm2",
    "wheelset_mass_kg": "wheelset_mass_kg",
    "primary_stiffness_N_per_m": "primary_stiffness_N_per_m",
    "primary_damping_Ns_per_m": "primary_damping_Ns_per_m",
    "secondary_stiffness_N_per_m": "secondary_stiffness_N_per_m",
    "secondary_damping_Ns_per_m": "secondary_damping_Ns_per_m",
    "bogie_centre_distance_m": None,
    "wheelbase_m": None,
}


@dataclass(frozen=True)
class VehicleParameters:
    type: str
    speed_mps: float                      # at t = 0
    leading_wheel_start_m: float          # x of the leading wheel at t = 0
    wheel_radius_m: float | None          # None: point follower (no wheel geometry)
    # train
    car: RailcarParameters | None = None
    number_of_cars: int = 0
    gap_between_cars_m: float = 0.0      # last axle of a car to the first axle of the next
    # sprung mass
    mass_kg: float = 0.0
    stiffness_N_per_m: float = 0.0
    damping_Ns_per_m: float = 0.0
    # moving force
    force_N: float = 0.0
    # hslm (hslm_railcars.HslmVehicle: the train, its axles, forces and, for model railcar, cars)
    hslm: object = None
    # every type: the constant longitudinal acceleration (m/s^2, < 0 braking; longitudinal_motion.py)
    acceleration_mps2: float = 0.0

    def wheel_offsets_m(self) -> np.ndarray:
        """Every wheel's position relative to the leading wheel (m, <= 0)."""
        if self.type == "hslm":
            return -self.hslm.axle_positions_m
        if self.type != "train":
            return np.zeros(1)
        per_car = self.car.axle_offsets_m()
        pitch = -per_car[-1] + self.gap_between_cars_m
        return np.concatenate([per_car - k * pitch for k in range(self.number_of_cars)])


def _speed(sec: dict, path: str) -> float:
    if "speed_kmh" in sec and "speed_mps" in sec:
        raise ScenarioError(path + ".speed_kmh", sec["speed_kmh"], "give either speed_kmh or speed_mps, not both")
    lo, hi = SPEED_RANGE_KMH
    if "speed_kmh" in sec:
        return get_number(sec, "speed_kmh", path, positive=True, minimum=lo, maximum=hi) / 3.6
    return get_number(sec, "speed_mps", path, positive=True, minimum=round(lo / 3.6, 4),
                      maximum=round(hi / 3.6, 4))


def parse_vehicle(scenario: dict) -> VehicleParameters:
    """Validate the ``vehicle`` section: the vehicle of its type, and the acceleration common to
    every type (within ACCELERATION_RANGE_MPS2; whether the speed stays positive over the run is
    checked with the run, ttbi_contact.runner.scenario_bounds.check_vehicle_motion)."""
    params = _parse_vehicle_of_type(scenario)
    lo, hi = ACCELERATION_RANGE_MPS2
    acceleration = get_number(get_section(scenario, "vehicle"), "acceleration_mps2", "vehicle", 0.0,
                              minimum=lo, maximum=hi)
    return dataclasses.replace(params, acceleration_mps2=acceleration) if acceleration != 0.0 else params


def _parse_vehicle_of_type(scenario: dict) -> VehicleParameters:
    """The ``vehicle`` section's keys of its type (the acceleration aside)."""
    sec = get_section(scenario, "vehicle")
    p = "vehicle"
    vtype = get_choice(sec, "type", p, VEHICLE_TYPES)
    common = ["type", "speed_kmh", "speed_mps", "acceleration_mps2", "leading_wheel_start_m", "source"]
    if vtype == "train":
        check_keys(sec, p, common + ["wheel_radius_m", "number_of_cars", "gap_between_cars_m", "car"],
                   required=["car"])
        car = get_section(sec, "car", p)
        cp = p + ".car"
        check_keys(car, cp, list(_CAR_KEYS) + ["source"], required=list(_CAR_KEYS))
        values = {key: get_number(car, key, cp, positive=True) for key in _CAR_KEYS
                  if _CAR_KEYS[key] is not None and not key.endswith("damping_Ns_per_m")}
        for key in ("primary_damping_Ns_per_m", "secondary_damping_Ns_per_m"):
            values[key] = get_number(car, key, cp, non_negative=True)
        lo, hi = CAR_LENGTH_RANGE_M
        lc2 = get_number(car, "bogie_centre_distance_m", cp, positive=True, minimum=lo, maximum=hi)
        lt2 = get_number(car, "wheelbase_m", cp, positive=True, minimum=lo, maximum=hi)
        if lt2 >= lc2:
            raise ScenarioError(cp + ".wheelbase_m", lt2,
                                f"must be smaller than bogie_centre_distance_m ({lc2} m)")
        params = RailcarParameters(bogie_centre_half_distance_m=lc2 / 2.0, wheelbase_half_m=lt2 / 2.0, **values)
        return VehicleParameters(
            type=vtype, speed_mps=_speed(sec, p),
            leading_wheel_start_m=get_number(sec, "leading_wheel_start_m", p, -2.0),
            wheel_radius_m=get_number(sec, "wheel_radius_m", p, 0.45, positive=True,
                                      minimum=WHEEL_RADIUS_RANGE_M[0], maximum=WHEEL_RADIUS_RANGE_M[1]),
            car=params,
            number_of_cars=get_int(sec, "number_of_cars", p, 3, minimum=1, maximum=MAX_CARS),
            gap_between_cars_m=get_number(sec, "gap_between_cars_m", p, 5.0, positive=True,
                                          minimum=CAR_LENGTH_RANGE_M[0], maximum=CAR_LENGTH_RANGE_M[1]),
        )
    if vtype == "sprung_mass":
        check_keys(sec, p, common + ["mass_kg", "stiffness_N_per_m", "damping_Ns_per_m"],
                   required=["mass_kg", "stiffness_N_per_m"])
        return VehicleParameters(
            type=vtype, speed_mps=_speed(sec, p),
            leading_wheel_start_m=get_number(sec, "leading_wheel_start_m", p, 0.0),
            wheel_radius_m=None,
            mass_kg=get_number(sec, "mass_kg", p, positive=True),
            stiffness_N_per_m=get_number(sec, "stiffness_N_per_m", p, positive=True),
            damping_Ns_per_m=get_number(sec, "damping_Ns_per_m", p, 0.0, non_negative=True),
        )
    if vtype == "hslm":
        hslm = parse_hslm(sec, p, common)
        return VehicleParameters(
            type=vtype, speed_mps=_speed(sec, p),
            leading_wheel_start_m=get_number(sec, "leading_wheel_start_m", p, -2.0),
            wheel_radius_m=hslm.wheel_radius_m, car=hslm.cars[0] if hslm.cars else None,
            number_of_cars=len(hslm.cars), hslm=hslm)
    check_keys(sec, p, common + ["force_N"], required=["force_N"])
    return VehicleParameters(
        type=vtype, speed_mps=_speed(sec, p),
        leading_wheel_start_m=get_number(sec, "leading_wheel_start_m", p, 0.0),
        wheel_radius_m=None,
        force_N=get_number(sec, "force_N", p, positive=True),
    )

