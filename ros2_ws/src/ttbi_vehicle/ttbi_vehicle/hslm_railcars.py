"""The ``vehicle`` section of ``type: hslm``: an EN 1991-2 HSLM-A train (hslm.py) as moving
forces, or as this project's 10-DOF railcars on the same bogies.

- ``model: moving_forces`` (default): one constant force of P / 2 (per rail) at every axle of
  the train, no vehicle dynamics. This is the load model of EN 1991-2 6.4.6.1.1: the dynamic
  analysis with HSLM is made with moving point forces; EN 1991-2 6.4.6.3.1(3) lets the
  vehicle-bridge interaction be accounted for by an additional damping (Figure 6.15) instead.
- ``model: railcar``: the railcar of ``type: train`` (railcar.py; the paper's section 2.1) on
  every pair of consecutive bogies of the train, front to back: the power cars exactly (bogie
  centres 14 m apart, 3 m axle spacing), the end and intermediate coaches as cars whose two
  bogies are two neighbouring bogies of the train (an articulated bogie belongs to one car
  only: the project's cars run independently, without couplers or shared bogies, paper 4.1).
  Every axle is where the table puts it; a train with an odd number of bogies (N + 7: A1, A3,
  A5, A8) cannot be paired so and is refused. The masses, inertias and suspension are the
  section's ``car``; each car body's mass is set so that every wheel carries P / 2
  (m_body = 4 (P / 2) / g - 2 m_bogie - 4 m_wheelset).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ttbi_common.constants import GRAVITY_MPS2
from ttbi_common.scenario import ScenarioError, check_keys, get_choice, get_number, get_section

from .hslm import HSLM_A, HslmTrain, hslm_axle_positions_m, hslm_bogies_m
from .railcar import RailcarParameters

HSLM_MODELS = ("moving_forces", "railcar")
RAILCAR_KEYS = ("car_body_pitch_inertia_kgm2", "bogie_mass_kg", "bogie_pitch_inertia_kgm2", "wheelset_mass_kg",
                "primary_stiffness_N_per_m", "primary_damping_Ns_per_m", "secondary_stiffness_N_per_m",
                "secondary_damping_Ns_per_m")
WHEEL_RADIUS_RANGE_M = (0.1, 1.5)


@dataclass(frozen=True)
class HslmVehicle:
    """An HSLM train as the vehicle models take it: its axles (m behind the leading one,
    ascending), the force of each on the rail (N, per rail), and for ``model: railcar`` the cars
    (railcar.RailcarParameters, front to back) and the wheel radius (m; None for moving forces)."""

    train: HslmTrain
    model: str
    axle_positions_m: np.ndarray
    axle_forces_N: np.ndarray
    cars: tuple = ()
    wheel_radius_m: float | None = None


def hslm_railcars(train: HslmTrain, car: dict, path: str) -> tuple:
    """The railcars of ``model: railcar`` (module doc): one per pair of consecutive bogies,
    ``car`` giving every mass, inertia and suspension value but the car body's mass."""
    bogies = hslm_bogies_m(train)
    if len(bogies) % 2:
        raise ScenarioError(path + ".model", "railcar",
                            f"HSLM-{train.name} has {len(bogies)} bogies (N + 7 = {train.intermediate_coaches} + 7), "
                            "an odd number, which the project's two-bogie cars cannot pair; take model: "
                            "moving_forces, or a train with an even number of bogies (A2, A4, A6, A7, A9, A10)")
    body_kg = 4.0 * train.force_per_rail_N / GRAVITY_MPS2 - 2.0 * car["bogie_mass_kg"] - 4.0 * car["wheelset_mass_kg"]
    if body_kg <= 0.0:
        raise ScenarioError(path + ".car.bogie_mass_kg", car["bogie_mass_kg"],
                            f"the car body's mass 4 (P / 2) / g - 2 m_bogie - 4 m_wheelset must be > 0 for "
                            f"P = {train.axle_force_N / 1e3:g} kN (HSLM-{train.name}); got {body_kg:.6g} kg")
    cars = []
    for (front, front_spacing), (rear, rear_spacing) in zip(bogies[0::2], bogies[1::2]):
        if front_spacing != rear_spacing:          # never: a pair is a power car's or two coach bogies
            raise ValueError("the railcar takes one wheelbase for both of its bogies")
        cars.append(RailcarParameters(car_body_mass_kg=body_kg, bogie_centre_half_distance_m=0.5 * (rear - front),
                                      wheelbase_half_m=0.5 * front_spacing, **car))
    return tuple(cars)


def parse_hslm(sec: dict, path: str, common: list) -> HslmVehicle:
    """Validate the keys of ``vehicle`` for ``type: hslm`` beyond the common ones (speed and
    start are read by vehicle_scenario): ``hslm`` (A1 ... A10), ``model``, and for ``model:
    railcar`` the ``car`` section (RAILCAR_KEYS) and ``wheel_radius_m`` (0.45)."""
    model = get_choice(sec, "model", path, HSLM_MODELS, default="moving_forces")
    railcar_keys = ["car", "wheel_radius_m"] if model == "railcar" else []
    check_keys(sec, path, common + ["hslm", "model"] + railcar_keys, required=["hslm"] + railcar_keys[:1])
    name = get_choice(sec, "hslm", path, tuple(HSLM_A))
    train = HSLM_A[name]
    axles = hslm_axle_positions_m(train)
    forces = np.full(axles.size, train.force_per_rail_N)
    if model == "moving_forces":
        return HslmVehicle(train, model, axles, forces)
    car_sec = get_section(sec, "car", path)
    cp = path + ".car"
    check_keys(car_sec, cp, list(RAILCAR_KEYS) + ["source"], required=list(RAILCAR_KEYS))
    car = {key: get_number(car_sec, key, cp, non_negative=key.endswith("damping_Ns_per_m"),
                           positive=not key.endswith("damping_Ns_per_m")) for key in RAILCAR_KEYS}
    lo, hi = WHEEL_RADIUS_RANGE_M
    radius = get_number(sec, "wheel_radius_m", path, 0.45, positive=True, minimum=lo, maximum=hi)
    return HslmVehicle(train, model, axles, forces, hslm_railcars(train, car, path), radius)
