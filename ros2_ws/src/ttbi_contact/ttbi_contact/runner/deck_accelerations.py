"""A run that keeps only the deck accelerations at the sensor stations, fast.

    run_deck_accelerations(sim) -> (sample times s, accelerations m/s^2 samples x stations)

The RSSI finder's twin runs and a study's passes read nothing of a run but its deck
accelerations. Where the run is this process's own models on the compiled step path
(step_paths.CompiledPath), its steps go through one compiled loop (solver.compiled_run); the
numbers are those of :func:`ttbi_contact.runner.in_process.run_simulation`'s
``sample_t_s`` and ``bridge_acc_mps2`` to the bit (tests/test_compiled_run.py). Any other run
(subsystems behind services, prescribed forces, a vehicle without DOFs, a schedule of more than two
step sizes), and one whose step fails in the loop, is run by run_simulation on a fresh build of
its scenario, which records (and reports) it as always.
"""

from __future__ import annotations

import numpy as np

from ..mechanics.hertz import LAW_HERTZ
from ..solver.compiled_run import run_steps
from ..solver.stm import ConvergenceError
from ..solver.step_paths import CompiledPath
from .in_process import run_simulation
from .simulation import Simulation, build_simulation


def run_deck_accelerations(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(sample times (s, n), deck accelerations (m/s^2, n x stations)) of the whole run of a
    freshly built ``sim`` (runner.simulation.build_simulation; the run leaves its models in their
    last committed state, its solver not to be stepped further). A run that fails returns what
    run_simulation recorded up to the failure, as run_simulation does."""
    if not _takes_compiled_run(sim):
        return _recorded_run(sim)
    stm = sim.stm
    try:
        stm.static_start()
    except ConvergenceError:
        return _recorded_run(build_simulation(sim.scenario))   # run_simulation reports it
    fast = _compiled_run(sim)
    return fast if fast is not None else _recorded_run(build_simulation(sim.scenario))


def _recorded_run(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    res = run_simulation(sim, None, write_bag=False)
    return (np.asarray(res.histories["sample_t_s"], dtype=float),
            np.asarray(res.histories["bridge_acc_mps2"], dtype=float))


def _step_sizes(sim: Simulation) -> list:
    """The schedule's step sizes (s), in the order they first come."""
    return list(dict.fromkeys(sim.stm.schedule.dt_s.tolist()))


def _takes_compiled_run(sim: Simulation) -> bool:
    """Whether solver.compiled_run can take the run (module doc)."""
    path = sim.stm.path
    sizes = _step_sizes(sim)
    return (isinstance(path, CompiledPath) and 1 <= len(sizes) <= 2
            and all(path.vehicle.step_context(dt).kernel_inputs is not None for dt in sizes))


def _compiled_run(sim: Simulation):
    """The steps after the static start through solver.compiled_run.run_steps; None where a step
    failed (the models' states are then left as the static start made them)."""
    stm = sim.stm
    path, schedule, tb = stm.path, stm.schedule, sim.track_bridge
    sizes = _step_sizes(sim)
    vehicles = [path.vehicle.step_context(dt) for dt in sizes]
    tracks = [path.track.step_context(dt) for dt in sizes]
    if len(sizes) == 1:                 # run_steps takes two sizes' inputs; the second unused
        vehicles, tracks = vehicles * 2, tracks * 2
    station_dof, station_free = tb.station_reading()
    sampled = ~np.isnan(schedule.sample_t_s)
    acc = np.empty((1 + int(np.count_nonzero(sampled)), station_dof.size))
    acc[0] = tb.sensor_readings(stm.t)["acc_mps2"]
    state = stm.state
    size_index = np.array([sizes.index(dt) for dt in schedule.dt_s.tolist()], dtype=np.int64)
    taken, _, vehicle_state, track_state = run_steps(
        vehicles[0].kernel_arguments, vehicles[1].kernel_arguments,
        tracks[0].kernel_arguments, tracks[1].kernel_arguments,
        tuple(path.vehicle.committed_state()), tuple(path.track.committed_state()),
        tuple(tracks[0].last_interface), tuple(tracks[1].last_interface),
        float(stm.t), np.ascontiguousarray(schedule.t_s, dtype=float), size_index, np.array(sizes, dtype=float),
        np.ascontiguousarray(schedule.sample_t_s, dtype=float), path.contact_arguments(),
        state.wheel_force_N, state.point_x_m, state.point_wheel, state.shares(), tuple(stm.iteration_controls()),
        stm.contact.law == LAW_HERTZ, station_dof, station_free, acc)
    if taken < schedule.n_steps:
        return None
    path.vehicle.set_committed_state(*vehicle_state)
    path.track.set_committed_state(*track_state)
    return np.concatenate(([stm.t], schedule.sample_t_s[sampled])), acc
