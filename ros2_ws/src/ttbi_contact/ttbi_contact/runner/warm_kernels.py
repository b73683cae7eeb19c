"""Compile the numba kernels into their cache once, before anything is timed or waited for.

    python -m ttbi_contact.runner.warm_kernels        (scripts/setup.sh runs it when a kernel changed)

The STM iteration and its helpers are compiled (numba, ``cache=True``) on first use; on a
fresh machine that takes about half a minute on this 2-core VM. A node of the twin that compiled
them inside its first service call would miss the coordinator's call timeout, and the first
case of a study would carry the cost, so setup compiles them here: it runs the code paths that
use them (static start, coarse steps, then fine steps with wide detection zones over the RSSI
of the default scenario, once as one compiled call per step and once through the subsystems'
methods, a few steps of a train longer than its modelled track on each path, and the figure-6
contact path, and the default scenario's whole run in one compiled loop, as the RSSI finder's
twin runs take it) with the argument types of the real runs;
the twin's nodes call the same functions with the same types. The cache lives in
``NUMBA_CACHE_DIR`` (scripts/env.sh: ``.venv/numba-cache``).

Loading the kernels from the cache still takes a while (about 1.5 s for the coordinator's, on
an idle machine), so every node of the twin also runs its kernels once before it answers the
handshake: :func:`throw_away_steps` is the coordinator's.
"""

from __future__ import annotations

import copy
import sys
import time

import numpy as np


def warm() -> int:
    """Run the kernels' code paths once; returns the number of steps taken."""
    from ..mechanics.multipoint import actual_centre_path
    from ..mechanics.irregularity import RSSI, RailProfile
    from ..mechanics.rigid_wheel_path import RigidWheelPathProfile, tabulate_centre_path

    steps = 0
    from ..solver.step_paths import STEP_COMPILED, STEP_METHODS, STEP_SPLIT

    # the in-process step (compiled_step.py), the twin coordinator's split kernels, the method path
    for path in (STEP_COMPILED, STEP_SPLIT, STEP_METHODS):
        steps += _default_steps_into_the_rssi(path)
        steps += _long_train_steps(path)
    steps += _compiled_run_of_the_default_scenario()
    rssi = RSSI(position_m=0.0, length_m=0.060, amplitude_m=-0.0015)
    actual_centre_path(np.array([-0.01, 0.0]), rssi.height_m, 0.45, 0.06, 1e-4)
    # The rigid-wheel path table of contact.search: rigid_wheel_path (its run uses the kernels above),
    # and that profile's heights (its tables come as a plain tuple, RailProfile's as ProfileTables).
    tabulate_centre_path(rssi, 0.45, 0.06, 1e-4, 1e-3)
    RigidWheelPathProfile(RailProfile([rssi]), 0.45, 0.06, 1e-4, 1e-3).height_m(np.array([-0.01, 0.0]))
    return steps


def _default_steps_into_the_rssi(path: str) -> int:
    """Steps of the default scenario's schedule on the step path ``path`` (step_paths) until five
    of them had a wheel on a wide detection zone."""
    from .simulation import load_simulation

    sim = load_simulation(None, path)
    stm = sim.stm
    stm.static_start()
    wide_steps = 0
    while wide_steps < 5:
        stm.step()
        wide_steps += bool(np.any(sim.contact.near_rssi(sim.vehicle.wheel_positions_m(stm.t))))
        if stm.n_steps > 2000:
            raise RuntimeError("warm_kernels: no wheel reached the default scenario's RSSI in 2000 steps")
    sim.track_bridge.sensor_readings(stm.t)
    return stm.n_steps


def _compiled_run_of_the_default_scenario() -> int:
    """The default scenario's whole run in one compiled loop (solver.compiled_run: coarse and fine
    steps, as the RSSI finder's twin runs take them)."""
    from .deck_accelerations import run_deck_accelerations
    from .simulation import load_simulation

    sim = load_simulation(None)
    run_deck_accelerations(sim)
    return sim.stm.schedule.n_steps


def _long_train_steps(path: str) -> int:
    """A few steps of the default scenario with two cars on 10 m of approach and exit: the
    second car on the foundation beyond the modelled track (ttbi_bridge.track_foundation)."""
    from ttbi_common.scenario import load_scenario_file

    from .simulation import build_simulation, resolve_scenario

    data = load_scenario_file(resolve_scenario(None))
    data["vehicle"]["number_of_cars"] = 2
    data["track"]["approach_length_m"] = data["track"]["exit_length_m"] = 10.0
    stm = build_simulation(data, path).stm
    stm.static_start()
    for _ in range(5):
        stm.step()
    return stm.n_steps


def throw_away_steps(sim) -> float:
    """The twin coordinator's kernels (the STM iteration and the contact search, through the
    subsystems' methods as with the nodes' proxies) loaded and run once, on a copy of its
    simulation: the static start, a coarse and a fine step. Returns the simulated time (s)."""
    from ..solver.schedule import fixed_steps
    from ..solver.step_paths import STEP_METHODS

    sim = copy.deepcopy(sim)
    stm = sim.marching(STEP_METHODS, fixed_steps([sim.solver.coarse_step_s, sim.solver.fine_step_s]))
    stm.static_start()
    while stm.status == "running":
        stm.step()
    sim.track_bridge.sensor_readings(stm.t)
    sim.vehicle.body_accelerations_mps2(stm.t)
    return stm.t


def main() -> int:
    t0 = time.perf_counter()
    steps = warm()
    print(f"numba kernels ready ({steps} steps of the default scenario, {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
