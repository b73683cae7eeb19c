"""One STM step of this process's own subsystems as a single compiled call (paper section 3.1).

:meth:`ttbi_contact.stm.StaggeredTimeMarching.step` reaches the vehicle and the track-bridge
through their methods, so that either can be a proxy for a ROS 2 node. When both are the models
of this process (ttbi_vehicle.VehicleModel, ttbi_bridge.TrackBridgeModel), the step runs here
instead, as one numba function: its arithmetic is a few hundred microseconds, and the two dozen
Python calls between its parts cost about as much again (BENCHMARKS.md). It calls the kernels
that the methods call, in the same order, so the two paths give the same numbers
(tests/test_compiled_step.py):

0. the wheel positions, detection zones (contact_model.zone_tables) and irregularity at their
   samples (irregularity.rail_profile_heights), as the step's start in
   StaggeredTimeMarching.step;
1. the rail interface under the detection zones and contact points
   (ttbi_bridge.rail_interface.interface_tables) and its loads under the predicted forces
   (add_point_loads), as TrackBridgeModel.rail_interface and RailInterface.load_vector;
2. the rail-interface flexibility G, sliced from the rail flexibility
   (ttbi_bridge.track_bridge_model.interface_block), as TrackBridgeModel.interface_flexibility;
3. both tentative steps under the predicted forces (ttbi_common.newmark.dense_step and
   sparse_step), as VehicleModel.predict and TrackBridgeModel.predict;
4. the iteration to converged forces (stm_iteration.iterate_step);
5. both commits under the converged forces, reusing the predictor loads of step 3, and
   Newmark's update (newmark.newmark_update), as the models' ``commit``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ttbi_bridge.rail_interface import add_point_loads, interface_tables
from ttbi_bridge.track_bridge_model import interface_block
from ttbi_common.newmark import dense_step, newmark_update, sparse_step

from .contact_model import zone_tables
from .irregularity import rail_profile_heights
from .stm_iteration import OUTSIDE_INTERFACE, iterate_step

NOT_RAIL_DOFS = -3      # an interface DOF that is not a rail DOF (a broken rail line table)

_NO_LOAD = np.zeros(0)


@njit(cache=True)
def compiled_step(vehicle, vehicle_u, vehicle_v, vehicle_a, track, track_u, track_v, track_a, dt, t_next,
                  wheel_x0, speed, zone_rules, profile,
                  law, radius, hertz_G, linear_k,
                  forces, point_x, point_wheel, point_share,
                  tolerance, max_iterations, newton_sweeps, last_dofs, last_G):
    """Converged and committed step of size dt (s) to t_next (s) from the committed states of
    both subsystems.

    ``vehicle`` and ``track`` are the subsystems' ``compiled_step_inputs(dt)``; the states are
    (u, v, a) of each integrator. The wheels are at wheel_x0 + speed t (m, m/s:
    VehicleModel.wheel_positions_m); ``zone_rules`` are WheelRailContact.zone_inputs, ``profile``
    RailProfile.kernel_tables(); the contact law and iteration parameters as for
    stm_iteration.iterate_step. The iteration starts from the predicted wheel forces (N,
    StaggeredTimeMarching._predicted_forces) at the last step's contact points carried along
    with their wheels (x m, wheel, share of the wheel's force). ``last_dofs`` and ``last_G`` are the interface DOFs and G of the previous
    call with this dt (reused when the DOFs are the same).

    Returns (iterations, forces N, point x m, point force N, point wheel, point compression m,
    point share, residual N, vehicle (u, v, a), track (u, v, a), interface DOFs, G, wheel x m);
    iterations is the number of evaluations, or NOT_CONVERGED, OUTSIDE_INTERFACE, NOT_RAIL_DOFS
    (the states returned are then the unchanged ones).
    """
    # 0. Wheel positions, detection zones and the irregularity at their samples.
    wheel_x = wheel_x0 + speed * t_next
    rssi_start, rssi_end, wide_half_width, narrow_offsets, wide_offsets = zone_rules
    bounds, xi, single, samples = zone_tables(wheel_x, rssi_start, rssi_end, wide_half_width, narrow_offsets,
                                              wide_offsets)
    irregularity = np.empty(samples.size)
    rail_profile_heights(samples, profile, irregularity)

    (v_matrices, v_coefficients, v_factor, v_beta, v_gamma, gravity, wheel_dof, D) = vehicle
    (t_matrices, t_coefficients, t_factor, t_beta, t_gamma, rail_flexibility, rail_position, node_x, lengths,
     phi, element_dofs, line_start, line_end) = track
    M, C = v_matrices
    m_data, m_indices, m_indptr, c_data, c_indices, c_indptr = t_matrices
    forward_rows, backward_rows, inverse_diagonal, inverse_diagonal_reversed = t_factor
    (inverse,) = v_factor

    # 1. The rail interface and its loads under the predicted forces.
    dofs, element_x0, element_length, element_phi, element_local, sample_local, sample_N = interface_tables(
        node_x, lengths, phi, element_dofs, samples, point_x)
    b_pred = np.zeros(dofs.size)
    outside = add_point_loads(element_x0, element_length, element_phi, element_local, line_start, line_end,
                              point_x, forces[point_wheel] * point_share, 1.0, b_pred)
    failed = (OUTSIDE_INTERFACE if outside else 0)
    # 2. G on the interface DOFs (the last one if the DOFs did not change).
    G = interface_block(rail_flexibility, rail_position, dofs, last_dofs, last_G)
    if G.shape[0] != dofs.size:
        failed = NOT_RAIL_DOFS
    if failed != 0:
        return (failed, forces, point_x, forces, point_wheel, point_x, point_share, forces,
                vehicle_u, vehicle_v, vehicle_a, track_u, track_v, track_a, last_dofs, last_G, wheel_x)

    # 3. Both tentative steps under the predicted forces (predictor loads kept for step 5).
    v_predictor = np.empty(vehicle_u.size)
    y_pred = dense_step(M, C, vehicle_u, vehicle_v, vehicle_a, v_coefficients, v_predictor, False, inverse,
                        gravity, wheel_dof, forces)[wheel_dof]
    t_predictor = np.empty(track_u.size)
    q_pred = sparse_step(m_data, m_indices, m_indptr, c_data, c_indices, c_indptr, track_u, track_v, track_a,
                         t_coefficients, t_predictor, False, forward_rows, backward_rows, inverse_diagonal,
                         inverse_diagonal_reversed, _NO_LOAD, dofs, b_pred)[dofs]

    # 4. The iteration.
    (iterations, converged, b, new_x, new_force, new_wheel, new_compression, new_share, residual) = iterate_step(
        bounds, xi, single, wheel_x, irregularity,
        sample_local, sample_N, element_x0, element_length, element_phi, element_local, line_start, line_end,
        y_pred, forces, D, q_pred, b_pred, G,
        law, radius, hertz_G, linear_k,
        forces, point_x, point_wheel, point_share,
        tolerance, max_iterations, newton_sweeps)
    if iterations <= 0:
        return (iterations, converged, new_x, new_force, new_wheel, new_compression, new_share, residual,
                vehicle_u, vehicle_v, vehicle_a, track_u, track_v, track_a, dofs, G, wheel_x)

    # 5. Both commits under the converged forces.
    vu = dense_step(M, C, vehicle_u, vehicle_v, vehicle_a, v_coefficients, v_predictor, True, inverse, gravity,
                    wheel_dof, converged)
    vv, va = newmark_update(vehicle_u, vehicle_v, vehicle_a, vu, v_beta, v_gamma, dt)
    tu = sparse_step(m_data, m_indices, m_indptr, c_data, c_indices, c_indptr, track_u, track_v, track_a,
                     t_coefficients, t_predictor, True, forward_rows, backward_rows, inverse_diagonal,
                     inverse_diagonal_reversed, _NO_LOAD, dofs, b)
    tv, ta = newmark_update(track_u, track_v, track_a, tu, t_beta, t_gamma, dt)
    return (iterations, converged, new_x, new_force, new_wheel, new_compression, new_share, residual,
            vu, vv, va, tu, tv, ta, dofs, G, wheel_x)
