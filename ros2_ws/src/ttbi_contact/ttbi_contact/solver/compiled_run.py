"""A whole run's steps as one compiled loop, for runs that only need the deck accelerations.

:meth:`ttbi_contact.solver.stm.StaggeredTimeMarching.run` takes one step at a time: on the
compiled path (step_paths.CompiledPath) each step is one call of compiled_step.compiled_step,
and the Python around it (the force predictor, the contact points carried along, the outcome's
check, the models' commits, the recorder) costs about a quarter of a run (BENCHMARKS.md). Runs
that keep nothing but the accelerations at the sensor stations (the RSSI finder's twin runs, a
study's passes) take every step of the schedule here instead, in one call of :func:`run_steps`,
which does what the solver's step does (paper section 3.1, docs/design.md "One time step"), in
the same order and with the same kernels:

1. the predicted wheel forces: 2 f_n - f_(n-1) where the last two steps had the same size, kept
   >= 0 for Hertz contact, else f_n (compiled_step.predicted_wheel_forces, as the solver's step);
2. the last step's contact points carried along with their wheels by the step's travel
   (ttbi_vehicle.longitudinal_motion.step_travel_m: (v0 + a (t + dt/2)) dt);
3. the converged and committed step (compiled_step._step, the kernel of compiled_step.compiled_step,
   with the interface block of the last step of the same size, as CompiledPath keeps it);
4. at a sensor sample instant, the deck accelerations at the stations from the committed
   track-bridge state (TrackBridgeModel.sensor_readings: a[station DOF], 0 at a station without one).

So the accelerations are those of the step-by-step run to the bit (tests/test_compiled_run.py
holds them equal on both decks, one and three cars, with and without an RSSI, at constant
speed and braking). A step that fails stops the loop; the caller then runs the solver's own
steps, which report why (runner.deck_accelerations).
"""

from __future__ import annotations

import math

from numba import njit

from ttbi_bridge.track_bridge_model import InterfaceBlock, TrackKernelInputs
from ttbi_common.newmark import StateArrays
from ttbi_vehicle.vehicle_model import VehicleKernelInputs

from ..mechanics.kernel_packs import ContactInputs, ContactPoints, IterationControls, unpack_as
from .compiled_step import _step, predicted_wheel_forces


@njit(cache=True)
def run_steps(vehicle_0, vehicle_1, track_0, track_1, vehicle_state, track_state, interface_0, interface_1,
              t_start_s, t_next_s, size_index, dt_s, sample_t_s, contact, forces_N, point_x_m, point_wheel,
              point_share, controls, hertz, station_read, station_free, acc_out):
    """Every step of a schedule (t_next_s: each step's end, s; size_index: 0 or 1, which of the
    two step sizes dt_s (s) it has; sample_t_s: its sample instant or NaN) from the static start
    at t_start_s, as the module doc says.

    ``vehicle_k``, ``track_k``, ``interface_k``: the subsystems' kernel inputs and the last
    interface block for step size dt_s[k] (plain tuples, as compiled_step.compiled_step takes
    them; the same twice where the schedule has one size). The states, the contact state
    (forces_N, the points' x, wheel and share) and ``controls`` (kernel_packs.IterationControls)
    are the static start's. ``hertz``: the predicted forces are kept >= 0. The deck
    accelerations of the k-th sample after the static start go into acc_out[k + 1]
    (m/s^2, samples x stations; row 0 is the caller's).

    Returns (the number of steps taken, the iterations of the first failed step or 1, the
    committed vehicle and track-bridge states): all steps were taken where the first equals
    t_next_s.size."""
    vehicles = (unpack_as(VehicleKernelInputs, vehicle_0), unpack_as(VehicleKernelInputs, vehicle_1))
    tracks = (unpack_as(TrackKernelInputs, track_0), unpack_as(TrackKernelInputs, track_1))
    last_0 = unpack_as(InterfaceBlock, interface_0)
    last_1 = unpack_as(InterfaceBlock, interface_1)
    vs = unpack_as(StateArrays, vehicle_state)
    ts = unpack_as(StateArrays, track_state)
    contact = unpack_as(ContactInputs, contact)
    controls = unpack_as(IterationControls, controls)
    v0, a0 = contact.speed_mps, contact.acceleration_mps2
    t = t_start_s
    history_dt = math.nan          # no step before the first: its forces are the static ones
    history_forces = forces_N
    sample = 1
    for i in range(t_next_s.size):
        k = size_index[i]
        dt = dt_s[k]
        t_next = t_next_s[i]
        # 1. the predicted forces
        predicted = predicted_wheel_forces(forces_N, history_forces, history_dt == dt, hertz)
        # 2. the last step's contact points carried along with their wheels
        shift = (v0 + a0 * (t + 0.5 * dt)) * dt
        points = ContactPoints(point_x_m + shift, point_wheel, point_share)
        # 3. the converged, committed step
        last = last_0 if k == 0 else last_1
        done = _step(vehicles[k], vs, tracks[k], ts, dt, t_next, contact, predicted, points, controls, last)
        if k == 0:
            last_0 = done.interface
        else:
            last_1 = done.interface
        result = done.contact
        if result.iterations <= 0:
            return i, result.iterations, vs, ts
        vs, ts = done.vehicle, done.track
        history_dt, history_forces = dt, forces_N
        forces_N, point_x_m, point_wheel, point_share = (result.forces_N, result.point_x_m, result.point_wheel,
                                                          result.point_share)
        t = t_next
        # 4. the deck accelerations at a sample instant
        if not math.isnan(sample_t_s[i]):
            acc = ts.a[station_read] * station_free
            for j in range(acc.size):
                acc_out[sample, j] = acc[j]
            sample += 1
    return t_next_s.size, 1, vs, ts
