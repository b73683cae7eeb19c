"""The run in one compiled loop (ttbi_contact.solver.compiled_run, through
ttbi_contact.runner.deck_accelerations) gives the in-process runner's deck accelerations to the
bit: it takes the same steps with the same kernels in the same order, so the tolerance is zero
(np.array_equal), on both decks, one and three cars, with and without an RSSI (fine steps and
wide detection zones), at constant speed and braking. Runs it cannot take (prescribed forces) and
runs whose step fails go to the runner itself and come back as it records them.
"""

import numpy as np
import pytest

from ttbi_common.scenario import load_scenario_file
from ttbi_contact.runner.deck_accelerations import run_deck_accelerations
from ttbi_contact.runner.in_process import run_simulation
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_inspect.estimator import twin_runs

pytestmark = [pytest.mark.physics]

CAVITY = {"position_m": 7.0, "length_m": 0.08, "amplitude_m": -1.0e-3}
BULGE = {"position_m": 3.0, "length_m": 0.04, "amplitude_m": 0.5e-3}


def _recorded(scenario: dict, sim=None) -> tuple:
    res = run_simulation(build_simulation(scenario) if sim is None else sim, None, write_bag=False)
    return np.asarray(res.histories["sample_t_s"]), np.asarray(res.histories["bridge_acc_mps2"])


@pytest.mark.parametrize("deck, cars, speed_kmh, rssi, acceleration_mps2", [
    ("paper_calibrated_140kmh_rssi_quarter", 3, 150.0, [], 0.0),
    ("paper_calibrated_140kmh_rssi_quarter", 1, 120.0, [BULGE], -0.5),
    ("paper_base_140kmh_rssi_quarter", 3, 170.0, [CAVITY], 0.0),
    ("paper_base_140kmh_rssi_quarter", 1, 90.0, [CAVITY], 0.5),
])
def test_the_compiled_run_gives_the_runners_deck_accelerations_to_the_bit(deck, cars, speed_kmh, rssi,
                                                                          acceleration_mps2):
    scenario = twin_runs.variant(twin_runs.base_scenario(deck), cars=cars, speed_kmh=speed_kmh, rssi=rssi,
                                 acceleration_mps2=acceleration_mps2)
    sim = build_simulation(scenario)
    sizes = set(sim.stm.schedule.dt_s.tolist())
    assert len(sizes) == (2 if rssi else 1)          # the fine steps over the RSSI are in the loop too
    t_s, acc = run_deck_accelerations(sim)
    reference = build_simulation(scenario)
    t_ref, acc_ref = _recorded(scenario, reference)
    assert acc.shape == acc_ref.shape == (t_ref.size, len(sim.track_bridge.station_names))
    assert np.array_equal(t_s, t_ref)
    assert np.array_equal(acc, acc_ref)
    assert np.max(np.abs(acc_ref)) > 0.05            # a pass that shakes the deck, not zeros against zeros
    # the models are left at the run's end, as the runner leaves them
    for got, expected in ((sim.track_bridge, reference.track_bridge), (sim.vehicle, reference.vehicle)):
        assert all(np.array_equal(g, e) for g, e in zip(got.committed_state(), expected.committed_state()))


def test_a_run_the_loop_cannot_take_comes_back_as_the_runner_records_it():
    scenario = load_scenario_file(resolve_scenario("moving_force_beam"))   # prescribed forces
    t_s, acc = run_deck_accelerations(build_simulation(scenario))
    t_ref, acc_ref = _recorded(scenario)
    assert t_s.size > 100 and np.array_equal(t_s, t_ref) and np.array_equal(acc, acc_ref)


def test_a_step_that_fails_in_the_loop_gives_what_the_runner_kept_up_to_it():
    deep = dict(CAVITY, amplitude_m=-3.0e-3)
    scenario = twin_runs.variant(twin_runs.base_scenario(), cars=1, speed_kmh=150.0, rssi=[deep])
    scenario.setdefault("solver", {})["max_iterations"] = 3     # the first wheel on the cavity needs more
    t_ref, acc_ref = _recorded(scenario)
    samples = 1 + np.count_nonzero(~np.isnan(build_simulation(scenario).stm.schedule.sample_t_s))
    assert 10 < t_ref.size < samples                              # the run stopped on the way
    t_s, acc = run_deck_accelerations(build_simulation(scenario))
    assert np.array_equal(t_s, t_ref) and np.array_equal(acc, acc_ref)
