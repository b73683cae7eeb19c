"""The train's speed and axle positions from the deck accelerations alone (ttbi_inspect.estimator.kinematics).

Real twin passes (in-process runs of the simulator with the track-bridge node's sensor noise,
0.02 m/s^2, and a long-wave random rail profile the estimator's twin does not know), started at a
random place before the bridge so that the start is not the scenario's; the estimate starts from a
speed 2 % off or from none. The tolerances are the finder's aims (docs/inspect.md): speed within
0.3 %, the leading axle within 0.10 m, at constant speed and braking or accelerating at 0.5 m/s^2.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ttbi_common.scenario import ScenarioError
from ttbi_inspect.estimator import twin_runs
from ttbi_inspect.estimator.kinematics import MIN_SCORE, estimate_kinematics, mid_pass_time_s, scenario_kinematics
from ttbi_inspect.estimator.measurement import Measurement
from ttbi_inspect.offline import twin_passes

pytestmark = [pytest.mark.physics]

PASSES = [  # deck, cars, km/h at t = 0, m/s^2, leading axle at t = 0 (m), speed prior's error
    ("paper_calibrated_140kmh_rssi_quarter", 1, 200.0, 0.0, -4.37, +0.02),
    ("paper_calibrated_140kmh_rssi_quarter", 3, 90.0, 0.0, -1.83, -0.02),
    ("paper_base_140kmh_rssi_quarter", 1, 60.0, 0.0, -5.12, None),
    ("paper_base_140kmh_rssi_quarter", 3, 160.0, 0.0, -2.66, None),
    ("paper_calibrated_140kmh_rssi_quarter", 3, 80.0, -0.5, -3.40, +0.02),
    ("paper_base_140kmh_rssi_quarter", 1, 120.0, +0.5, -2.20, None),
]


def _pass(deck, cars, kmh, x0, seed, acceleration_mps2=0.0):
    base = twin_runs.variant(twin_runs.base_scenario(deck), cars=cars, speed_kmh=kmh, rssi=[])
    sc = twin_runs.variant(base, random_profile={"psd": "fra_class_5", "seed": seed, "wavelength_range_m": [3.0, 50.0]},
                           start_m=x0, acceleration_mps2=acceleration_mps2)
    rec = twin_runs.run_accel(sc)
    acc = twin_passes.add_node_noise(rec.acc_mps2, 0.02, seed)
    stations = [{"name": n, "position_m": float(x)} for n, x in zip(rec.stations, rec.station_x_m)]
    return base, Measurement(rec.t_s, acc, stations)


@pytest.mark.parametrize("deck, cars, kmh, acceleration, x0, prior_error", PASSES)
def test_speed_and_leading_axle_from_the_deck_accelerations(deck, cars, kmh, acceleration, x0, prior_error):
    """The speed compared where the train is on the span (at mid-pass: mid_pass_time_s), where a
    record of a few seconds tells it; with a constant speed that is the speed."""
    base, meas = _pass(deck, cars, kmh, x0, seed=int(kmh) + cars, acceleration_mps2=acceleration)
    prior = None if prior_error is None else scenario_kinematics(base, kmh / 3.6 * (1.0 + prior_error))
    train = estimate_kinematics(meas, base, prior)
    t_mid = mid_pass_time_s(16.0, x0, train.axle_offsets_m, kmh / 3.6, float(meas.t_s[-1]))
    true_mid, mid = kmh / 3.6 + acceleration * t_mid, float(train.speed_at(t_mid))
    print(f"{deck} {cars} car(s) {kmh} km/h {acceleration:+} m/s2: speed at mid-pass {100 * (mid / true_mid - 1):+.3f} %, "
          f"acceleration {train.acceleration_mps2:+.2f} m/s2, leading axle {train.x0_m - x0:+.4f} m, "
          f"score {train.score:.1f}, {train.twin_runs} twin runs")
    assert train.estimated and train.score > MIN_SCORE
    assert mid == pytest.approx(true_mid, rel=0.003)
    assert abs(train.x0_m - x0) < 0.10
    assert np.array_equal(train.axle_offsets_m, scenario_kinematics(base).axle_offsets_m)


def test_a_record_without_a_train_is_refused():
    base, meas = _pass("paper_base_140kmh_rssi_quarter", 1, 140.0, -2.0, seed=5)
    quiet = Measurement(meas.t_s, np.random.default_rng(5).normal(0.0, 0.02, meas.acc_mps2.shape), meas.stations)
    with pytest.raises(ScenarioError, match="a pass of the scenario's train on its bridge that the twin recognises"):
        estimate_kinematics(quiet, base, scenario_kinematics(base))


# Passes whose RSSI rings the deck strongly (the finder's refit without it: estimator/finder.py),
# drawn by offline/cases.py; both went astray before that refit was mended and are kept here.
ONE_CAR_SLOW = {"id": "one-car-slow", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1, "speed_kmh": 66.1,
                "start_m": -2.879, "profile": {"psd": "fra_class_6", "seed": 718305001,
                                               "wavelength_range_m": [3.0, 50.0]},
                "stations": [1, 2, 5, 7], "noise_mps2": 0.0411, "noise_seed": 1256558055,
                "rssi": {"position_m": 6.683, "length_m": 0.121, "amplitude_m": 0.001442},
                "bridge_off": None, "acceleration_mps2": 0.0, "prior": "exact"}
THREE_CARS = {"id": "three-cars", "deck": "paper_base_140kmh_rssi_quarter", "cars": 3, "speed_kmh": 81.7,
              "start_m": -1.323, "profile": {"psd": "fra_class_4", "seed": 1900628807,
                                             "wavelength_range_m": [3.0, 50.0]},
              "stations": [1, 2, 3, 4, 5, 6, 7], "noise_mps2": 0.0374, "noise_seed": 93721901,
              "rssi": {"position_m": 7.564, "length_m": 0.142, "amplitude_m": 0.001479},
              "bridge_off": None, "acceleration_mps2": 0.0, "prior": "none"}


def _finder_on(case: dict) -> tuple[dict, dict]:
    """(kinematics errors, estimate) of the finder on a study case (offline/cases.run_case) with
    the bundled model of its train and bridge; the case must not be refused."""
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases

    nominal = cases.nominal_scenario(case["deck"], case["cars"])
    model, _ = find_model(nominal)
    result = cases.run_case(case, model, nominal=nominal)
    assert result["error"] is None, result["error"]
    return result["kinematics"], result["estimate"]


def _assert_within_the_aims(errors: dict) -> None:
    """The finder's aims on a study case's kinematics errors (cases.kinematics_errors): the speed at
    mid-pass within 0.3 %, the leading axle within 0.10 m."""
    assert abs(errors["speed_error"]) < 0.003
    assert abs(errors["x0_error_m"]) < 0.10


def test_a_strong_rssi_does_not_move_the_train_by_a_sleeper():
    """A 1.4 mm x 121 mm bulge struck by a one-car train at 66 km/h on the calibrated deck, four
    stations, 0.041 m/s^2 noise: the kinematics fitted on the record without the RSSI's response
    had chosen the train one sleeper spacing (0.6 m) ahead, and the bulge with it; the twin's pass
    with the fitted RSSI tells the spacings apart."""
    errors, estimate = _finder_on(ONE_CAR_SLOW)
    print(f"speed {100 * errors['speed_error']:+.3f} %, leading axle {errors['x0_error_m']:+.3f} m, "
          f"bulge at {estimate['position_m']:.3f} m (true 6.683 m)")
    _assert_within_the_aims(errors)
    assert estimate["rssi_present"] and estimate["kind"] == "bulge"
    assert estimate["position_m"] == pytest.approx(6.683, abs=0.05)



BRIDGE_OFF_SOFT = {"id": "bridge-off-soft", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                   "speed_kmh": 185.0, "start_m": -2.934, "profile": {"psd": "fra_class_4", "seed": 946780674,
                                                                      "wavelength_range_m": [3.0, 50.0]},
                   "stations": [1, 2, 3, 4, 5, 6, 7], "noise_mps2": 0.0411, "noise_seed": 1733901916,
                   "rssi": {"position_m": 7.644, "length_m": 0.116, "amplitude_m": -0.001444},
                   "bridge_off": {"E": 0.9548, "density": 1.0155, "damping_ratio": 0.0226},
                   "acceleration_mps2": 0.0, "prior": -0.0181}
BRIDGE_OFF_NEAR_SUPPORT = {"id": "bridge-off-near-support", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                           "speed_kmh": 100.8, "start_m": -4.718, "profile": {"psd": "fra_class_6", "seed": 306380887,
                                                                              "wavelength_range_m": [3.0, 50.0]},
                           "stations": [2, 4, 7], "noise_mps2": 0.0122, "noise_seed": 455999988,
                           "rssi": {"position_m": 1.256, "length_m": 0.154, "amplitude_m": -0.001327},
                           "bridge_off": {"E": 1.0459, "density": 1.0072, "damping_ratio": 0.0127},
                           "acceleration_mps2": 0.0, "prior": -0.012}


@pytest.mark.parametrize("case, before", [(BRIDGE_OFF_SOFT, "-0.63 m"), (BRIDGE_OFF_NEAR_SUPPORT, "+0.59 m")])
def test_a_bridge_model_off_does_not_move_the_cavity_by_a_sleeper(case, before):
    """One car over a cavity, the true bridge off the model the finder is told (E -4.5 % and
    +4.6 %, density +1.6 % and +0.7 %, damping 2.3 % and 1.3 %), the speed told 1.8 % and 1.2 %
    slow: a 1.44 mm x 116 mm cavity at 185 km/h, seven stations at 0.041 m/s^2, and a 1.33 mm x
    154 mm one 1.26 m from a support at 101 km/h, three stations. The sleeper decision
    (finder._sleeper_with_the_rssi) had placed the train and the cavity a sleeper off (``before``):
    the left-over below the detection band, where the model's first modes ring out of phase with
    the true bridge's, favoured the wrong spacing in the first, and the sum of the two left-overs
    let the template's large one decide in the second. With the quasi-static band
    (QUASI_STATIC_FRACTION, a scale per station) and the product of the two: measured 0.006 m and
    0.019 m."""
    errors, estimate = _finder_on(case)
    print(f"{case['id']} (before: {before}): speed {100 * errors['speed_error']:+.3f} %, leading axle "
          f"{errors['x0_error_m']:+.3f} m, cavity at {estimate['position_m']:.3f} m (true {case['rssi']['position_m']} m)")
    _assert_within_the_aims(errors)
    assert estimate["rssi_present"] and estimate["kind"] == "cavity"
    assert estimate["position_m"] == pytest.approx(case["rssi"]["position_m"], abs=0.05)

def test_the_strikes_tell_the_speed_when_the_first_fit_has_a_wrong_speed_change():
    """A three-car train at a constant 81.7 km/h over a 1.5 mm bulge, no speed told: the first fit
    had -0.93 m/s^2 and a speed 11.6 % high. The strikes line up at the true speed and no speed
    change (detect.strikes_kinematics), which the first fit's speed change alone had missed by
    2.6 %."""
    from ttbi_inspect.estimator import detect, locate
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases

    nominal = cases.nominal_scenario(THREE_CARS["deck"], THREE_CARS["cars"])
    model, _ = find_model(nominal)
    meas = cases.measure(THREE_CARS, nominal)
    truth = scenario_kinematics(nominal, THREE_CARS["speed_kmh"] / 3.6)
    first_fit = dataclasses.replace(truth, speed_mps=truth.speed_mps * 1.116, x0_m=THREE_CARS["start_m"] - 2.59,
                                    acceleration_mps2=-0.93)
    excess = meas.acc_mps2 - locate.smooth_response(meas, nominal, first_fit)
    v, a, told = detect.strikes_kinematics(meas.t_s, meas.sample_rate_hz, excess, first_fit, 16.0, model, half_width=0.4)
    print(f"strikes: {v * 3.6:.3f} km/h (true {THREE_CARS['speed_kmh']}), {a:+.2f} m/s2")
    assert told and abs(a) < 0.05
    assert v == pytest.approx(truth.speed_mps, rel=0.001)


# Passes of a study draw that went astray with no speed told, kept here with the figures measured
# before and after the mend.
QUIET_FAST = {"id": "quiet-fast", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1, "speed_kmh": 168.8,
              "start_m": -5.098, "profile": {"psd": "fra_class_6", "seed": 1590191991,
                                             "wavelength_range_m": [3.0, 50.0]},
              "stations": [2, 3, 4, 7], "noise_mps2": 0.0413, "noise_seed": 872488074, "rssi": None,
              "bridge_off": None, "acceleration_mps2": 0.0, "prior": "none"}
BRAKING_ONE_CAR = {"id": "braking-one-car", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                   "speed_kmh": 78.4, "start_m": -1.941, "profile": {"psd": "fra_class_5", "seed": 129583248,
                                                                     "wavelength_range_m": [3.0, 50.0]},
                   "stations": [1, 2, 3, 4, 6, 7], "noise_mps2": 0.0096, "noise_seed": 1733636823,
                   "rssi": {"position_m": 11.933, "length_m": 0.118, "amplitude_m": 0.000395},
                   "bridge_off": None, "acceleration_mps2": -0.5, "prior": "none"}
SHORT_BULGE = {"id": "short-bulge", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1, "speed_kmh": 81.2,
               "start_m": -5.579, "profile": {"psd": "fra_class_4", "seed": 188689853,
                                              "wavelength_range_m": [3.0, 50.0]},
               "stations": [1, 3, 4, 5, 7], "noise_mps2": 0.0192, "noise_seed": 200543694,
               "rssi": {"position_m": 2.928, "length_m": 0.027, "amplitude_m": 0.000639},
               "bridge_off": None, "acceleration_mps2": 0.0, "prior": "none"}


def test_no_speed_told_the_ladder_finds_a_speed_the_ringing_time_misses():
    """A defect-free one-car pass at 168.8 km/h, four stations, 0.041 m/s^2 noise: the deck's
    ringing time gives 0.90 of the speed, and one reference warped +-14 % about it had fitted
    7.5 % slow, the train 1.19 m off. The ladder's rungs (kinematics.ladder_speeds_mps) reach the
    speed (measured: -0.07 %, +0.005 m)."""
    from ttbi_inspect.offline import cases

    nominal = cases.nominal_scenario(QUIET_FAST["deck"], QUIET_FAST["cars"])
    train = estimate_kinematics(cases.measure(QUIET_FAST, nominal), nominal, None)
    print(f"speed {100 * (train.speed_mps * 3.6 / QUIET_FAST['speed_kmh'] - 1):+.3f} %, "
          f"leading axle {train.x0_m - QUIET_FAST['start_m']:+.3f} m, score {train.score:.1f}")
    assert train.speed_mps * 3.6 == pytest.approx(QUIET_FAST["speed_kmh"], rel=0.003)
    assert abs(train.x0_m - QUIET_FAST["start_m"]) < 0.10


TWO_SPEEDS_ALIKE = {"id": "two-speeds-alike", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                    "speed_kmh": 70.5, "start_m": -5.251,
                    "profile": {"psd": "fra_class_4", "seed": 890492005, "wavelength_range_m": [3.0, 50.0]},
                    "stations": [1, 3, 4, 7], "noise_mps2": 0.035, "noise_seed": 770556805, "rssi": None,
                    "bridge_off": None, "acceleration_mps2": 0.0, "prior": "none"}


def test_no_speed_told_a_record_that_does_not_tell_the_speed_is_refused():
    """A defect-free one-car pass at 70.5 km/h on the calibrated deck, four stations, 0.035 m/s^2
    noise (a development seed's): with no speed told, the best fit (measured: 1.27 % slow, the
    train 0.45 m off, score 6.4) led the best fit at another speed by 0.8, less than
    finder.SPEED_MIN_LEAD: the finder refuses the pass, naming both speeds, instead of placing the
    train wrong. A pass whose record tells the speed leads by more (the ladder's pass at 168.8 km/h,
    measured: 3.6) and is kept."""
    from ttbi_inspect.estimator import finder
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases

    nominal = cases.nominal_scenario(TWO_SPEEDS_ALIKE["deck"], TWO_SPEEDS_ALIKE["cars"])
    meas = cases.measure(TWO_SPEEDS_ALIKE, nominal)
    train = estimate_kinematics(meas, nominal, None)
    errors = cases.kinematics_errors(TWO_SPEEDS_ALIKE, train, meas, nominal)
    lead = train.runner_up["best_score"] - train.runner_up["score"]
    print(f"speed {100 * errors['speed_error']:+.3f} %, leading axle {errors['x0_error_m']:+.3f} m, score "
          f"{train.score:.2f}, lead over {train.runner_up['speed_kmh']} km/h {lead:.2f}")
    assert abs(errors["speed_error"]) > 0.003 and train.score > MIN_SCORE
    assert lead < finder.SPEED_MIN_LEAD
    assert abs(train.runner_up["speed_kmh"] / train.runner_up["best_speed_kmh"] - 1.0) > 0.03
    model, _ = find_model(nominal)
    with pytest.raises(ScenarioError, match=f"two speeds fit alike: {train.runner_up['best_speed_kmh']:.1f} km/h"):
        finder.estimate_pass(model, meas, None, 16.0, nominal)

    clear = estimate_kinematics(cases.measure(QUIET_FAST, nominal), nominal, None)
    assert clear.runner_up["best_score"] - clear.runner_up["score"] > 2.0 * finder.SPEED_MIN_LEAD
    finder.check_speed_told_apart(clear)


ACCELERATING_BETWEEN_RUNGS = {"id": "accelerating-between-rungs", "deck": "paper_calibrated_140kmh_rssi_quarter",
                              "cars": 3, "speed_kmh": 169.7, "start_m": -4.07,
                              "profile": {"psd": "fra_class_4", "seed": 1608202369, "wavelength_range_m": [3.0, 50.0]},
                              "stations": [2, 4, 5, 6, 7], "noise_mps2": 0.0361, "noise_seed": 1553592463,
                              "rssi": {"position_m": 12.486, "length_m": 0.022, "amplitude_m": 0.000361},
                              "bridge_off": None, "acceleration_mps2": 0.5, "prior": "none"}


@pytest.mark.parametrize("recentred", [True, False])
def test_no_speed_told_the_ladders_best_is_searched_again_about_its_own_speed(monkeypatch, recentred):
    """Three cars accelerating at +0.5 m/s^2 from 169.7 km/h over a weak short bulge (a first-stage
    score of 8.5: the strikes do not set the speed), five stations, 0.036 m/s^2 noise on the
    roughest rail, no speed told: the ladder's rungs at 160.9 and 181.4 km/h each fitted a speed
    change at the end of its range, and the better, braking at -1.0 m/s^2 from 177.6 km/h, put the
    train 1.0 m behind. Searched again about that fit's own speed at mid-pass (LADDER_RECENTRED),
    the train is within 0.10 m (measured 0.08 m; without it 1.0 m, which the second case checks).
    The speed change this record tells is not the train's (-0.5 against +0.5 m/s^2, the speed
    1.0 % off at mid-pass; a fit started at the truth finds the same): docs/inspect.md, "Limits"."""
    from ttbi_inspect.estimator import kinematics
    from ttbi_inspect.offline import cases

    monkeypatch.setattr(kinematics, "LADDER_RECENTRED", recentred)
    case = ACCELERATING_BETWEEN_RUNGS
    nominal = cases.nominal_scenario(case["deck"], case["cars"])
    train = estimate_kinematics(cases.measure(case, nominal), nominal, None)
    error_m = train.x0_m - case["start_m"]
    print(f"recentred {recentred}: {train.speed_mps * 3.6:.2f} km/h, {train.acceleration_mps2:+.2f} m/s^2, leading axle "
          f"{error_m:+.3f} m, score {train.score:.1f}")
    if recentred:
        assert abs(error_m) < 0.10
    else:
        assert abs(error_m) > 0.5


@pytest.mark.parametrize("case, before", [(BRAKING_ONE_CAR, "-0.43 % at mid-pass, the train 0.28 m off"),
                                          (SHORT_BULGE, "the train and the bulge 0.56 m off")])
def test_no_speed_told_a_strong_rssi_leaves_the_train_where_it_is(case, before):
    """One-car passes over an RSSI that rings the deck strongly, no speed told, the first fit 44 %
    and 25 % fast: the strikes' speed, then the start fitted anywhere (not about the first fit's)
    and, where the strikes do not tell the speed change (a short train's), a fit of it at the
    strikes' speed; each candidate's RSSI sought again from its strikes (before the mend: as
    ``before`` says; measured after: within 0.05 % and 0.02 m, the RSSI within 0.005 m)."""
    errors, estimate = _finder_on(case)
    print(f"{case['id']} (before the mend: {before}): speed at mid-pass {100 * errors['speed_error']:+.3f} %, leading axle "
          f"{errors['x0_error_m']:+.3f} m, RSSI at {estimate['position_m']:.3f} m (true {case['rssi']['position_m']} m)")
    _assert_within_the_aims(errors)
    assert estimate["position_m"] == pytest.approx(case["rssi"]["position_m"], abs=0.05)


CAVITY_FITTED_SLOW = {"id": "cavity-fitted-slow", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                      "speed_kmh": 167.0, "start_m": -4.279,
                      "profile": {"psd": "fra_class_5", "seed": 1827167391, "wavelength_range_m": [3.0, 50.0]},
                      "stations": [2, 3, 4, 7], "noise_mps2": 0.0318, "noise_seed": 263277104,
                      "rssi": {"position_m": 7.471, "length_m": 0.087, "amplitude_m": -0.001141},
                      "bridge_off": None, "acceleration_mps2": 0.0, "prior": "none"}


@pytest.mark.parametrize("at_their_speed", [True, False])
def test_no_speed_told_the_strikes_are_sought_at_their_own_speed(monkeypatch, at_their_speed):
    """A 1.14 mm x 87 mm cavity under one car at 167 km/h, four stations, 0.032 m/s^2 noise, no speed
    told: the ladder's best fit, 155.9 km/h (6.7 % slow), left the strikes unaligned (a first-stage
    score of 4.6, below detection), so nothing looked at them. Their own speed sought about that
    fit's (finder._strikes_at_their_speed: 167.07 km/h, a score of 17.5 there) sends the pass to
    the refit without the RSSI: the speed within 0.3 %, the train within 0.10 m and the cavity
    found within 0.05 m (measured 0.04 %, 0.002 m and 0.023 m). Without it (the second case) the
    speed stays more than 5 % off and the cavity is not found."""
    from ttbi_inspect.estimator import finder

    if not at_their_speed:
        monkeypatch.setattr(finder, "_strikes_at_their_speed", lambda model, meas, train, span_m, smooth, det: (train, det))
    errors, estimate = _finder_on(CAVITY_FITTED_SLOW)
    print(f"at their speed {at_their_speed}: speed at mid-pass {100 * errors['speed_error']:+.3f} %, leading axle "
          f"{errors['x0_error_m']:+.3f} m, score {estimate['score']:.1f}, RSSI at {estimate['position_m']} m (true 7.471 m)")
    if at_their_speed:
        _assert_within_the_aims(errors)
        assert estimate["rssi_present"] and estimate["kind"] == "cavity"
        assert estimate["position_m"] == pytest.approx(7.471, abs=0.05)
    else:
        assert abs(errors["speed_error"]) > 0.05
        assert not estimate["rssi_present"]


BRAKING_THREE_CARS = {"id": "braking-three-cars", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 3,
                      "speed_kmh": 77.9, "start_m": -3.682, "profile": {"psd": "german_high_speed_low",
                                                                        "seed": 55109139,
                                                                        "wavelength_range_m": [3.0, 50.0]},
                      "stations": [1, 2, 3, 4, 6], "noise_mps2": 0.0119, "noise_seed": 1595621823,
                      "rssi": {"position_m": 2.589, "length_m": 0.047, "amplitude_m": 0.001338},
                      "bridge_off": None, "acceleration_mps2": -0.5, "prior": "none"}


def test_a_braking_train_placed_far_off_keeps_the_strikes_speed():
    """Three cars braking at 0.5 m/s^2 from 77.9 km/h over a 1.3 mm x 47 mm bulge, no speed told:
    the first fit had them 39 % fast and 28.8 m off. The strikes tell speed and braking; the fits
    that keep that speed keep it where the reference's train starts, and from a start 28 m off
    the speed so kept had come out 0.65 % low, the train 0.51 m and the bulge 0.85 m off
    (kinematics.RECENTRE_M: measured after, 0.05 %, 0.02 m and 0.006 m)."""
    errors, estimate = _finder_on(BRAKING_THREE_CARS)
    print(f"speed at mid-pass {100 * errors['speed_error']:+.3f} %, leading axle {errors['x0_error_m']:+.3f} m, "
          f"{estimate['train']['acceleration_mps2']:+.2f} m/s2, bulge at {estimate['position_m']:.3f} m (true 2.589 m)")
    _assert_within_the_aims(errors)
    assert estimate["train"]["acceleration_mps2"] == pytest.approx(-0.5, abs=0.05)
    assert estimate["position_m"] == pytest.approx(2.589, abs=0.05)


# Passes of a study draw whose speed change went wrong with a constant-speed first search, or
# with no check against the best constant-speed fit.
BRAKING_THREE_CARS_DEEP = {"id": "braking-three-cars-deep", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 3,
                           "speed_kmh": 127.3, "start_m": -4.455, "profile": {"psd": "fra_class_4", "seed": 902638706,
                                                                              "wavelength_range_m": [3.0, 50.0]},
                           "stations": [1, 2, 3, 4, 6, 7], "noise_mps2": 0.0056, "noise_seed": 423975139,
                           "rssi": {"position_m": 6.856, "length_m": 0.153, "amplitude_m": -0.001195},
                           "bridge_off": None, "acceleration_mps2": -0.5, "prior": "none"}
CONSTANT_BRIDGE_OFF = {"id": "constant-bridge-off", "deck": "paper_calibrated_140kmh_rssi_quarter", "cars": 1,
                       "speed_kmh": 172.7, "start_m": -5.349, "profile": {"psd": "german_high_speed_low",
                                                                          "seed": 522251111,
                                                                          "wavelength_range_m": [3.0, 50.0]},
                       "stations": [2, 3, 5, 7], "noise_mps2": 0.0424, "noise_seed": 694973825,
                       "rssi": {"position_m": 4.979, "length_m": 0.12, "amplitude_m": 0.00033},
                       "bridge_off": {"E": 0.9746, "density": 0.9755, "damping_ratio": 0.0118},
                       "acceleration_mps2": 0.0, "prior": 0.019}


def test_the_first_search_spans_speed_changes():
    """Three cars braking at 0.5 m/s^2 from 127.3 km/h over a 1.2 mm x 153 mm cavity, no speed
    told, a 2.65 s record: a constant-speed first search fitted the speed of one part of it, and
    the ridge search about that took +0.27 m/s^2; the strikes do not tell the change for three cars
    at this speed, and the refits came out at -0.34 m/s^2, the leading axle 0.34 m off. The first
    search over speed changes too (kinematics.COARSE_ACCELERATION_STEP_MPS2; measured after: -0.54
    m/s^2, 0.04 m, the cavity within 0.001 m)."""
    errors, estimate = _finder_on(BRAKING_THREE_CARS_DEEP)
    print(f"speed at mid-pass {100 * errors['speed_error']:+.3f} %, leading axle {errors['x0_error_m']:+.3f} m, "
          f"{estimate['train']['acceleration_mps2']:+.2f} m/s2, cavity at {estimate['position_m']:.3f} m (true 6.856 m)")
    _assert_within_the_aims(errors)
    assert estimate["train"]["acceleration_mps2"] == pytest.approx(-0.5, abs=0.1)
    assert estimate["kind"] == "cavity" and estimate["position_m"] == pytest.approx(6.856, abs=0.05)


def test_a_speed_change_is_kept_only_where_it_beats_the_best_constant_speed():
    """One car at a constant 172.7 km/h, the bridge model off (E -2.5 %, density -2.5 %, damping
    1.2 % for 2 %), the speed told 1.9 % off: refined from the first search's best start alone the
    fit took +0.5 m/s^2 (score 16.5, the leading axle 0.12 m off); refined from that search's best
    constant-speed start it scores as well (16.54), and the speed is taken as constant
    (kinematics.ACCELERATION_MIN_GAIN; the leading axle then 0.07 m off)."""
    from ttbi_inspect.offline import cases

    case = CONSTANT_BRIDGE_OFF
    nominal = cases.nominal_scenario(case["deck"], case["cars"])
    train = estimate_kinematics(cases.measure(case, nominal), nominal, cases.prior_kinematics(case, nominal))
    print(f"speed {100 * (train.speed_mps * 3.6 / case['speed_kmh'] - 1):+.3f} %, {train.acceleration_mps2:+.2f} m/s2, "
          f"leading axle {train.x0_m - case['start_m']:+.3f} m, score {train.score:.2f}")
    assert train.acceleration_mps2 == 0.0
    assert train.speed_mps * 3.6 == pytest.approx(case["speed_kmh"], rel=0.003)
    assert abs(train.x0_m - case["start_m"]) < 0.10
