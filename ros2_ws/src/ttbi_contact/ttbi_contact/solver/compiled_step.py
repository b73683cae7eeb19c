"""One STM step of this process's own subsystems as a single compiled call (paper section 3.1).

:meth:`ttbi_contact.solver.stm.StaggeredTimeMarching.step` reaches the vehicle and the track-bridge
through their methods (ttbi_contact.solver.step_paths.MethodPath), so that either can be a proxy for a
ROS 2 node. When both are the models
of this process (ttbi_vehicle.VehicleModel, ttbi_bridge.TrackBridgeModel), the step runs here
instead, as one numba function: its arithmetic is a few hundred microseconds, and the two dozen
Python calls between its parts cost about as much again (BENCHMARKS.md). It calls the kernels
that the methods call, in the same order, so the two paths give the same numbers
(tests/test_compiled_step.py):

0. the wheel positions, detection zones (contact_model.zone_tables) and irregularity at their
   samples (irregularity.rail_profile_heights), as the step's start in
   StaggeredTimeMarching.step (this is step_paths.CompiledPath);
1. the rail interface under the detection zones and contact points
   (ttbi_bridge.rail_interface.interface_tables) and its loads under the predicted forces
   (add_point_loads), as TrackBridgeModel.rail_interface and RailInterface.load_vector;
2. the rail-interface flexibility G, sliced from the rail flexibility
   (ttbi_bridge.track_bridge_model.interface_block), as TrackBridgeModel.interface_flexibility,
   and the foundation's flexibility H under the wheels beyond the modelled track
   (ttbi_bridge.track_foundation.foundation_flexibility), as TrackBridgeModel.foundation_flexibility;
3. both tentative steps under the predicted forces (ttbi_common.newmark.dense_step and
   sparse_step), as VehicleModel.predict and TrackBridgeModel.predict, the wheels' with the
   foundation in series when there is one (stm_iteration.with_foundation);
4. the iteration to converged forces (stm_iteration.iterate_step);
5. both commits under the converged forces, reusing the predictor loads of step 3, and
   Newmark's update (newmark.newmark_update), as the models' ``commit``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ttbi_bridge.rail_interface import InterfaceTables, RailLine, add_point_loads, interface_tables
from ttbi_bridge.track_bridge_model import InterfaceBlock, TrackKernelInputs, interface_block
from ttbi_bridge.track_foundation import FoundationTable, foundation_flexibility
from ttbi_common.newmark import StateArrays, dense_step, newmark_update, sparse_step
from ttbi_vehicle.vehicle_model import VehicleKernelInputs

from ..mechanics.contact_model import zone_tables
from ..mechanics.irregularity import rail_profile_heights
from ..mechanics.kernel_packs import (NOT_RAIL_DOFS, OUTSIDE_INTERFACE, ContactInputs, ContactLaw, ContactPoints,
                                     IterationControls, IterationResult, Predictions, StepResult, ZoneTables,
                                     pack_as_plain, unpack_as)
from .stm_iteration import iterate_step, with_foundation

_NO_LOAD = np.zeros(0)


@njit(cache=True)
def predicted_wheel_forces(last_N, before_N, same_size, hertz):
    """The wheel forces a step's iteration starts from (N; docs/design.md "One time step", step 1):
    the linear extrapolation 2 f_n - f_(n-1) of the last two steps' forces ``last_N`` and
    ``before_N`` where they had this step's size (``same_size``), kept >= 0 for Hertz contact
    (``hertz``), else the last step's forces. StaggeredTimeMarching and solver.compiled_run
    both start their steps from it."""
    if not same_size:
        return last_N.copy()
    predicted = 2.0 * last_N - before_N
    return np.maximum(predicted, 0.0) if hertz else predicted


@njit(cache=True)
def compiled_step(vehicle, vehicle_state, track, track_state, dt, t_next, contact, forces, points, controls,
                  last_interface):
    """Converged and committed step of size dt (s) to t_next (s) from the committed states of
    both subsystems; the packs below come as plain tuples (ttbi_common.newmark.plain_tuples) and
    the kernel_packs.StepResult goes back as plain tuples too (kernel_packs.unpack_as makes the
    pack of it), which spares numba's dispatcher the NamedTuples (kernel_packs module doc).

    ``vehicle`` and ``track`` are the subsystems' kernel inputs for this dt
    (ttbi_vehicle.vehicle_model.VehicleKernelInputs, ttbi_bridge.track_bridge_model.TrackKernelInputs),
    the states their committed (u, v, a) (ttbi_common.newmark.StateArrays). ``contact``
    (kernel_packs.ContactInputs) holds the wheels' kinematics (x = x0 + v0 t + a t^2 / 2, m, m/s,
    m/s^2: VehicleModel.wheel_positions_m), the zone rules, the rail profile and the contact law. The
    iteration starts from the predicted wheel forces (N, StaggeredTimeMarching._predicted_forces)
    at the last step's contact points carried along with their wheels
    (kernel_packs.ContactPoints), and stops as ``controls`` (kernel_packs.IterationControls)
    say. ``last_interface`` is the interface block (DOFs and G) of the previous step of this dt
    (ttbi_bridge.track_bridge_model.InterfaceBlock; reused when the DOFs are the same).

    Returns a kernel_packs.StepResult; its contact.iterations is the number of evaluations, or
    NOT_CONVERGED, OUTSIDE_INTERFACE, NOT_RAIL_DOFS (the states returned are then the unchanged
    ones).
    """
    vehicle = unpack_as(VehicleKernelInputs, vehicle)
    track = unpack_as(TrackKernelInputs, track)
    vehicle_state = unpack_as(StateArrays, vehicle_state)
    track_state = unpack_as(StateArrays, track_state)
    contact = unpack_as(ContactInputs, contact)
    points = unpack_as(ContactPoints, points)
    controls = unpack_as(IterationControls, controls)
    last_interface = unpack_as(InterfaceBlock, last_interface)
    return pack_as_plain(_step(vehicle, vehicle_state, track, track_state, dt, t_next, contact, forces, points, controls,
                               last_interface))


@njit(cache=True)
def _prepare(track_line, rail_flexibility, rail_position, foundation, t_next, contact, forces, points,
             last_interface):
    """Steps 0-2 of the module doc: wheel positions, zones and irregularity, the rail interface
    and its predictor loads, G, the foundation's H. Returns (failed: 0 or OUTSIDE_INTERFACE or
    NOT_RAIL_DOFS, zones, irregularity, interface, b_pred, G, H, band: foundation_flexibility's, wheel_x)."""
    # 0. Wheel positions, detection zones and the irregularity at their samples. The positions as
    # VehicleModel.wheel_positions_m computes them (ttbi_vehicle.longitudinal_motion.travel_m, the
    # same operations in the same order, so both give the same bits).
    wheel_x = contact.wheel_x0_m + (contact.speed_mps * t_next + 0.5 * contact.acceleration_mps2 * t_next * t_next)
    zones = zone_tables(wheel_x, contact.zones)
    samples = zones.samples_m
    irregularity = np.empty(samples.size)
    rail_profile_heights(samples, contact.profile, irregularity)

    # 1. The rail interface and its loads under the predicted forces.
    interface = interface_tables(track_line, samples, points.x_m)
    dofs = interface.dofs
    b_pred = np.zeros(dofs.size)
    outside = add_point_loads(interface, points.x_m, forces[points.wheel] * points.share, 1.0, b_pred)
    failed = (OUTSIDE_INTERFACE if outside else 0)
    # 2. G on the interface DOFs (the last one if the DOFs did not change).
    G = interface_block(rail_flexibility, rail_position, dofs, last_interface.dofs, last_interface.G)
    if G.shape[0] != dofs.size:
        failed = NOT_RAIL_DOFS
    H, band = foundation_flexibility(foundation, wheel_x)
    return failed, zones, irregularity, interface, b_pred, G, H, band, wheel_x


@njit(cache=True)
def _step(vehicle, vehicle_state, track, track_state, dt, t_next, contact, forces, points, controls, last_interface):
    """compiled_step on its packs."""
    failed, zones, irregularity, interface, b_pred, G, H, band, wheel_x = _prepare(
        track.line, track.rail_flexibility, track.rail_position, track.foundation, t_next, contact, forces, points,
        last_interface)
    dofs = interface.dofs
    if failed != 0:
        unchanged = IterationResult(failed, forces, b_pred, points.x_m, forces, points.wheel, points.x_m,
                                    points.share, forces)
        return StepResult(unchanged, vehicle_state, track_state, last_interface, wheel_x)

    # 3. Both tentative steps under the predicted forces (predictor loads kept for step 5).
    vs, ts = vehicle_state, track_state
    v_predictor = np.empty(vs.u.size)
    y_pred = dense_step(vehicle.newmark, vs.u, vs.v, vs.a, v_predictor, False, vehicle.gravity_N, vehicle.wheel_dof,
                        forces)[vehicle.wheel_dof]
    t_predictor = np.empty(ts.u.size)
    q_pred = sparse_step(track.newmark, ts.u, ts.v, ts.a, t_predictor, False, _NO_LOAD, dofs, b_pred)[dofs]
    D = vehicle.D
    if band >= 0:
        y_pred, D = with_foundation(y_pred, D, H, band, forces)

    # 4. The iteration.
    result = iterate_step(zones, irregularity, interface, Predictions(y_pred, forces, D, q_pred, b_pred, G),
                          contact.law, points, controls)
    if result.iterations <= 0:
        return StepResult(result, vehicle_state, track_state, InterfaceBlock(dofs, G), wheel_x)

    # 5. Both commits under the converged forces.
    vn, tn = vehicle.newmark, track.newmark
    vu = dense_step(vn, vs.u, vs.v, vs.a, v_predictor, True, vehicle.gravity_N, vehicle.wheel_dof, result.forces_N)
    vv, va = newmark_update(vs.u, vs.v, vs.a, vu, vn.beta, vn.gamma, dt)
    tu = sparse_step(tn, ts.u, ts.v, ts.a, t_predictor, True, _NO_LOAD, dofs, result.interface_loads_N)
    tv, ta = newmark_update(ts.u, ts.v, ts.a, tu, tn.beta, tn.gamma, dt)
    return StepResult(result, StateArrays(vu, vv, va), StateArrays(tu, tv, ta), InterfaceBlock(dofs, G), wheel_x)


# ---------------------------------------------------------------------------- the step split at the exchange
# For subsystems behind services (the twin's coordinator: step_paths.SplitCompiledPath) the step
# is the same kernels in two compiled calls around the exchange of step 3: what the tentative
# steps need (steps 0-2), then the iteration (step 4); the commits travel with the next exchange.

@njit(cache=True)
def prepare_exchange(track_line, rail_flexibility, rail_position, foundation, t_next, contact, forces, points,
                     last_interface):
    """Steps 0-2 (``_prepare``) from plain tuples (``track_line``: a RailLine, ``foundation`` a
    FoundationTable, ``contact`` a ContactInputs, ``points`` ContactPoints, ``last_interface``
    an InterfaceBlock); returns (failed, zones, irregularity, interface, b_pred, G, H, band,
    wheel_x) with the packs as plain tuples."""
    failed, zones, irregularity, interface, b_pred, G, H, band, wheel_x = _prepare(
        unpack_as(RailLine, track_line), rail_flexibility, rail_position, unpack_as(FoundationTable, foundation),
        t_next, unpack_as(ContactInputs, contact), forces, unpack_as(ContactPoints, points),
        unpack_as(InterfaceBlock, last_interface))
    return failed, pack_as_plain(zones), irregularity, pack_as_plain(interface), b_pred, G, H, band, wheel_x


@njit(cache=True)
def iterate_exchanged(zones, irregularity, interface, predictions, H, band, law, points, controls):
    """Step 4 (stm_iteration.iterate_step) on the subsystems' answers, from plain tuples
    (kernel_packs.ZoneTables, InterfaceTables, Predictions, ContactLaw, ContactPoints,
    IterationControls), the foundation in series with the wheels when ``band`` >= 0 (step
    3's stm_iteration.with_foundation, with H and band from prepare_exchange); returns the
    kernel_packs.IterationResult as a plain tuple."""
    predictions = unpack_as(Predictions, predictions)
    if band >= 0:
        y_pred, D = with_foundation(predictions.wheel_disp_m, predictions.D, H, band, predictions.wheel_forces_N)
        predictions = Predictions(y_pred, predictions.wheel_forces_N, D, predictions.interface_disp,
                                  predictions.interface_loads_N, predictions.G)
    return pack_as_plain(iterate_step(unpack_as(ZoneTables, zones), irregularity, unpack_as(InterfaceTables, interface),
                                      predictions, unpack_as(ContactLaw, law),
                                      unpack_as(ContactPoints, points), unpack_as(IterationControls, controls)))
