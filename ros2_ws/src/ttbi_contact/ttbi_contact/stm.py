"""Staggered time marching (STM) of the vehicle and track-bridge subsystems (paper section 3.1).

For step n -> n+1 with step size dt (docs/design.md, "The STM contract"):
1. start from the contact forces of step n (extrapolated from steps n-1 and n);
2. iterate k = 0, 1, ...: the vehicle takes the wheel forces and gives the tentative
   wheel-centre displacements; the track-bridge takes the same forces at their contact points
   and gives the tentative rail displacement over every wheel's detection zone; the contact
   model turns rail surface (displacement + irregularity) and wheel positions into new
   forces; stop when the forces change by less than ``tolerance`` x the largest static wheel
   load (and every wheel keeps its number of contact points);
3. commit: both subsystems complete the step under the converged forces.

Both subsystems are linear within a step (constant matrices, Newmark-beta), so their
tentative responses are affine in the forces. Each is asked once per step, for the forces of
iteration 0: the vehicle returns the wheel displacements y_p, the track-bridge the
displacements q_p of the rail DOFs under the detection zones (ttbi_bridge.rail_interface).
Iteration k then uses, for its forces f and contact loads l at points x,

    y = y_p + D (f - f_p),     q = q_p + G (B(x) l - B(x_p) l_p),

with D and G the wheel and rail-interface blocks of each subsystem's inverse effective
stiffness for this dt (fixed properties of the structures; ``wheel_flexibility_m_per_N``,
``interface_flexibility``). These are the responses a new tentative step of each subsystem
would return, to round-off (tests/test_stm_condensation.py), at the cost of a few
small matrix products instead of two solves and one exchange with each node per iteration.

The subsystems are reached only through the methods below (``VehicleSubsystem`` and
``TrackBridgeSubsystem``): an object in this process or a proxy for a ROS 2 node. When both
are this process's models, which also offer ``compiled_step_inputs``, the same step runs as one
compiled call of the same kernels (compiled_step.py; ``use_compiled_step = False`` turns it off).

The iteration solves F = H(F) on the wheel forces (H: the contact model's forces for the
subsystems' responses to F) by Newton's method on the condensed responses. A unit force on
wheel j moves wheel i by D[i, j] and the rail under wheel i by -(B^T G B)[i, j] (B: the
nodal loads of unit wheel forces at the contact points, ttbi_bridge.rail_interface),
so the compression of wheel i changes by -C[i, j], C = D + B^T G B (m/N), and

    (I + diag(k) C) dF = H(F) - F,       k: tangent contact stiffness of each wheel (N/m)

gives the next forces. Plain repetition F <- H(F) would diverge: the Hertz spring (about
1.4e9 N/m at the static load) is stiffer than a wheel's or the rail's effective stiffness in
one step (k C > 1). C is built once per step from the contact points the step starts with;
k is taken from each evaluation, so a wheel that leaves the rail (k = 0) drops its force in
one update. The iteration runs compiled (stm_iteration.iterate_step); about two evaluations
per step reach the tolerance (the per-wheel secant update used before needed three).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ttbi_common.newmark import newmark_parameters, plain_tuples
from ttbi_common.scenario import ScenarioError, check_keys, get_choice, get_int, get_list, get_number, get_section

from .compiled_step import NOT_RAIL_DOFS, compiled_step
from .contact_model import ContactState, WheelRailContact
from .hertz import LAW_HERTZ
from .kernel_packs import ContactInputs, ContactPoints, IterationControls, Predictions, ProfileTables, StepResult, unpack_as
from .stm_iteration import OUTSIDE_INTERFACE, iterate_step

NEWTON_SWEEPS = 3       # Newton steps on the condensed model per evaluation (contact_model.newton_forces)


class VehicleSubsystem(Protocol):
    n_wheels: int
    wheel_ids: list

    def wheel_positions_m(self, t: float) -> np.ndarray: ...
    speed_mps: float

    def static_wheel_loads_N(self, wheel_disp_m=None) -> np.ndarray: ...
    def set_static_state(self, wheel_disp_m, wheel_disp_next_m=None, delta_t=None) -> np.ndarray: ...
    def predict(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> np.ndarray: ...
    def wheel_flexibility_m_per_N(self, dt: float) -> np.ndarray: ...
    def commit(self, step: int, dt: float, wheel_forces_N: np.ndarray) -> None: ...


class TrackBridgeSubsystem(Protocol):
    def static_response(self, positions_m, forces_down_N, sample_positions_m) -> np.ndarray: ...
    def set_static_state(self, positions_m, forces_down_N, positions_next_m=None, forces_next_down_N=None,
                         delta_t=None) -> None: ...
    def rail_interface(self, sample_positions_m, force_positions_m): ...
    def predict(self, step: int, dt: float, interface_dofs, interface_loads_N) -> np.ndarray: ...
    def interface_flexibility(self, dt: float, interface_dofs) -> np.ndarray: ...
    def commit(self, step: int, dt: float, interface_dofs, interface_loads_N) -> None: ...


@dataclass(frozen=True)
class SolverParameters:
    coarse_step_s: float
    fine_step_s: float
    fine_window_before_m: float      # fine steps from this far before an RSSI's start ...
    fine_window_after_m: float       # ... to this far after its end (wheel positions)
    tolerance: float                 # relative to the largest static wheel load
    max_iterations: int
    newmark_beta: float
    newmark_gamma: float
    initial_state: str = "moving"    # "moving" (quasi-static moving start) or "rest"


def parse_solver(scenario: dict) -> SolverParameters:
    """Validate the ``solver`` section (defaults: README "How the step sizes were chosen")."""
    sec = get_section(scenario, "solver", required=False)
    p = "solver"
    check_keys(sec, p, ["coarse_step_s", "fine_step_s", "fine_window_m", "tolerance", "max_iterations",
                        "newmark_beta", "newmark_gamma", "initial_state"])
    coarse = get_number(sec, "coarse_step_s", p, 5.0e-4, positive=True, minimum=1.0e-6, maximum=0.1)
    fine = get_number(sec, "fine_step_s", p, 5.0e-5, positive=True, minimum=1.0e-7, maximum=0.1)
    ratio = coarse / fine
    if fine > coarse or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ScenarioError(p + ".fine_step_s", fine,
                            f"must divide coarse_step_s ({coarse} s) into a whole number of steps")
    window = get_list(sec, "fine_window_m", p, [0.05, 0.2])
    if (len(window) != 2 or any(isinstance(w, bool) or not isinstance(w, (int, float)) or not 0 <= w <= 10
                                for w in window)):      # NaN fails 0 <= w too
        raise ScenarioError(p + ".fine_window_m", window, "two distances in [0, 10] m: [before, after] an RSSI")
    beta, gamma = newmark_parameters(scenario)
    return SolverParameters(
        coarse_step_s=coarse, fine_step_s=fine,
        fine_window_before_m=float(window[0]), fine_window_after_m=float(window[1]),
        tolerance=get_number(sec, "tolerance", p, 1.0e-6, positive=True, maximum=1e-2),
        max_iterations=get_int(sec, "max_iterations", p, 50, minimum=1, maximum=1000),
        newmark_beta=beta, newmark_gamma=gamma,
        initial_state=get_choice(sec, "initial_state", p, ("moving", "rest"), default="moving"),
    )


class ConvergenceError(RuntimeError):
    """A time step whose wheel-rail forces did not converge."""


class StaggeredTimeMarching:
    """The STM driver: static start, then one converged step at a time."""

    def __init__(self, vehicle: VehicleSubsystem, track_bridge: TrackBridgeSubsystem,
                 contact: WheelRailContact, rail_profile, solver: SolverParameters):
        self.vehicle = vehicle
        self.track = track_bridge
        self.contact = contact
        # The profile the contact sees: the rail profile, or its rigid-wheel centre paths for
        # single-point contact (contact_model.WheelRailContact.input_profile).
        self.profile = contact.input_profile(rail_profile)
        self.solver = solver
        self.static_loads_N = None
        self.force_scale_N = 1.0
        self.state: ContactState | None = None
        # The whole step as one compiled call when both subsystems are this process's models
        # (compiled_step.py; False: always through the subsystems' methods, as for ROS proxies).
        self.use_compiled_step = True
        self._contact_arguments = None   # kernel_packs.ContactInputs of the compiled step (plain), made on first use
        self._controls = None            # kernel_packs.IterationControls of the last step

    # ------------------------------------------------------------------ static start
    def static_start(self, t0: float = 0.0) -> ContactState:
        """Coupled static equilibrium at t = t0 (default 0; docs/design.md, "Static start").

        ``solver.initial_state: moving`` (default): the static problem is solved at t = 0 and
        again a short moment delta_t later (wheels 1 mm further on); both subsystems start from
        the first state with the velocities that lead to the second, as if they had been
        following the train slowly, which removes the start-up transient of a sudden release
        over discrete sleepers. ``rest``: zero velocities (a load entering a bridge at rest,
        as the closed-form benchmarks assume).
        """
        moving = self.solver.initial_state == "moving" and self.vehicle.speed_mps > 0
        delta_t = 1.0e-3 / self.vehicle.speed_mps if moving else None
        state, y_w, loads = self._static_equilibrium(t0)
        if delta_t is not None:
            state1, y_w1, _ = self._static_equilibrium(t0 + delta_t)
            self.vehicle.set_static_state(y_w, y_w1, delta_t)
            self.track.set_static_state(state.point_x_m, state.point_force_N, state1.point_x_m,
                                        state1.point_force_N, delta_t)
        else:
            self.vehicle.set_static_state(y_w)
            self.track.set_static_state(state.point_x_m, state.point_force_N)
        self.static_loads_N = loads
        self.force_scale_N = float(max(np.max(np.abs(loads)), 1.0)) if loads.size else 1.0
        self.state = state
        self._history = None
        return state

    def _static_equilibrium(self, t: float, max_iterations: int = 50):
        """Static contact state, wheel displacements and wheel loads with the train at time t.

        Wheel loads -> rail deflection -> wheel position on the deflected, irregular rail
        (Hertz compression included) -> vehicle static state -> wheel loads, until the loads
        stop changing. Leaves the subsystems' committed states as they were.
        """
        x_w = self.vehicle.wheel_positions_m(t)
        loads = self.vehicle.static_wheel_loads_N()
        zones = self.contact.zones(x_w)
        samples = zones.samples
        irregularity = self.profile.height_m(samples)
        n = loads.size
        state = ContactState(loads.copy(), np.asarray(x_w, float).copy(), loads.copy(), np.arange(n))
        y_w = np.zeros(n)
        for _ in range(max_iterations):
            rail = self.track.static_response(state.point_x_m, state.point_force_N, samples)
            y_w = self.contact.static_wheel_disp(zones, loads, rail + irregularity)
            state = self.contact.evaluate(zones, y_w, rail + irregularity)
            new_loads = self.vehicle.static_wheel_loads_N(y_w)
            change = np.max(np.abs(new_loads - loads)) if loads.size else 0.0
            loads = new_loads
            if change <= 1e-9 * max(1.0, np.max(np.abs(loads))):
                return state, y_w, loads
        raise ConvergenceError(f"static start at t = {t} s: wheel loads did not converge")

    def _predictions(self, step, dt, forces, interface_dofs, interface_loads):
        """Both subsystems' tentative steps under the predicted forces (module doc, step 2).

        They depend only on those forces, so subsystems behind services (ROS proxies with
        ``predict_async``) are asked at the same time and answer in parallel.
        """
        start_vehicle = getattr(self.vehicle, "predict_async", None)
        start_track = getattr(self.track, "predict_async", None)
        if start_vehicle is not None and start_track is not None:
            pending_vehicle = start_vehicle(step, dt, forces)
            pending_track = start_track(step, dt, interface_dofs, interface_loads)
            return pending_vehicle.result(), pending_track.result()
        return (self.vehicle.predict(step, dt, forces),
                self.track.predict(step, dt, interface_dofs, interface_loads))

    def _predicted_forces(self, dt: float) -> np.ndarray:
        """Start of the iteration: linear extrapolation of the last two steps' forces when
        they had the same step size, else the last step's forces (docs/design.md, step 1)."""
        f_n = self.state.wheel_force_N
        if self._history is None or self._history[0] != dt:
            return f_n.copy()
        f_pred = 2.0 * f_n - self._history[1]
        return np.maximum(f_pred, 0.0) if self.contact.law == LAW_HERTZ else f_pred

    def _compiled_inputs(self, dt: float):
        """(vehicle, track, contact) inputs of the compiled step for step size dt: the subsystems'
        step-size contexts (ttbi_vehicle.vehicle_model.VehicleStepContext,
        ttbi_bridge.track_bridge_model.TrackStepContext) and kernel_packs.ContactInputs as plain
        tuples; None when a subsystem is not a model of this process (a ROS 2 proxy), the vehicle
        has no DOFs or ``use_compiled_step`` is off."""
        local = hasattr(self.vehicle, "compiled_step_inputs") and hasattr(self.track, "compiled_step_inputs")
        if not (self.use_compiled_step and local):
            return None
        vehicle = self.vehicle.step_context(dt)
        if vehicle.kernel_inputs is None:
            return None
        if self._contact_arguments is None:
            # The vehicle's kinematics, zone rules, rail profile and contact law (fixed for a run).
            c = self.contact
            self._contact_arguments = plain_tuples(ContactInputs(
                self.vehicle.wheel_positions_m(0.0), self.vehicle.speed_mps, c.zone_inputs,
                ProfileTables(*self.profile.kernel_tables()), c.kernel_law))
        return vehicle, self.track.step_context(dt), self._contact_arguments

    def _method_step(self, step, dt, zones, irregularity, forces, points, controls):
        """The step through the subsystems' methods (module doc): tentative steps under the
        predicted forces, the compiled iteration on their affine responses, then both commits.
        Returns the iteration's kernel_packs.IterationResult."""
        load = forces[points.wheel] * points.share
        rail = self.track.rail_interface(zones.samples, points.x_m)
        b_pred = rail.load_vector(points.x_m, load)
        y_pred, q_pred = self._predictions(step, dt, forces, rail.dofs, b_pred)
        D = self.vehicle.wheel_flexibility_m_per_N(dt)
        G = self.track.interface_flexibility(dt, rail.dofs)
        result = iterate_step(zones.tables, irregularity, rail.tables,
                              Predictions(y_pred, forces.copy(), D, q_pred, b_pred, G), self.contact.kernel_law,
                              points, controls)
        if result.iterations > 0:
            # Step 3: both subsystems complete the step under the converged forces.
            self.vehicle.commit(step, dt, result.forces_N)
            self.track.commit(step, dt, rail.dofs, result.interface_loads_N)
        return result

    # ------------------------------------------------------------------ one step
    def step(self, step: int, t_next: float, dt: float):
        """Converged step to t_next = t_n + dt; returns (ContactState, iterations)."""
        if self.contact.kind == "prescribed":
            x_w = self.vehicle.wheel_positions_m(t_next)
            state = self.contact.evaluate(self.contact.zones(x_w), None, None)
            rail = self.track.rail_interface(np.zeros(0), state.point_x_m)
            self.track.commit(step, dt, rail.dofs, rail.load_vector(state.point_x_m, state.point_force_N))
            self.vehicle.commit(step, dt, state.wheel_force_N)
            self.state = state
            return state, 1
        tol = self.solver.tolerance * self.force_scale_N
        forces = self._predicted_forces(dt)
        # Contact points of the previous step, carried along with their wheels (one speed).
        last = self.state
        points = ContactPoints(last.point_x_m + self.vehicle.speed_mps * dt, last.point_wheel, last.shares())
        controls = self._controls
        if controls is None or controls.tolerance_N != tol:
            controls = self._controls = IterationControls(tol, self.solver.max_iterations, NEWTON_SWEEPS)
        compiled = self._compiled_inputs(dt)
        if compiled is not None:
            # Both subsystems are this process's models: the whole step in one compiled call.
            vehicle, track, contact = compiled
            done = unpack_as(StepResult, compiled_step(
                vehicle.kernel_arguments, tuple(self.vehicle.committed_state()), track.kernel_arguments,
                tuple(self.track.committed_state()), dt, t_next, contact, forces, tuple(points), tuple(controls),
                tuple(track.last_interface)))
            track.last_interface = done.interface
            x_w = done.wheel_x_m
            result = done.contact
            if result.iterations > 0:
                self.vehicle.set_committed_state(*done.vehicle)
                self.track.set_committed_state(*done.track)
        else:
            x_w = self.vehicle.wheel_positions_m(t_next)
            zones = self.contact.zones(x_w)
            irregularity = self.profile.height_m(zones.samples)
            result = self._method_step(step, dt, zones, irregularity, forces, points, controls)
        iterations = result.iterations
        residual = result.residual_N
        if iterations == OUTSIDE_INTERFACE:
            raise ValueError(f"step {step}: a contact force lies outside the rail elements of its detection zones")
        if iterations == NOT_RAIL_DOFS:
            raise ValueError(f"step {step}: the rail interface holds DOFs that are not rail DOFs")
        if iterations > 0:
            self._history = (dt, self.state.wheel_force_N)
            self.state = ContactState(result.forces_N, result.point_x_m, result.point_force_N, result.point_wheel,
                                      result.point_compression_m, result.point_share)
            return self.state, int(iterations)
        worst = int(np.argmax(np.abs(residual)))
        raise ConvergenceError(
            f"step {step} (t = {t_next:.6f} s, dt = {dt:.3g} s) did not converge in {self.solver.max_iterations} "
            f"iterations: wheel {self.vehicle.wheel_ids[worst]} at x = {x_w[worst]:.4f} m still changes by "
            f"{abs(residual[worst]):.4g} N (tolerance {tol:.4g} N); try a smaller solver.fine_step_s or "
            f"solver.coarse_step_s, or more solver.max_iterations")
