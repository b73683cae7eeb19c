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

The subsystems are reached only through the Protocols of subsystems.py: an object in this
process or a proxy for a ROS 2 node. How a step is taken (step_paths.py: one compiled call when
both are this process's models, through their methods otherwise, the two tentative steps
overlapped for subsystems behind services, no iteration for prescribed forces) is chosen once,
when the solver is built.

The solver is used in the manner of scipy.integrate's OdeSolver: it owns the time ``t`` (s),
the run's step schedule (schedule.py), its ``status`` (RUNNING, FINISHED, FAILED) and its
counters (``n_steps``, ``n_iterations``); :meth:`StaggeredTimeMarching.static_start` puts it at
the start, :meth:`~StaggeredTimeMarching.step` takes the next scheduled step (no clock
arguments), and :meth:`~StaggeredTimeMarching.run` is the one time loop of the in-process
runner, the twin's coordinator, the tests and the benchmarks.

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

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Protocol

import numpy as np

from ttbi_common.newmark import newmark_parameters
from ttbi_vehicle.longitudinal_motion import step_travel_m, travel_time_s
from ttbi_common.scenario import ScenarioError, check_keys, get_choice, get_int, get_list, get_number, get_section

from ..mechanics.contact_model import ContactState, WheelRailContact
from ..mechanics.hertz import LAW_HERTZ
from ..mechanics.kernel_packs import (NOT_RAIL_DOFS, OUTSIDE_INTERFACE, ContactPoints, IterationControls,
                                     IterationResult)
from .compiled_step import predicted_wheel_forces
from .schedule import StepSchedule
from .step_paths import choose_step_path
from .subsystems import (CompiledTrackBridge, CompiledVehicle, RemoteTrackBridge, RemoteVehicle,  # noqa: F401
                         TrackBridgeSubsystem, VehicleSubsystem)

NEWTON_SWEEPS = 3       # Newton steps on the condensed model per evaluation (contact_model.newton_forces)

RUNNING = "running"
FINISHED = "finished"
FAILED = "failed"
INTERRUPTED = "interrupted before the end of the run"     # what run() returns when asked to stop


class RunListener(Protocol):
    """What StaggeredTimeMarching.run tells: every committed step and every sensor sample instant."""

    def on_step(self, t: float, dt: float, state: ContactState, iterations: int) -> None: ...
    def on_sample(self, t: float) -> None: ...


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


class StepError(RuntimeError):
    """A time step the solver could not take; the message names the step, its time and what to change."""


class ConvergenceError(StepError):
    """A time step whose wheel-rail forces did not converge."""


class RailInterfaceError(StepError, ValueError):
    """A time step whose contact left the rail elements it was given (a contact force outside the
    rail elements of its detection zones, or an interface DOF that is not a rail DOF)."""


def check_step_outcome(result: IterationResult, step: int, t_next: float, dt: float, tolerance_N: float,
                       max_iterations: int, wheel_ids, wheel_x_m) -> None:
    """The typed error of a step whose outcome (kernel_packs.IterationResult) is a failure code;
    nothing for a converged one (``iterations`` > 0)."""
    code = result.iterations
    if code > 0:
        return
    if code == OUTSIDE_INTERFACE:
        raise RailInterfaceError(f"step {step}: a contact force lies outside the rail elements of its detection zones")
    if code == NOT_RAIL_DOFS:
        raise RailInterfaceError(f"step {step}: the rail interface holds DOFs that are not rail DOFs")
    residual = result.residual_N
    worst = int(np.argmax(np.abs(residual)))
    raise ConvergenceError(
        f"step {step} (t = {t_next:.6f} s, dt = {dt:.3g} s) did not converge in {max_iterations} "
        f"iterations: wheel {wheel_ids[worst]} at x = {wheel_x_m[worst]:.4f} m still changes by "
        f"{abs(residual[worst]):.4g} N (tolerance {tolerance_N:.4g} N); try a smaller solver.fine_step_s or "
        f"solver.coarse_step_s, or more solver.max_iterations")


class StaggeredTimeMarching:
    """The STM solver: static start, then one converged step at a time along its schedule.

    ``schedule`` (schedule.StepSchedule) holds every step of the run; ``path`` names the step
    path (step_paths.STEP_*), or None for the one the subsystems' Protocols allow
    (step_paths.choose_step_path); it is fixed for the solver's life.
    """

    def __init__(self, vehicle: VehicleSubsystem, track_bridge: TrackBridgeSubsystem,
                 contact: WheelRailContact, rail_profile, solver: SolverParameters, schedule: StepSchedule,
                 path: str | None = None):
        self.vehicle = vehicle
        self.track = track_bridge
        self.contact = contact
        # The profile the contact sees: the rail profile, or its rigid-wheel centre paths for
        # single-point contact (contact_model.WheelRailContact.input_profile).
        self.profile = contact.input_profile(rail_profile)
        self.solver = solver
        self.schedule = schedule
        self.path = choose_step_path(vehicle, track_bridge, contact, self.profile, path)
        self.static_loads_N: np.ndarray | None = None
        self.force_scale_N = 1.0
        self.state: ContactState | None = None
        self._history: tuple | None = None     # (dt, wheel forces) of the step before: the force predictor
        self._controls: IterationControls | None = None   # of the last step
        self.t = schedule.start_t_s            # s: the time of the last state (static or committed)
        self.dt: float | None = None           # s: the size of the last step
        self.n_steps = 0                       # committed steps since the static start
        self.n_iterations = 0                  # contact evaluations of those steps
        self.status = RUNNING
        self.sample_t_s: float | None = None   # the sensor sample instant the last step ended at
        self.at_checkpoint = False             # the last step ended a coarse step
        self._next = 0                         # index of the next step in the schedule
        self._times: list = []

    # ------------------------------------------------------------------ static start
    def static_start(self, t0: float | None = None) -> ContactState:
        """Coupled static equilibrium at t = t0 (default: the schedule's start, 0; docs/design.md,
        "Static start"), and the solver at the start of its schedule.

        ``solver.initial_state: moving`` (default): the static problem is solved at t0 and
        again a short moment delta_t later (wheels 1 mm further on); both subsystems start from
        the first state with the velocities that lead to the second, as if they had been
        following the train slowly, which removes the start-up transient of a sudden release
        over discrete sleepers. ``rest``: zero velocities (a load entering a bridge at rest,
        as the closed-form benchmarks assume). A static state at another time than the
        schedule's start (tests of the static problem) has no step to take after it.
        """
        t0 = self.schedule.start_t_s if t0 is None else float(t0)
        moving = self.solver.initial_state == "moving" and self.vehicle.speed_mps > 0
        delta_t = travel_time_s(self.vehicle.speed_mps, self.vehicle.acceleration_mps2, 1.0e-3) if moving else None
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
        self._start_clock(t0)
        return state

    def _start_clock(self, t0: float) -> None:
        """t = t0, no step taken; the schedule's steps ahead (none from another start time)."""
        schedule = self.schedule
        self.t, self.dt, self.n_steps, self.n_iterations = t0, None, 0, 0
        self.sample_t_s, self.at_checkpoint = None, False
        self._next = 0 if t0 == schedule.start_t_s else schedule.n_steps
        # Python floats, read once per step
        self._times = list(zip(schedule.t_s.tolist(), schedule.dt_s.tolist(), schedule.checkpoint.tolist(),
                               schedule.sample_t_s.tolist()))
        self.status = RUNNING if self._next < schedule.n_steps else FINISHED

    def _static_equilibrium(self, t: float, max_iterations: int = 50):
        """Static contact state, wheel displacements and wheel loads with the train at time t.

        Wheel loads -> rail deflection (the modelled track's, and beyond it the foundation's) ->
        wheel position on the deflected, irregular rail (Hertz compression included) -> vehicle
        static state -> wheel loads, until the loads stop changing. Leaves the subsystems'
        committed states as they were.
        """
        x_w = self.vehicle.wheel_positions_m(t)
        loads = self.vehicle.static_wheel_loads_N()
        zones = self.contact.zones(x_w)
        samples = zones.samples
        irregularity = self.profile.height_m(samples)
        n = loads.size
        state = ContactState(loads.copy(), np.asarray(x_w, float).copy(), loads.copy(), np.arange(n))
        y_w = np.zeros(n)
        # The foundation beyond the modelled track (ttbi_bridge.track_foundation) lowers the rail
        # under each wheel on it by (H F)_i, over the whole of the wheel's zone.
        foundation = self.track.foundation_flexibility(x_w)
        zone_of_sample = np.repeat(np.arange(n), np.diff(zones.bounds))
        for _ in range(max_iterations):
            rail = self.track.static_response(state.point_x_m, state.point_force_N, samples)
            if foundation.any():
                rail = rail - (foundation @ state.wheel_force_N)[zone_of_sample]
            y_w = self.contact.static_wheel_disp(zones, loads, rail + irregularity)
            state = self.contact.evaluate(zones, y_w, rail + irregularity)
            new_loads = self.vehicle.static_wheel_loads_N(y_w)
            change = np.max(np.abs(new_loads - loads)) if loads.size else 0.0
            loads = new_loads
            if change <= 1e-9 * max(1.0, np.max(np.abs(loads))):
                return state, y_w, loads
        raise ConvergenceError(f"static start at t = {t} s: wheel loads did not converge")

    def _predicted_forces(self, dt: float) -> np.ndarray:
        """Start of the iteration: linear extrapolation of the last two steps' forces when
        they had the same step size, else the last step's forces (docs/design.md, step 1)."""
        f_n = self.state.wheel_force_N
        if self._history is None:
            return f_n.copy()
        return predicted_wheel_forces(f_n, self._history[1], self._history[0] == dt, self.contact.law == LAW_HERTZ)

    # ------------------------------------------------------------------ one step
    def step(self) -> tuple:
        """The next step of the schedule, converged and committed: (ContactState, iterations).

        Advances ``t`` to the step's end; ``status`` becomes FINISHED after the last step and
        FAILED when a step raises (ConvergenceError: the forces did not converge; RailInterfaceError:
        the contact left the rail interface; a subsystem's error, e.g. a node of the twin lost).
        """
        if self.state is None:
            raise RuntimeError("StaggeredTimeMarching.step: static_start() comes first")
        if self.status != RUNNING:
            raise RuntimeError(f"StaggeredTimeMarching.step: no step to take, the run is {self.status}")
        t_next, dt, checkpoint, sample_t = self._times[self._next]
        try:
            state, iterations = self._advance(self.n_steps + 1, t_next, dt)
        except BaseException:
            self.status = FAILED
            raise
        self._next += 1
        self.n_steps += 1
        self.n_iterations += iterations
        self.t, self.dt, self.at_checkpoint = t_next, dt, checkpoint
        self.sample_t_s = None if math.isnan(sample_t) else sample_t
        if self._next == len(self._times):
            self.status = FINISHED
        return state, iterations

    def iteration_controls(self) -> IterationControls:
        """When a step's iteration stops (kernel_packs.IterationControls): the forces' largest change
        at convergence, solver.tolerance times the static start's force scale (N), the most
        evaluations and the Newton sweeps; made again only when the force scale changed."""
        tol = self.solver.tolerance * self.force_scale_N
        if self._controls is None or self._controls.tolerance_N != tol:
            self._controls = IterationControls(tol, self.solver.max_iterations, NEWTON_SWEEPS)
        return self._controls

    def _advance(self, step: int, t_next: float, dt: float) -> tuple:
        """Converged step number ``step`` of size dt (s) to t_next (s); returns (ContactState, iterations)."""
        forces = self._predicted_forces(dt)
        # Contact points of the previous step, carried along with their wheels (all wheels move alike).
        last = self.state
        shift = step_travel_m(self.vehicle.speed_mps, self.vehicle.acceleration_mps2, self.t, dt)
        points = ContactPoints(last.point_x_m + shift, last.point_wheel, last.shares())
        controls = self.iteration_controls()
        result, x_w = self.path.iterate(step, t_next, dt, forces, points, controls)
        check_step_outcome(result, step, t_next, dt, controls.tolerance_N, self.solver.max_iterations,
                           self.vehicle.wheel_ids, x_w)
        self._history = (dt, self.state.wheel_force_N)
        self.state = ContactState(result.forces_N, result.point_x_m, result.point_force_N, result.point_wheel,
                                  result.point_compression_m, result.point_share)
        return self.state, int(result.iterations)

    # ------------------------------------------------------------------ the time loop
    def run(self, listeners: Iterable[RunListener] = (), stop_requested: Callable[[], bool] = lambda: False,
            progress: Callable[["StaggeredTimeMarching"], None] | None = None) -> str | None:
        """The run: static start, then every step of the schedule (the one time loop of the
        in-process runner, the twin's coordinator, the tests and the benchmarks).

        ``listeners`` get ``on_sample(t)`` for the static state and at every sensor sample
        instant, ``on_step(t, dt, state, iterations)`` after every committed step, in their
        order. After every coarse step ``progress(self)`` is called (when given) and then
        ``stop_requested()``: when it is true the run stops there. Returns None when the run
        reached the end of its schedule, else why not (a ConvergenceError's message, or
        INTERRUPTED); any other error (a node of the twin lost) propagates.
        """
        listeners = list(listeners)
        try:
            self.static_start()
        except ConvergenceError as exc:
            self.status = FAILED
            return str(exc)
        for listener in listeners:
            listener.on_sample(self.t)
        while self.status == RUNNING:
            try:
                state, iterations = self.step()
            except ConvergenceError as exc:
                return str(exc)
            for listener in listeners:
                listener.on_step(self.t, self.dt, state, iterations)
            if self.sample_t_s is not None:
                for listener in listeners:
                    listener.on_sample(self.sample_t_s)
            if self.at_checkpoint:
                if progress is not None:
                    progress(self)
                if stop_requested():
                    return INTERRUPTED
        return None
