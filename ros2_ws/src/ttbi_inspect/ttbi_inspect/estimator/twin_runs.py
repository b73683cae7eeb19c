"""Twin runs of the finder: scenario variants and in-process runs of the twin's deck accelerations.

The variants start from a base scenario (default: the calibrated bridge of the RSSI bridge
paper, ``paper_calibrated_140kmh_rssi_quarter``) and change only what an inspection case
needs: number of cars, speed, the RSSI, the long-wave random profile, the sensor stations and
sample rate; the approach and exit tracks are cut to what the run needs (the simulator's own
TRACK_MARGIN_M beyond the wheels), which keeps the runs short.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ttbi_common.scenario import load_scenario_file
from ttbi_contact.runner.deck_accelerations import run_deck_accelerations
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_vehicle.longitudinal_motion import travel_m, travel_time_s
from ttbi_vehicle.vehicle_scenario import parse_vehicle

BASE_SCENARIO = "paper_calibrated_140kmh_rssi_quarter"
TRACK_MARGIN_M = 6.0
"""Modelled track kept beyond the wheels (m) when the tracks are cut to the train. The simulator
lets wheels run beyond the modelled track (on the foundation, ttbi_bridge.track_foundation); the
finder keeps every wheel on it, as its response tables and calibration were computed."""


COARSE_STEP_S = 5.0e-4
"""The twin's coarse step (s) in the finder's runs: a sample rate the twin can record is a whole number of them."""


@dataclass
class AccelRecord:
    """Deck accelerations of one pass: t (s, n), acc (m/s^2, n x stations), station names and x (m)."""
    t_s: np.ndarray
    acc_mps2: np.ndarray
    stations: list
    station_x_m: np.ndarray


def base_scenario(name_or_path: str | None = None) -> dict:
    """A scenario file's content (a YAML file or a bundled name; default BASE_SCENARIO)."""
    return load_scenario_file(resolve_scenario(name_or_path or BASE_SCENARIO))


def variant(base: dict, *, cars: int | None = None, speed_kmh: float | None = None, rssi=None,
            random_profile: dict | None = None, stations=None, sample_rate_Hz: float | None = None,
            start_m: float | None = None, duration_s: float | None = None,
            acceleration_mps2: float | None = None) -> dict:
    """A copy of ``base`` with the given changes. ``rssi``: None keeps the base's RSSI, [] makes the
    rail smooth, a list of {position_m, length_m, amplitude_m} sets them (amplitude < 0: cavity).
    ``random_profile``: the ``irregularities.random`` mapping (psd, seed, ...) or None for none.
    ``stations``: list of {name, position_m}. ``start_m``: the leading wheel's position at t = 0
    (m, <= 0); ``duration_s``: the run's length (s; default: until the last wheel is the run's end
    gap past the bridge); ``acceleration_mps2``: the train's constant speed change (m/s^2)."""
    s = copy.deepcopy(base)
    veh = s["vehicle"]
    if cars is not None:
        veh["number_of_cars"] = int(cars)
    if speed_kmh is not None:
        veh["speed_kmh"] = float(speed_kmh)
    if start_m is not None:
        veh["leading_wheel_start_m"] = float(start_m)
    if acceleration_mps2 is not None:
        if acceleration_mps2 == 0.0:
            veh.pop("acceleration_mps2", None)
        else:
            veh["acceleration_mps2"] = float(acceleration_mps2)
    if duration_s is not None:
        s.setdefault("run", {})["duration_s"] = float(duration_s)
    irr = dict(s.get("irregularities") or {})
    if rssi is not None:
        irr["rssi"] = [dict(r) for r in rssi]
    irr.pop("random", None)
    if random_profile is not None:
        irr["random"] = dict(random_profile)
    s["irregularities"] = {k: v for k, v in irr.items() if v}
    sensors = dict(s.get("sensors") or {})
    if stations is not None:
        sensors["stations"] = [dict(st) for st in stations]
    if sample_rate_Hz is not None:
        sensors["sample_rate_Hz"] = float(sample_rate_Hz)
    s["sensors"] = sensors
    _cut_tracks(s)
    return s


def _cut_tracks(s: dict) -> None:
    """Approach and exit tracks just long enough for the train: the last wheel TRACK_MARGIN_M inside
    the approach at the start, the leading wheel TRACK_MARGIN_M inside the exit at the end (the
    run's end gap, or its duration, included)."""
    if s.get("track", {}).get("model") != "ballasted":
        return
    vehicle = parse_vehicle(s)
    x0 = float(vehicle.leading_wheel_start_m)
    length = -float(vehicle.wheel_offsets_m()[-1])
    run = s.setdefault("run", {})
    end_gap = float(run.get("end_gap_m", 2.0))
    s["track"]["approach_length_m"] = math.ceil(length - x0 + TRACK_MARGIN_M)
    if run.get("duration_s") is not None:
        x_end = x0 + travel_m(vehicle.speed_mps, vehicle.acceleration_mps2, float(run["duration_s"]))
        bridge_m = float(s["bridge"]["length_m"])
        s["track"]["exit_length_m"] = max(math.ceil(x_end - bridge_m + TRACK_MARGIN_M), math.ceil(TRACK_MARGIN_M))
    else:
        s["track"]["exit_length_m"] = math.ceil(end_gap + length + TRACK_MARGIN_M + max(x0, 0.0))
    run["end_gap_m"] = end_gap


def run_accel(scenario: dict) -> AccelRecord:
    """Run the scenario in this process (no bag) and return its noise-free deck accelerations
    (ttbi_contact.runner.deck_accelerations: the in-process runner's, in one compiled loop)."""
    sim = build_simulation(scenario)
    t_s, acc = run_deck_accelerations(sim)
    tb = sim.track_bridge
    return AccelRecord(t_s, acc, list(tb.station_names), np.asarray(tb.station_x, dtype=float))


def axle_layout(scenario: dict) -> tuple[float, np.ndarray]:
    """(speed m/s, axle positions at t = 0 in m) of a scenario's train."""
    p = parse_vehicle(scenario)
    return float(p.speed_mps), float(p.leading_wheel_start_m) + np.asarray(p.wheel_offsets_m(), dtype=float)


def duration_to_cover(base: dict, train, t_end_s: float) -> float | None:
    """The run length (s) a twin run of ``base``'s train with ``train``'s speed, speed change and
    start needs to reach t_end_s, or None where the run's own end (the last wheel its end gap past
    the bridge) comes no earlier."""
    bridge_m = float(base["bridge"]["length_m"])
    end_gap = float((base.get("run") or {}).get("end_gap_m", 2.0))
    natural = travel_time_s(train.speed_mps, train.acceleration_mps2, bridge_m + end_gap - float(train.axle_x0_m[-1]))
    return None if natural >= t_end_s - 1e-9 else float(t_end_s)


def twin_rate_hz(fs_hz: float) -> float:
    """A sample rate the twin can record (its period a whole number of coarse steps) for a
    measured rate fs: fs itself if it is one, else 2 kHz (interpolated to the measured times)."""
    ratio = (1.0 / fs_hz) / COARSE_STEP_S
    return fs_hz if abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1 else 1.0 / COARSE_STEP_S
