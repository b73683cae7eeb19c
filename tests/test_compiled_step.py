"""The compiled in-process step (ttbi_contact.solver.compiled_step) equals the step through the
subsystems' methods, which the twin takes with its ROS 2 proxies.

Both run the same kernels in the same order, so they agree to round-off. The tests march two
copies of a scenario side by side, one each way, through coarse steps and the fine steps over
the RSSI where the wide detection zones and contact loss come in, and compare after
every step. Tolerance: 1e-9 of the largest value (the only differences allowed are those of
a different summation order in the compiled loops, ~1e-15).
"""

import numpy as np
import pytest

from ttbi_common.scenario import load_scenario_file
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_contact.solver.step_paths import STEP_COMPILED, STEP_METHODS, CompiledPath, MethodPath

pytestmark = [pytest.mark.physics]


def _march_both(scenario, n_coarse_max, contact=None):
    """Yield (step, dt, compiled sim, method sim, compiled result, method result) per step of
    the first ``n_coarse_max`` coarse steps of the run's schedule, each solver stepping itself;
    ``scenario``: a bundled name (None: the default) or the scenario's mapping; ``contact``:
    keys set in the scenario's contact section (the ablation's options)."""
    data = scenario if isinstance(scenario, dict) else load_scenario_file(resolve_scenario(scenario))
    if contact is not None:
        data.setdefault("contact", {}).update(contact)
    sims = [build_simulation(data, path) for path in (STEP_COMPILED, STEP_METHODS)]
    a, b = (sim.stm for sim in sims)
    assert isinstance(a.path, CompiledPath) and type(b.path) is MethodPath
    a.static_start()
    b.static_start()
    coarse_steps = 0
    while a.status == "running" and coarse_steps < n_coarse_max:
        results = a.step(), b.step()
        assert (b.n_steps, b.t, b.dt) == (a.n_steps, a.t, a.dt)
        yield a.n_steps, a.dt, sims[0], sims[1], *results
        coarse_steps += a.at_checkpoint


def _relative(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300)


def test_the_default_scenario_takes_the_compiled_path_and_a_proxy_does_not():
    sim = build_simulation(load_scenario_file(resolve_scenario(None)))
    assert isinstance(sim.stm.path, CompiledPath)

    class MethodsOnly:
        """A subsystem seen only through its STM methods, as a ROS 2 proxy is."""

        def __init__(self, model):
            self._model = model

        def __getattr__(self, name):
            if name in ("step_context", "compiled_step_inputs", "committed_state", "set_committed_state"):
                raise AttributeError(name)
            return getattr(self._model, name)

    stm = sim.marching(track_bridge=MethodsOnly(sim.track_bridge))
    assert type(stm.path) is MethodPath
    with pytest.raises(TypeError, match="the compiled step needs two models of this process"):
        sim.marching(STEP_COMPILED, track_bridge=MethodsOnly(sim.track_bridge))


def _assert_same_step(step, sa, sb, state_a, it_a, state_b, it_b):
    """Step ``step`` of the compiled (a) and the method (b) path gave the same iterations,
    forces and contact points (forces to 1e-9 relative, positions to 1e-12 m) and the same
    committed states of both subsystems (1e-9 relative)."""
    assert it_a == it_b, f"step {step}: iterations {it_a} (compiled) and {it_b} (methods)"
    assert _relative(state_a.wheel_force_N, state_b.wheel_force_N) <= 1e-9, f"step {step}"
    np.testing.assert_array_equal(state_a.point_wheel, state_b.point_wheel)
    assert np.max(np.abs(state_a.point_x_m - state_b.point_x_m)) <= 1e-12
    for name in ("u", "v", "a"):
        assert _relative(getattr(sa.track_bridge.integrator.state, name),
                         getattr(sb.track_bridge.integrator.state, name)) <= 1e-9, f"step {step}: track {name}"
        assert _relative(getattr(sa.vehicle.integrator.state, name),
                         getattr(sb.vehicle.integrator.state, name)) <= 1e-9, f"step {step}: vehicle {name}"


def test_compiled_step_equals_the_method_step_through_the_rssi():
    """Default scenario for 0.165 s: 300 coarse steps, then the first wheels' fine steps over the
    RSSI on wide detection zones, where the leading wheel loses contact in the cavity."""
    fine_steps = 0
    lost = 0
    for step, dt, sa, sb, (state_a, it_a), (state_b, it_b) in _march_both(None, 330):
        _assert_same_step(step, sa, sb, state_a, it_a, state_b, it_b)
        fine_steps += dt < sa.solver.coarse_step_s
        lost += int(np.min(state_a.wheel_force_N) == 0.0)
    assert fine_steps >= 100, "the comparison did not reach the fine steps over the RSSI"
    assert lost > 0, "no wheel lost contact in the comparison (the RSSI was not reached)"


def test_compiled_step_equals_the_method_step_for_a_braking_train():
    """The default scenario braking at 3 m/s^2 (vehicle.acceleration_mps2) through the RSSI: the
    compiled step's wheel positions (x0 + v0 t + a t^2 / 2 in the kernel) are the vehicle model's,
    and the contact with them, both ways."""
    data = load_scenario_file(resolve_scenario(None))
    data["vehicle"]["acceleration_mps2"] = -3.0
    fine_steps = 0
    for step, dt, sa, sb, (state_a, it_a), (state_b, it_b) in _march_both(data, 330):
        _assert_same_step(step, sa, sb, state_a, it_a, state_b, it_b)
        fine_steps += dt < sa.solver.coarse_step_s
    assert fine_steps >= 100, "the comparison did not reach the fine steps over the RSSI"
    assert sa.vehicle.acceleration_mps2 == -3.0


@pytest.mark.parametrize("contact", [{"law": "linearised_hertz"}, {"search": "rigid_wheel_path"}])
def test_compiled_step_equals_the_method_step_for_the_ablation_options(contact):
    """The contact-model ablation's law and search (tests/test_contact_ablation.py) through
    the RSSI both ways: the linearised law pulls the leading wheel in the cavity (tension, no
    separation), the single point follows the rigid wheel's path (one point per wheel)."""
    fine_steps = 0
    smallest = np.inf
    for step, dt, sa, sb, (state_a, it_a), (state_b, it_b) in _march_both(None, 330, contact):
        _assert_same_step(step, sa, sb, state_a, it_a, state_b, it_b)
        fine_steps += dt < sa.solver.coarse_step_s
        smallest = min(smallest, np.min(state_a.wheel_force_N))
        if "search" in contact:
            assert state_a.point_wheel.size == state_a.wheel_force_N.size        # one point per wheel
    assert fine_steps >= 100, "the comparison did not reach the fine steps over the RSSI"
    if "law" in contact:
        assert smallest < 0.0, "the linearised contact never pulled (the cavity was not reached)"


@pytest.mark.parametrize("scenario", ["sprung_mass_sinusoidal", "sprung_mass_biggs"])
def test_compiled_step_equals_the_method_step_for_the_sprung_mass(scenario):
    """A one-DOF vehicle on a bare Euler-Bernoulli beam: other argument shapes, same kernels."""
    steps = 0
    for step, dt, sa, sb, (state_a, it_a), (state_b, it_b) in _march_both(scenario, 400):
        assert it_a == it_b
        assert _relative(state_a.wheel_force_N, state_b.wheel_force_N) <= 1e-9, f"step {step}"
        assert _relative(sa.track_bridge.integrator.state.u, sb.track_bridge.integrator.state.u) <= 1e-9
        steps += 1
    assert steps >= 100


def test_compiled_step_equals_the_method_step_for_a_train_longer_than_the_modelled_track():
    """Six cars on the rule's track (ttbi_bridge.track_waves: 28.5 m of approach and exit): at
    the start cars 2 to 6 stand on the foundation beyond the modelled track or in its entry
    zone, and in 1.25 s the leading car crosses the bridge and its exit zone. Both ways through
    the foundation in series with the wheels (stm_iteration.with_foundation) and the handover
    shares in the rail interface."""
    data = load_scenario_file(resolve_scenario("paper_base_140kmh_smooth"))
    data["vehicle"]["number_of_cars"] = 6
    del data["track"]["approach_length_m"], data["track"]["exit_length_m"]
    steps = 0
    for step, dt, sa, sb, (state_a, it_a), (state_b, it_b) in _march_both(data, 2500):
        _assert_same_step(step, sa, sb, state_a, it_a, state_b, it_b)
        steps += 1
    x = sa.vehicle.wheel_positions_m(sa.stm.t)
    a0, a1, b0, b1 = sa.track_bridge.handover_m
    assert steps == 2500 and x[0] > b1 and x[-1] < a0, (steps, x[0], x[-1])
