"""Build a whole TTBI simulation from a scenario: validation first, then the three models.

Every section is validated (by the package that owns it) before anything is computed, and
the cross-checks that need more than one section are made here: the train must start off the
bridge, RSSI must lie on the modelled track between its handover zones, step sizes must fit the
sensors' sample period. The train need not fit on the modelled track: its wheels beyond it ride
on the track's static flexibility (ttbi_bridge.track_foundation), so a train of any length runs
on a track model whose size the bridge sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from ttbi_bridge.rail_interface import HANDOVER_LENGTH_M
from ttbi_bridge.track_bridge_model import TrackBridgeModel
from ttbi_bridge.track_bridge_scenario import parse_bridge, parse_sensors, parse_track
from ttbi_common.scenario import ScenarioError, check_keys, get_number, get_section, load_scenario_file
from ttbi_vehicle.longitudinal_motion import travel_m
from ttbi_vehicle.vehicle_model import VehicleModel
from ttbi_vehicle.vehicle_scenario import parse_vehicle

from ..mechanics.contact_model import WheelRailContact, build_contact, parse_contact, wide_zone_half_width_m
from ..mechanics.irregularity import rail_profile_from_scenario
from ..solver.schedule import StepSchedule, step_schedule
from ..solver.step_adequacy import check_contact_steps
from ..solver.stm import SolverParameters, StaggeredTimeMarching, parse_solver
from .scenario_bounds import (check_model_size, check_run_size, check_text_fields, check_vehicle_motion,
                              check_zone_size, passing_time_s)

TOP_LEVEL_KEYS = ("name", "description", "vehicle", "track", "bridge", "sensors", "irregularities", "contact",
                  "solver", "run")
DEFAULT_SCENARIO = "paper_base_140kmh_rssi_quarter.yaml"


def bundled_scenarios() -> dict:
    """Name -> path of the scenario files shipped with ttbi_contact."""
    folder = resources.files("ttbi_contact") / "scenarios"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".yaml")}


def default_scenario_path() -> Path:
    return Path(str(resources.files("ttbi_contact") / "scenarios" / DEFAULT_SCENARIO))


def resolve_scenario(name_or_path: str | None) -> Path:
    """A scenario file path from a path or the name of a bundled scenario (None: default)."""
    if name_or_path is None:
        return default_scenario_path()
    try:
        path = Path(name_or_path)
        if path.is_file():
            return path
    except (OSError, ValueError, TypeError):    # a name too long, or not a path at all
        pass
    bundled = bundled_scenarios()
    if isinstance(name_or_path, str) and name_or_path in bundled:
        return bundled[name_or_path]
    raise ScenarioError("scenario", name_or_path,
                        f"expected a YAML file or one of the bundled scenarios {sorted(bundled)}")


@dataclass(frozen=True)
class RunParameters:
    end_gap_m: float
    duration_s: float


@dataclass
class Simulation:
    scenario: dict
    vehicle: VehicleModel
    track_bridge: TrackBridgeModel
    contact: WheelRailContact
    profile: object
    solver: SolverParameters
    run: RunParameters
    stm: StaggeredTimeMarching

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.track_bridge.sensors.sample_rate_Hz

    def marching(self, step_path: str | None = None, schedule: StepSchedule | None = None,
                 vehicle=None, track_bridge=None) -> StaggeredTimeMarching:
        """A new STM solver of this run: on other subsystems (the twin's service proxies; default
        this simulation's), with a step path given explicitly (step_paths.STEP_*; default: the one
        the subsystems' Protocols allow, step_paths.choose_step_path) and another schedule (kernel
        warm-ups; default the run's). Nothing is replaced here: the caller keeps what it needs."""
        return StaggeredTimeMarching(self.vehicle if vehicle is None else vehicle,
                                     self.track_bridge if track_bridge is None else track_bridge,
                                     self.contact, self.profile, self.solver,
                                     self.stm.schedule if schedule is None else schedule, step_path)


def build_simulation(scenario: dict, step_path: str | None = None) -> Simulation:
    """Validate every section, cross-check them, and build the models and the STM solver with
    its step schedule (no time stepping). ``step_path``: as for :meth:`Simulation.marching`."""
    vehicle_p, track_p, bridge_p, sensors_p, solver, run, profile, vehicle, contact = _checked_parts(scenario)
    track_bridge = TrackBridgeModel(track_p, bridge_p, sensors_p, solver.newmark_beta, solver.newmark_gamma)
    schedule = step_schedule(vehicle, contact, solver, run.duration_s, 1.0 / sensors_p.sample_rate_Hz)
    stm = StaggeredTimeMarching(vehicle, track_bridge, contact, profile, solver, schedule, step_path)
    return Simulation(scenario, vehicle, track_bridge, contact, profile, solver, run, stm)


def check_scenario(scenario: dict) -> None:
    """Every check of :func:`build_simulation` (ScenarioError on the first refusal), without
    assembling the track-bridge model, which no check needs: a sweep runs this over all its
    cases before computing any (about 0.3 s per case saved). What the models could not build
    or the run could not finish is refused here too (scenario_bounds.py), so that a scenario
    this accepts is built by build_simulation."""
    _checked_parts(scenario)


def _checked_parts(scenario: dict) -> tuple:
    """The validated sections, run parameters, rail profile, vehicle and contact models."""
    if not isinstance(scenario, dict):
        raise ScenarioError("scenario", type(scenario).__name__, "expected a mapping at the top level")
    check_keys(scenario, "scenario", TOP_LEVEL_KEYS, required=["vehicle", "bridge"])
    check_text_fields(scenario)
    vehicle_p = parse_vehicle(scenario)
    track_p = parse_track(scenario)
    bridge_p = parse_bridge(scenario)
    sensors_p = parse_sensors(scenario, bridge_p)
    solver = parse_solver(scenario)
    check_model_size(track_p, bridge_p, sensors_p, solver)
    L = bridge_p.length_m

    offsets = vehicle_p.wheel_offsets_m()
    x0 = vehicle_p.leading_wheel_start_m
    if x0 > 1e-9:
        raise ScenarioError("vehicle.leading_wheel_start_m", x0,
                            "must be <= 0: the vehicle starts off the bridge (x = 0 is the bridge start)")
    run_sec = get_section(scenario, "run", required=False)
    check_keys(run_sec, "run", ["end_gap_m", "duration_s"])
    end_gap = get_number(run_sec, "end_gap_m", "run", 2.0 if vehicle_p.car is not None else 0.0,
                         non_negative=True)
    # The default run lasts until the last wheel is end_gap past the bridge, as the vehicle moves
    # (with its acceleration); its speed stays within the speed range over the run either way.
    if "duration_s" in run_sec:
        duration = get_number(run_sec, "duration_s", "run", positive=True)
        check_vehicle_motion(vehicle_p, duration)
    else:
        duration = get_number(run_sec, "duration_s", "run", passing_time_s(vehicle_p, L + end_gap - (x0 + offsets[-1])),
                              positive=True)

    # Step sizes must put a sample instant on every coarse-step boundary that needs one.
    period = 1.0 / sensors_p.sample_rate_Hz
    ratio = period / solver.coarse_step_s
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ScenarioError("solver.coarse_step_s", solver.coarse_step_s,
                            f"must divide the sensor sample period 1/sensors.sample_rate_Hz = {period} s "
                            "into a whole number of steps")

    if track_p.model == "ballasted":
        # The rail profile runs wherever a wheel goes, on the modelled track or beyond it.
        modelled = (-track_p.approach_length_m, L + track_p.exit_length_m)
        first_wheel_end = x0 + travel_m(vehicle_p.speed_mps, vehicle_p.acceleration_mps2, duration)
        last_wheel_start = x0 + offsets[-1]
        rail_start, rail_end = min(modelled[0], last_wheel_start), max(modelled[1], first_wheel_end)
        fully = (modelled[0] + HANDOVER_LENGTH_M, modelled[1] - HANDOVER_LENGTH_M)
    else:
        rail_start, rail_end = 0.0, L
        fully = (rail_start, rail_end)

    irregularities = scenario.get("irregularities")
    profile = rail_profile_from_scenario({} if irregularities is None else irregularities, rail_start, rail_end)
    for i, r in enumerate(profile.rssi):
        if r.start_m < fully[0] or r.end_m > fully[1]:
            raise ScenarioError(f"irregularities.rssi[{i}].position_m", r.position_m,
                                f"the defect [{r.start_m:g}, {r.end_m:g}] m must lie on the modelled track between "
                                f"its handover zones, [{fully[0]:g}, {fully[1]:g}] m (track.approach_length_m and "
                                "exit_length_m make it longer)")
    rssi = list(profile.rssi)
    spacing = parse_contact(scenario).detection_spacing_m
    check_zone_size(vehicle_p.wheel_radius_m, rssi, spacing)
    check_run_size(vehicle_p, solver, duration, rssi, wide_zone_half_width_m(vehicle_p.wheel_radius_m, rssi))
    vehicle = VehicleModel(vehicle_p, solver.newmark_beta, solver.newmark_gamma)
    contact = build_contact(scenario, vehicle, rssi)
    check_contact_steps(vehicle, contact, solver, bool(rssi))
    if rssi and contact.radius_m is not None:
        start = vehicle.wheel_positions_m(0.0)
        if np.any(contact.near_rssi(start)):
            raise ScenarioError("irregularities.rssi", [r.position_m for r in rssi],
                                "no wheel may stand on an RSSI at t = 0 (move the RSSI or "
                                "vehicle.leading_wheel_start_m)")
    return (vehicle_p, track_p, bridge_p, sensors_p, solver, RunParameters(end_gap, duration), profile, vehicle,
            contact)


def load_simulation(name_or_path: str | None, step_path: str | None = None) -> Simulation:
    """Read, validate and build a scenario given by path or bundled name (``step_path``: as for
    :meth:`Simulation.marching`)."""
    return build_simulation(load_scenario_file(resolve_scenario(name_or_path)), step_path)
