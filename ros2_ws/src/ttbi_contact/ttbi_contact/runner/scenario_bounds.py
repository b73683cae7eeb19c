"""Bounds on what a scenario may ask for, checked before any model is built.

Each section's parser checks its own values; these checks need more than one section and
refuse, with the field to change and the allowed range, a scenario that the models could not
build or that would not finish: a mesh too large for the dense bridge eigenproblem or the rail
flexibility table, a run of too many time steps, a detection zone of too many samples, a
vehicle whose acceleration would take its speed out of the speed range before the run ends. Every
bound is far above what the bundled scenarios and the paper's studies need (noted at each).
All of it is arithmetic on the parsed values: no array is sized by the scenario here.
"""

from __future__ import annotations

import math

from ttbi_common.scenario import ScenarioError
from ttbi_vehicle.longitudinal_motion import speed_at_mps, travel_time_s
from ttbi_vehicle.vehicle_scenario import SPEED_RANGE_KMH

from ..mechanics.contact_model import wide_zone_half_width_m

MAX_NAME_CHARS = 128
MAX_DESCRIPTION_CHARS = 4000
BRIDGE_LENGTH_RANGE_M = (1.0, 200.0)
"""Bridge lengths accepted (m); the paper's bridge is 16 m, the benchmarks' beam 25 m."""
SLEEPER_SPACING_RANGE_M = (0.2, 2.0)
"""Sleeper spacings accepted (m); the paper's track has 0.6 m."""
MAX_RAIL_ELEMENTS_PER_BAY = 10
MIN_SUPPORT_DISTANCE_M = 0.1
"""Closest two bridge supports may be (m): closer ones would share a mesh node."""
ELEMENT_LENGTH_RANGE_M = (0.01, 100.0)
BRIDGE_EI_RANGE_NM2 = (1.0e5, 1.0e13)
"""Bridge bending stiffness E I accepted (N m^2; the paper's half deck 8.2e9, the benchmark beam 8.3e9).
Beyond it the stiffness matrix of track and bridge together is too ill-conditioned to factorise."""
BRIDGE_MASS_RANGE_KG_PER_M = (10.0, 1.0e6)
SHEAR_MODULUS_RANGE = (0.01, 1.0)
"""Bridge shear modulus accepted, as a fraction of its Young's modulus (the default is 1/2.4)."""
BRIDGE_YOUNGS_MODULUS_RANGE_PA = (1.0e7, 1.0e13)
"""Bridge Young's modulus accepted (Pa; concrete 3e10, steel 2.1e11, the benchmark beam 2.87e9)."""
BRIDGE_AREA_RANGE_M2 = (1.0e-4, 1.0e3)
"""Bridge cross-section area accepted (m^2 per rail; the paper's half deck 4, the calibrated deck 26.8)."""
SHEAR_COEFFICIENT_RANGE = (0.05, 1.0)
"""Timoshenko shear coefficient accepted (the shear area over the area: 5/6 for a rectangle, about
0.9 for a solid circle, 0.5 for a thin tube, 0.2-0.5 for I and box sections on their gross area;
it cannot exceed 1). The element's shear parameter 12 E I / (kappa G A l^2) divides by it."""
TRACK_MASS_RANGE_KG = (1.0, 1.0e5)
"""Sleeper and ballast masses accepted (kg per rail; the paper's 125.5 and 531.4): the track's
modes, and the loaded bridge's with them, divide by them."""
TRACK_DAMPER_RANGE_NS_PER_M = (0.0, 1.0e10)
"""Pad, ballast, subgrade, deck and ballast-shear dampers accepted (N s/m; the paper's 3e4 to 8e4)."""
RAIL_EI_RANGE_NM2 = (1.0e4, 1.0e10)
"""Rail bending stiffness E I accepted (N m^2; a UIC 60 rail has 6.6e6)."""
RAIL_MASS_RANGE_KG_PER_M = (10.0, 1000.0)
TRACK_SPRING_RANGE_N_PER_M = (1.0e4, 1.0e13)
"""Pad, ballast, subgrade and deck stiffnesses accepted (N/m; the paper's are 6.5e7 to 1.4e8). A
softer spring leaves the rail and sleepers as good as unsupported: the static stiffness matrix
cannot be factorised."""
MAX_DAMPING_MODE = 20
"""Highest bridge mode given the Rayleigh damping ratio (the default is modes 1 and 2)."""
SAMPLE_RATE_RANGE_HZ = (1.0, 100_000.0)
MAX_STATIONS = 100
"""Most sensor stations (two topics each; the default is the seven 1/8 points)."""
MAX_RAIL_DOFS = 4_000
"""Most rail DOFs: the rail flexibility is a dense table of this size squared per step size
(128 MB at the bound). The train does not count: the modelled track is the bridge and its
approaches (by default the rule of ttbi_bridge.track_waves: 482 rail DOFs on the default bridge
whatever the train, 1170 with the bundled scenarios' 80 m), its wheels beyond it ride on the
foundation (ttbi_bridge.track_foundation), which has none."""
MAX_BRIDGE_DOFS = 2_000
"""Most bridge DOFs: their eigenproblem for the Rayleigh damping is dense (the paper's has 113)."""
MAX_MODEL_DOFS = 20_000
MAX_STEPS = 500_000
"""Most time steps of a run, coarse and fine (the paper's slowest case, 40 km/h, has about 25 000)."""
MAX_WHEEL_STEPS = 20_000_000
"""Most time steps times wheels (the per-step histories hold one value per wheel and step)."""
MAX_ZONE_SAMPLES = 20_001
"""Most samples of one wide detection zone (the paper's model has 887)."""
NEWMARK_MAXIMUM = 1.0
"""Largest Newmark beta and gamma (average acceleration: 1/4 and 1/2)."""


def check_text_fields(scenario: dict) -> None:
    """``name``: printable text of at most MAX_NAME_CHARS characters; ``description``: text of
    at most MAX_DESCRIPTION_CHARS characters, printable but for line breaks and tabs."""
    name = scenario.get("name")
    if name is not None and (not isinstance(name, str) or not name or len(name) > MAX_NAME_CHARS
                             or not name.isprintable()):
        raise ScenarioError("name", name, f"expected a text of 1 to {MAX_NAME_CHARS} printable characters "
                            "(no control characters; quote a value such as a date)")
    text = scenario.get("description")
    if text is not None and (not isinstance(text, str) or len(text) > MAX_DESCRIPTION_CHARS
                             or not text.replace("\n", " ").replace("\t", " ").isprintable()):
        raise ScenarioError("description", text, f"expected a text of at most {MAX_DESCRIPTION_CHARS} "
                            "characters, without control characters but line breaks and tabs")


def _in_range(path: str, value: float, bounds: tuple, unit: str) -> None:
    lo, hi = bounds
    if not lo <= value <= hi:
        raise ScenarioError(path, value, f"must be in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")


def check_model_size(track, bridge, sensors, solver) -> None:
    """Mesh, sensors and Newmark parameters within the bounds of the module doc (the model's
    DOFs are counted the way ttbi_bridge.track_bridge_model numbers them, from above)."""
    _in_range("bridge.length_m", bridge.length_m, BRIDGE_LENGTH_RANGE_M, "m")
    _in_range("sensors.sample_rate_Hz", sensors.sample_rate_Hz, SAMPLE_RATE_RANGE_HZ, "Hz")
    if len(sensors.stations) > MAX_STATIONS:
        raise ScenarioError("sensors.stations", f"a list of {len(sensors.stations)}",
                            f"at most {MAX_STATIONS} sensor stations")
    for key, value in (("newmark_beta", solver.newmark_beta), ("newmark_gamma", solver.newmark_gamma)):
        if value > NEWMARK_MAXIMUM:
            raise ScenarioError(f"solver.{key}", value, f"must be <= {NEWMARK_MAXIMUM}")
    supports = sorted(bridge.supports_m)
    gaps = [b - a for a, b in zip(supports[:-1], supports[1:])]
    if min(gaps) < MIN_SUPPORT_DISTANCE_M:
        raise ScenarioError("bridge.supports_m", list(bridge.supports_m),
                            f"supports must be at least {MIN_SUPPORT_DISTANCE_M} m apart")
    _check_beams(track, bridge)
    L, h = bridge.length_m, bridge.max_element_length_m
    elements = math.ceil(L / h - 1e-9)           # at least this many bridge elements
    rail_dofs, sleepers = 0, 0
    if track.model == "ballasted":
        s = track.sleeper_spacing_m
        _in_range("track.sleeper_spacing_m", s, SLEEPER_SPACING_RANGE_M, "m")
        if track.rail_elements_per_bay > MAX_RAIL_ELEMENTS_PER_BAY:
            raise ScenarioError("track.rail_elements_per_bay", track.rail_elements_per_bay,
                                f"must be in [1, {MAX_RAIL_ELEMENTS_PER_BAY}]")
        sleepers = (math.floor((L + track.exit_length_m - track.sleeper_offset_m) / s)
                    - math.ceil((-track.approach_length_m - track.sleeper_offset_m) / s) + 1)
        rail_dofs = 2 * (max(sleepers - 1, 0) * track.rail_elements_per_bay + 1)
        if rail_dofs > MAX_RAIL_DOFS:
            raise ScenarioError("track.approach_length_m", track.approach_length_m,
                                f"the modelled track (approach_length_m + bridge.length_m + exit_length_m = "
                                f"{track.approach_length_m + L + track.exit_length_m:g} m, sleeper_spacing_m "
                                f"{s:g}, rail_elements_per_bay {track.rail_elements_per_bay}) would have "
                                f"{rail_dofs} rail DOFs; at most {MAX_RAIL_DOFS} allowed (the train need not fit on "
                                "it: leave approach_length_m and exit_length_m out for the track's own rule)")
        on_bridge = math.floor(L / s) + 1
    else:
        on_bridge = 0
    breakpoints = 2 + len(bridge.supports_m) + len(sensors.stations) + on_bridge
    bridge_dofs = 2 * (1 + elements + breakpoints)
    if bridge_dofs > MAX_BRIDGE_DOFS:
        raise ScenarioError("bridge.max_element_length_m", h,
                            f"a {L:g} m bridge in elements of at most {h:g} m has up to {bridge_dofs} DOFs; at "
                            f"most {MAX_BRIDGE_DOFS} allowed (a longer max_element_length_m or a shorter bridge)")
    if rail_dofs + 2 * sleepers + bridge_dofs > MAX_MODEL_DOFS:
        raise ScenarioError("track.approach_length_m", track.approach_length_m,
                            f"the model would have {rail_dofs + 2 * sleepers + bridge_dofs} DOFs; at most "
                            f"{MAX_MODEL_DOFS} allowed")
    fewest_modes = 2 * (elements + 1) - len(bridge.supports_m)
    highest = min(MAX_DAMPING_MODE, fewest_modes)
    if max(bridge.damping_modes) > highest:
        raise ScenarioError("bridge.damping.modes", list(bridge.damping_modes),
                            f"mode numbers in [1, {highest}] (at most {MAX_DAMPING_MODE}, and no more than the "
                            f"{fewest_modes} modes the bridge mesh surely has)")


def field_ranges(track, bridge) -> list:
    """(path, value, (low, high), unit) of every bridge and track number with a range of its own
    (the products E I and rho A, and G against E, are checked apart)."""
    rows = [("bridge.max_element_length_m", bridge.max_element_length_m, ELEMENT_LENGTH_RANGE_M, "m"),
            ("bridge.youngs_modulus_Pa", bridge.E_Pa, BRIDGE_YOUNGS_MODULUS_RANGE_PA, "Pa"),
            ("bridge.area_m2", bridge.area_m2, BRIDGE_AREA_RANGE_M2, "m^2"),
            ("bridge.shear_coefficient", bridge.shear_coefficient, SHEAR_COEFFICIENT_RANGE, "")]
    if track.model != "ballasted":
        return rows
    rows += [("track.rail.mass_per_length_kg_per_m", track.rail_mass_kg_per_m, RAIL_MASS_RANGE_KG_PER_M, "kg/m"),
             ("track.sleeper.mass_kg", track.sleeper_mass_kg, TRACK_MASS_RANGE_KG, "kg"),
             ("track.ballast.mass_kg", track.ballast_mass_kg, TRACK_MASS_RANGE_KG, "kg")]
    for part, k, c in (("pad", track.pad_k_N_per_m, track.pad_c_Ns_per_m),
                       ("ballast", track.ballast_k_N_per_m, track.ballast_c_Ns_per_m),
                       ("subgrade", track.subgrade_k_N_per_m, track.subgrade_c_Ns_per_m),
                       ("deck", track.deck_k_N_per_m, track.deck_c_Ns_per_m)):
        rows.append((f"track.{part}.stiffness_N_per_m", k, TRACK_SPRING_RANGE_N_PER_M, "N/m"))
        rows.append((f"track.{part}.damping_Ns_per_m", c, TRACK_DAMPER_RANGE_NS_PER_M, "N s/m"))
    rows.append(("track.ballast.shear_damping_Ns_per_m", track.ballast_shear_c_Ns_per_m,
                 TRACK_DAMPER_RANGE_NS_PER_M, "N s/m"))
    return rows


def _check_beams(track, bridge) -> None:
    """Bridge and rail beam properties within the ranges of the module constants."""
    for path, value, bounds, unit in field_ranges(track, bridge):
        _in_range(path, value, bounds, unit)
    lo, hi = BRIDGE_EI_RANGE_NM2
    if not lo <= bridge.E_Pa * bridge.I_m4 <= hi:
        raise ScenarioError("bridge.second_moment_m4", bridge.I_m4,
                            f"the bending stiffness youngs_modulus_Pa * second_moment_m4 = "
                            f"{bridge.E_Pa * bridge.I_m4:.3g} N m^2 must be in [{lo:g}, {hi:g}] N m^2")
    lo, hi = BRIDGE_MASS_RANGE_KG_PER_M
    if not lo <= bridge.mass_per_length_kg_per_m <= hi:
        raise ScenarioError("bridge.density_kg_per_m3", bridge.density_kg_per_m3,
                            f"the mass per length density_kg_per_m3 * area_m2 = {bridge.mass_per_length_kg_per_m:.3g} "
                            f"kg/m must be in [{lo:g}, {hi:g}] kg/m")
    lo, hi = SHEAR_MODULUS_RANGE
    if not lo * bridge.E_Pa <= bridge.G_Pa <= hi * bridge.E_Pa:
        raise ScenarioError("bridge.shear_modulus_Pa", bridge.G_Pa,
                            f"must be in [{lo:g}, {hi:g}] x youngs_modulus_Pa ({bridge.E_Pa:g} Pa)")
    if track.model != "ballasted":
        return
    lo, hi = RAIL_EI_RANGE_NM2
    if not lo <= track.rail_E_Pa * track.rail_I_m4 <= hi:
        raise ScenarioError("track.rail.second_moment_m4", track.rail_I_m4,
                            f"the rail bending stiffness youngs_modulus_Pa * second_moment_m4 = "
                            f"{track.rail_E_Pa * track.rail_I_m4:.3g} N m^2 must be in [{lo:g}, {hi:g}] N m^2")
    if track.ballast_shear_k_N_per_m > TRACK_SPRING_RANGE_N_PER_M[1]:
        raise ScenarioError("track.ballast.shear_stiffness_N_per_m", track.ballast_shear_k_N_per_m,
                            f"must be in [0, {TRACK_SPRING_RANGE_N_PER_M[1]:g}] N/m")


def _speed_range_mps() -> tuple:
    """The speeds accepted (m/s): ttbi_vehicle.vehicle_scenario.SPEED_RANGE_KMH."""
    return SPEED_RANGE_KMH[0] / 3.6, SPEED_RANGE_KMH[1] / 3.6


def _acceleration_refused(vehicle_p, how: str, bound_mps2: float) -> ScenarioError:
    """The error of an acceleration that takes the speed out of the speed range over the run; the
    bound (m/s^2) shown rounded to 1e-4 towards the accepted side."""
    a = vehicle_p.acceleration_mps2
    side, shown = (("least", math.ceil(bound_mps2 * 1e4) / 1e4) if a < 0 else
                   ("most", math.floor(bound_mps2 * 1e4) / 1e4))
    lo, hi = SPEED_RANGE_KMH
    return ScenarioError("vehicle.acceleration_mps2", a,
                         f"from {3.6 * vehicle_p.speed_mps:g} km/h the speed would {how}; it must stay within "
                         f"[{lo:g}, {hi:g}] km/h over the whole run: at {side} {shown:g} m/s^2 here")


def passing_time_s(vehicle_p, distance_m: float) -> float:
    """The time (s) the vehicle takes to travel ``distance_m`` (m) from t = 0 with its speed and
    acceleration (ttbi_vehicle.longitudinal_motion.travel_time_s): the length of a run without
    run.duration_s, until the last wheel is run.end_gap_m past the bridge. Refused, naming
    vehicle.acceleration_mps2, when the speed would leave the speed range on the way: at the end
    of the distance v^2 = v0^2 + 2 a d, which must lie between the squares of its ends."""
    v0, a = vehicle_p.speed_mps, vehicle_p.acceleration_mps2
    if a != 0.0:
        lo, hi = _speed_range_mps()
        end_squared = v0 * v0 + 2.0 * a * distance_m
        if end_squared < lo * lo:
            raise _acceleration_refused(vehicle_p, f"fall below {SPEED_RANGE_KMH[0]:g} km/h before the last wheel is "
                                        f"run.end_gap_m past the bridge ({distance_m:g} m on)",
                                        (lo * lo - v0 * v0) / (2.0 * distance_m))
        if end_squared > hi * hi:
            raise _acceleration_refused(vehicle_p, f"rise above {SPEED_RANGE_KMH[1]:g} km/h before the last wheel is "
                                        f"run.end_gap_m past the bridge ({distance_m:g} m on)",
                                        (hi * hi - v0 * v0) / (2.0 * distance_m))
    return travel_time_s(v0, a, distance_m)


def check_vehicle_motion(vehicle_p, duration_s: float) -> None:
    """The speed at the end of a run of run.duration_s (s), v0 + a T, within the speed range
    (ttbi_vehicle.vehicle_scenario.SPEED_RANGE_KMH), so that the vehicle keeps moving forward over
    the whole run; refused naming vehicle.acceleration_mps2 with the acceleration allowed."""
    v0, a = vehicle_p.speed_mps, vehicle_p.acceleration_mps2
    if a == 0.0:
        return
    lo, hi = _speed_range_mps()
    end = speed_at_mps(v0, a, duration_s)
    if end < lo:
        raise _acceleration_refused(vehicle_p, f"fall to {3.6 * end:.4g} km/h by the end of the run "
                                    f"(run.duration_s = {duration_s:g} s)", (lo - v0) / duration_s)
    if end > hi:
        raise _acceleration_refused(vehicle_p, f"rise to {3.6 * end:.4g} km/h by the end of the run "
                                    f"(run.duration_s = {duration_s:g} s)", (hi - v0) / duration_s)


def check_run_size(vehicle_p, solver, duration_s: float, rssi: list, wide_half_width_m: float) -> int:
    """The number of time steps (an upper bound counting every wheel's fine-step windows
    separately) within MAX_STEPS and, times the wheels, within MAX_WHEEL_STEPS; returns it."""
    coarse = solver.coarse_step_s
    if coarse > duration_s:
        raise ScenarioError("solver.coarse_step_s", coarse,
                            f"must not be longer than the run ({duration_s:g} s, run.duration_s or the time the "
                            "train needs to pass)")
    n_coarse = math.ceil(duration_s / coarse - 1e-9)
    limit = (f"at most {MAX_STEPS} time steps allowed (a higher speed, a shorter run.duration_s or a longer "
             "solver.coarse_step_s)")
    if n_coarse > MAX_STEPS:
        raise ScenarioError("run.duration_s", duration_s, f"the run has {n_coarse} coarse steps of {coarse:g} s; "
                            + limit)
    n_fine = round(coarse / solver.fine_step_s)
    # the least a wheel travels in a coarse step: at the run's lowest speed (at its start or its end)
    slowest = min(vehicle_p.speed_mps, speed_at_mps(vehicle_p.speed_mps, vehicle_p.acceleration_mps2, duration_s))
    travel = slowest * coarse
    n_wheels = len(vehicle_p.wheel_offsets_m())
    fine_intervals = 0
    for r in rssi:
        window = r.length_m + solver.fine_window_before_m + solver.fine_window_after_m + wide_half_width_m
        fine_intervals += n_wheels * (math.ceil(window / travel) + 2)
    steps = n_coarse + min(fine_intervals, n_coarse) * (n_fine - 1)
    if steps > MAX_STEPS:
        raise ScenarioError("solver.fine_step_s", solver.fine_step_s,
                            f"the run would have up to {steps} time steps ({n_coarse} coarse, each split into "
                            f"{n_fine} near an RSSI); " + limit)
    if steps * n_wheels > MAX_WHEEL_STEPS:
        if vehicle_p.type == "hslm":
            raise ScenarioError("vehicle.speed_kmh", round(3.6 * vehicle_p.speed_mps, 6),
                                f"HSLM-{vehicle_p.hslm.train.name}'s {n_wheels} axles over up to {steps} time steps: "
                                f"at most {MAX_WHEEL_STEPS} axle steps allowed (a higher speed or a shorter run)")
        raise ScenarioError("vehicle.number_of_cars", vehicle_p.number_of_cars,
                            f"{n_wheels} wheels over up to {steps} time steps: at most {MAX_WHEEL_STEPS} wheel "
                            "steps allowed (fewer cars or a shorter run)")
    return steps


def check_zone_size(radius_m: float | None, rssi: list, spacing_m: float) -> None:
    """The wide detection zone (ttbi_contact.mechanics.contact_model) within MAX_ZONE_SAMPLES samples."""
    if radius_m is None:
        return
    half_width = wide_zone_half_width_m(radius_m, rssi)
    samples = 2 * math.ceil(half_width / spacing_m - 1e-9) + 1
    if samples > MAX_ZONE_SAMPLES:
        raise ScenarioError("contact.detection_spacing_m", spacing_m,
                            f"the wide detection zone (half-width {half_width:g} m) would have {samples} samples; "
                            f"at most {MAX_ZONE_SAMPLES} allowed: must be >= "
                            f"{2 * half_width / (MAX_ZONE_SAMPLES - 1):.3g} m")
