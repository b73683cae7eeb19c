"""The ways one STM step is taken (paper section 3.1; stm.py derives the iteration).

The STM solver (stm.StaggeredTimeMarching) picks one of them once, when it is built
(:func:`choose_step_path`):

- ``CompiledPath`` (``STEP_COMPILED``): both subsystems are this process's models
  (subsystems.CompiledVehicle, CompiledTrackBridge): the whole step is one compiled call of the
  same kernels (compiled_step.py);
- ``MethodPath`` (``STEP_METHODS``): through the subsystems' methods (subsystems.VehicleSubsystem,
  TrackBridgeSubsystem): both tentative steps under the predicted forces, the compiled iteration
  on their affine responses (stm_iteration.iterate_step), then both commits;
- ``OverlappedPath`` (``STEP_OVERLAPPED``): the method path for subsystems behind services
  (subsystems.RemoteVehicle, RemoteTrackBridge: the twin's ROS 2 proxies), whose tentative
  steps are asked for together and answered in parallel;
- ``SplitCompiledPath`` (``STEP_SPLIT``): the compiled step's kernels for subsystems behind
  services, in two compiled calls around the exchange (compiled_step.prepare_exchange, then
  compiled_step.iterate_exchanged), so that the only Python of a step is the exchange; both
  tentative steps asked for together as on the overlapped path (the twin's coordinator);
- ``PrescribedPath``: prescribed forces (contact kind ``prescribed``, the moving force) take no
  iteration: the forces at the wheels' positions are committed. It is the path of every
  scenario with prescribed contact, whatever was asked for.

Every path has the one method the solver calls, ``iterate(step, t_next, dt, forces, points,
controls)``, which takes the step and returns its outcome (kernel_packs.IterationResult) and the
wheel positions; the solver (stm.py) checks it (stm.check_step_outcome) and keeps it.
"""

from __future__ import annotations

import numpy as np

from ttbi_bridge.track_bridge_model import NO_INTERFACE, InterfaceBlock
from ttbi_common.newmark import plain_tuples

from dataclasses import dataclass

from ..mechanics.kernel_packs import (ContactInputs, ContactPoints, IterationControls, IterationResult, Predictions,
                                     ProfileTables, StepResult, unpack_as)
from .compiled_step import compiled_step, iterate_exchanged, prepare_exchange
from .stm_iteration import foundation_band, iterate_step, with_foundation
from .subsystems import (CompiledTrackBridge, CompiledVehicle, RemoteTrackBridge, RemoteVehicle,
                         TrackBridgeSubsystem, VehicleSubsystem)

__all__ = ["STEP_COMPILED", "STEP_METHODS", "STEP_OVERLAPPED", "STEP_SPLIT", "STEP_PRESCRIBED", "CompiledPath",
           "MethodPath", "OverlappedPath", "SplitCompiledPath", "PrescribedPath", "choose_step_path"]

STEP_COMPILED = "compiled"
STEP_METHODS = "methods"
STEP_OVERLAPPED = "overlapped"
STEP_SPLIT = "split"
STEP_PRESCRIBED = "prescribed"


def choose_step_path(vehicle: VehicleSubsystem, track: TrackBridgeSubsystem, contact, profile,
                     name: str | None = None):
    """The step path of a solver, once: prescribed forces take the prescribed path; otherwise
    ``name`` (STEP_COMPILED, STEP_METHODS, STEP_OVERLAPPED, STEP_SPLIT), or when None the
    compiled step for two in-process models, the split compiled one for two subsystems behind
    services, else the method path. A path the subsystems cannot take is a TypeError naming what they lack."""
    if contact.kind == "prescribed":
        return PrescribedPath(vehicle, track, contact)
    compiled = isinstance(vehicle, CompiledVehicle) and isinstance(track, CompiledTrackBridge)
    remote = isinstance(vehicle, RemoteVehicle) and isinstance(track, RemoteTrackBridge)
    if name is None:
        name = STEP_COMPILED if compiled else STEP_SPLIT if remote else STEP_METHODS
    if name == STEP_COMPILED and not compiled:
        raise TypeError("the compiled step needs two models of this process (subsystems.CompiledVehicle and "
                        f"CompiledTrackBridge), not {type(vehicle).__name__} and {type(track).__name__}")
    if name == STEP_OVERLAPPED and not remote:
        raise TypeError("the overlapped step needs two subsystems behind services (subsystems.RemoteVehicle and "
                        f"RemoteTrackBridge), not {type(vehicle).__name__} and {type(track).__name__}")
    paths = {STEP_COMPILED: CompiledPath, STEP_METHODS: MethodPath, STEP_OVERLAPPED: OverlappedPath,
             STEP_SPLIT: SplitCompiledPath}
    if name not in paths:
        raise ValueError(f"step path {name!r}: expected one of {sorted(paths)}")
    return paths[name](vehicle, track, contact, profile)


class PrescribedPath:
    """Prescribed wheel forces (a moving force): committed where the wheels are, no iteration."""

    name = STEP_PRESCRIBED

    def __init__(self, vehicle: VehicleSubsystem, track: TrackBridgeSubsystem, contact):
        self.vehicle = vehicle
        self.track = track
        self.contact = contact

    def iterate(self, step: int, t_next: float, dt: float, forces, points: ContactPoints,
                controls: IterationControls):
        """The committed step of size dt (s) to t_next (s) under the prescribed forces (the
        predicted ``forces``, ``points`` and ``controls`` are not needed): one evaluation, one
        contact point per wheel under its centre, carrying the whole of its force. Returns what
        MethodPath.iterate returns."""
        x_w = self.vehicle.wheel_positions_m(t_next)
        state = self.contact.evaluate(self.contact.zones(x_w), None, None)
        rail = self.track.rail_interface(np.zeros(0), state.point_x_m)
        loads = rail.load_vector(state.point_x_m, state.point_force_N)
        self.track.commit(step, dt, rail.dofs, loads)
        self.vehicle.commit(step, dt, state.wheel_force_N)
        n = state.point_x_m.size
        return IterationResult(1, state.wheel_force_N, loads, state.point_x_m, state.point_force_N, state.point_wheel,
                               np.zeros(n), np.ones(n), np.zeros(state.wheel_force_N.size)), x_w


class MethodPath:
    """The step through the subsystems' methods (module doc)."""

    name = STEP_METHODS

    def __init__(self, vehicle: VehicleSubsystem, track: TrackBridgeSubsystem, contact, profile):
        self.vehicle = vehicle
        self.track = track
        self.contact = contact
        self.profile = profile

    def predictions(self, step: int, dt: float, forces, interface_dofs, interface_loads):
        """Both subsystems' tentative steps under the predicted forces (stm.py, step 2)."""
        return (self.vehicle.predict(step, dt, forces),
                self.track.predict(step, dt, interface_dofs, interface_loads))

    def iterate(self, step: int, t_next: float, dt: float, forces, points: ContactPoints,
                controls: IterationControls):
        """Tentative steps under the predicted forces (N) at the last step's contact points, the
        compiled iteration on their affine responses, then both commits (when it converged).
        Returns (kernel_packs.IterationResult, wheel positions x m)."""
        x_w = self.vehicle.wheel_positions_m(t_next)
        zones = self.contact.zones(x_w)
        irregularity = self.profile.height_m(zones.samples)
        load = forces[points.wheel] * points.share
        rail = self.track.rail_interface(zones.samples, points.x_m)
        b_pred = rail.load_vector(points.x_m, load)
        y_pred, q_pred = self.predictions(step, dt, forces, rail.dofs, b_pred)
        D = self.vehicle.wheel_flexibility_m_per_N(dt)
        G = self.track.interface_flexibility(dt, rail.dofs)
        H = self.track.foundation_flexibility(x_w)
        if H.any():          # wheels beyond the modelled track: the foundation in series (stm_iteration)
            y_pred, D = with_foundation(y_pred, D, H, foundation_band(H), forces)
        result = iterate_step(zones.tables, irregularity, rail.tables,
                              Predictions(y_pred, forces.copy(), D, q_pred, b_pred, G), self.contact.kernel_law,
                              points, controls)
        if result.iterations > 0:
            # Step 3: both subsystems complete the step under the converged forces.
            self.vehicle.commit(step, dt, result.forces_N)
            self.track.commit(step, dt, rail.dofs, result.interface_loads_N)
        return result, x_w


class OverlappedPath(MethodPath):
    """The method path for subsystems behind services: both tentative steps go out together
    and are answered in parallel (ttbi_twin.ros_proxies)."""

    name = STEP_OVERLAPPED

    def predictions(self, step: int, dt: float, forces, interface_dofs, interface_loads):
        pending_vehicle = self.vehicle.predict_async(step, dt, forces)
        pending_track = self.track.predict_async(step, dt, interface_dofs, interface_loads)
        return pending_vehicle.result(), pending_track.result()


@dataclass
class _FixedFacts:
    """What SplitCompiledPath keeps per step size: the rail line (plain tuples), the rail
    flexibility and each DOF's row in it, the foundation of the wheels beyond the modelled track
    (plain tuples), the wheel flexibility D, and the last step's interface block (its DOFs and G,
    for the next step's predictor)."""

    line: tuple
    rail_flexibility: np.ndarray
    rail_position: np.ndarray
    foundation: tuple
    D: np.ndarray
    last_interface: InterfaceBlock


class SplitCompiledPath(MethodPath):
    """The compiled step's kernels around the exchange with the subsystems (module doc).

    The fixed facts come from the subsystems' step-size contexts (``step_context(dt)``: the
    models', or for the twin's proxies their local copies'): the rail line, the rail
    flexibility and each DOF's row in it, the foundation beyond the modelled track, the wheel
    flexibility D. Subsystems with
    ``predict_async`` are asked for both tentative steps at once; others one after the other.
    """

    name = STEP_SPLIT

    def __init__(self, vehicle: VehicleSubsystem, track: TrackBridgeSubsystem, contact, profile):
        super().__init__(vehicle, track, contact, profile)
        self._contact_arguments = plain_tuples(ContactInputs(
            vehicle.wheel_positions_m(0.0), vehicle.speed_mps, vehicle.acceleration_mps2, contact.zone_inputs,
            ProfileTables(*profile.kernel_tables()), contact.kernel_law))
        self._law = plain_tuples(contact.kernel_law)
        self._by_dt = {}         # dt -> _FixedFacts
        self._overlap = isinstance(vehicle, RemoteVehicle) and isinstance(track, RemoteTrackBridge)

    def _fixed(self, dt: float) -> _FixedFacts:
        fixed = self._by_dt.get(dt)
        if fixed is None:
            track = self.track.step_context(dt).kernel_inputs
            fixed = self._by_dt[dt] = _FixedFacts(plain_tuples(track.line), track.rail_flexibility, track.rail_position,
                                                  plain_tuples(track.foundation), self.vehicle.wheel_flexibility_m_per_N(dt),
                                                  NO_INTERFACE)
        return fixed

    def predictions(self, step: int, dt: float, forces, interface_dofs, interface_loads):
        if not self._overlap:
            return super().predictions(step, dt, forces, interface_dofs, interface_loads)
        # The track-bridge's first: its step is the longer one.
        pending_track = self.track.predict_async(step, dt, interface_dofs, interface_loads)
        pending_vehicle = self.vehicle.predict_async(step, dt, forces)
        return pending_vehicle.result(), pending_track.result()

    def iterate(self, step: int, t_next: float, dt: float, forces, points: ContactPoints,
                controls: IterationControls):
        """What MethodPath.iterate does and returns, its local parts compiled."""
        fixed = self._fixed(dt)
        plain_points = tuple(points)
        failed, zones, irregularity, interface, b_pred, G, H, band, wheel_x = prepare_exchange(
            fixed.line, fixed.rail_flexibility, fixed.rail_position, fixed.foundation, t_next, self._contact_arguments,
            forces, plain_points, tuple(fixed.last_interface))
        dofs = interface[0]
        if failed != 0:
            return IterationResult(failed, forces, b_pred, points.x_m, forces, points.wheel, points.x_m,
                                   points.share, forces), wheel_x
        fixed.last_interface = InterfaceBlock(dofs, G)
        y_pred, q_pred = self.predictions(step, dt, forces, dofs, b_pred)
        result = unpack_as(IterationResult, iterate_exchanged(
            zones, irregularity, interface, (y_pred, forces.copy(), fixed.D, q_pred, b_pred, G), H, band,
            self._law, plain_points, tuple(controls)))
        if result.iterations > 0:
            self.vehicle.commit(step, dt, result.forces_N)
            self.track.commit(step, dt, dofs, result.interface_loads_N)
        return result, wheel_x


class CompiledPath:
    """Both subsystems are this process's models: the whole step in one compiled call."""

    name = STEP_COMPILED

    def __init__(self, vehicle: CompiledVehicle, track: CompiledTrackBridge, contact, profile):
        self.vehicle = vehicle
        self.track = track
        self.contact = contact
        self.profile = profile
        self._contact_arguments = None   # kernel_packs.ContactInputs of the compiled step (plain), made on first use
        self._method_path = MethodPath(vehicle, track, contact, profile)

    def contact_arguments(self) -> tuple:
        """The vehicle's kinematics, zone rules, rail profile and contact law (fixed for a run),
        as the plain tuples of kernel_packs.ContactInputs."""
        if self._contact_arguments is None:
            c = self.contact
            self._contact_arguments = plain_tuples(ContactInputs(
                self.vehicle.wheel_positions_m(0.0), self.vehicle.speed_mps, self.vehicle.acceleration_mps2,
                c.zone_inputs, ProfileTables(*self.profile.kernel_tables()), c.kernel_law))
        return self._contact_arguments

    def iterate(self, step: int, t_next: float, dt: float, forces, points: ContactPoints,
                controls: IterationControls):
        """The step as one compiled call (compiled_step.compiled_step) from both models'
        step-size contexts (ttbi_vehicle.vehicle_model.VehicleStepContext,
        ttbi_bridge.track_bridge_model.TrackStepContext), committed into both models; returns
        what MethodPath.iterate returns. A vehicle without DOFs has no compiled step: its steps
        go through the methods."""
        vehicle = self.vehicle.step_context(dt)
        if vehicle.kernel_inputs is None:
            return self._method_path.iterate(step, t_next, dt, forces, points, controls)
        track = self.track.step_context(dt)
        done = unpack_as(StepResult, compiled_step(
            vehicle.kernel_arguments, tuple(self.vehicle.committed_state()), track.kernel_arguments,
            tuple(self.track.committed_state()), dt, t_next, self.contact_arguments(), forces, tuple(points),
            tuple(controls), tuple(track.last_interface)))
        track.last_interface = done.interface
        if done.contact.iterations > 0:
            self.vehicle.set_committed_state(*done.vehicle)
            self.track.set_committed_state(*done.track)
        return done.contact, done.wheel_x_m
