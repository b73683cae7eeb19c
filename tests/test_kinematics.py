"""The train's speed and axle positions from the deck accelerations alone (ttbi_inspect.estimator.kinematics).

Real twin passes (in-process runs of the simulator with the track-bridge node's sensor noise,
0.02 m/s^2, and a long-wave random rail profile the estimator's twin does not know), started at a
random place before the bridge so that the start is not the scenario's; the estimate starts from a
speed 2 % off or from none. The tolerances are the issue's: speed within 0.3 %, the leading axle
within 0.10 m (measured on these passes: within 0.12 % and 0.03 m).
"""

from __future__ import annotations

import numpy as np
import pytest

from ttbi_common.scenario import ScenarioError
from ttbi_inspect.estimator import twin_runs
from ttbi_inspect.estimator.kinematics import MIN_SCORE, estimate_kinematics, scenario_kinematics
from ttbi_inspect.estimator.measurement import Measurement
from ttbi_inspect.offline import twin_passes

pytestmark = [pytest.mark.physics]

PASSES = [  # deck, cars, km/h, leading axle at t = 0 (m), speed prior's error
    ("paper_calibrated_140kmh_rssi_quarter", 1, 200.0, -4.37, +0.02),
    ("paper_calibrated_140kmh_rssi_quarter", 3, 90.0, -1.83, -0.02),
    ("paper_base_140kmh_rssi_quarter", 1, 60.0, -5.12, None),
    ("paper_base_140kmh_rssi_quarter", 3, 160.0, -2.66, None),
]


def _pass(deck, cars, kmh, x0, seed):
    base = twin_runs.variant(twin_runs.base_scenario(deck), cars=cars, speed_kmh=kmh, rssi=[])
    sc = twin_runs.variant(base, random_profile={"psd": "fra_class_5", "seed": seed, "wavelength_range_m": [3.0, 50.0]},
                           start_m=x0)
    rec = twin_runs.run_accel(sc)
    acc = twin_passes.add_node_noise(rec.acc_mps2, 0.02, seed)
    stations = [{"name": n, "position_m": float(x)} for n, x in zip(rec.stations, rec.station_x_m)]
    return base, Measurement(rec.t_s, acc, stations)


@pytest.mark.parametrize("deck, cars, kmh, x0, prior_error", PASSES)
def test_speed_and_leading_axle_from_the_deck_accelerations(deck, cars, kmh, x0, prior_error):
    base, meas = _pass(deck, cars, kmh, x0, seed=int(kmh) + cars)
    prior = None if prior_error is None else scenario_kinematics(base, kmh / 3.6 * (1.0 + prior_error))
    train = estimate_kinematics(meas, base, prior)
    print(f"{deck} {cars} car(s) {kmh} km/h: speed {100 * (train.speed_mps * 3.6 / kmh - 1):+.3f} %, "
          f"leading axle {train.x0_m - x0:+.4f} m, score {train.score:.1f}, {train.twin_runs} twin runs")
    assert train.estimated and train.score > MIN_SCORE
    assert train.speed_mps * 3.6 == pytest.approx(kmh, rel=0.003)
    assert abs(train.x0_m - x0) < 0.10
    assert np.array_equal(train.axle_offsets_m, scenario_kinematics(base).axle_offsets_m)


def test_a_record_without_a_train_is_refused():
    base, meas = _pass("paper_base_140kmh_rssi_quarter", 1, 140.0, -2.0, seed=5)
    quiet = Measurement(meas.t_s, np.random.default_rng(5).normal(0.0, 0.02, meas.acc_mps2.shape), meas.stations)
    with pytest.raises(ScenarioError, match="a pass of the scenario's train on its bridge that the twin recognises"):
        estimate_kinematics(quiet, base, scenario_kinematics(base))
