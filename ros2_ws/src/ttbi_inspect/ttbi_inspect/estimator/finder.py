"""The finder on one pass: is there an RSSI on the span, where, what kind, how deep (docs/inspect.md).

    estimate_pass(model, measurement, train, span_m, base=scenario) -> PassEstimate

``train`` (kinematics.TrainKinematics) says what is known of the train: its axles' layout and a
speed and start, from the scenario or the command line. With a bridge model (``base``: a scenario
of the pass's train, track and bridge, which the finder model must have been made for:
FinderModel.check), those are a prior, not the truth: the train's speed, speed change and axle
positions are estimated from the deck accelerations first (kinematics.estimate_kinematics; a
``train`` of None: from nothing but the train's layout). Then the twin's defect-free pass of that
train is taken off the measurement (its deck ringing at sleeper passing scored up to 20 on
defect-free tuning passes at 100 km/h and low noise, 3.5-5 once taken off); then the first stage
(detect.py) and, where it finds an RSSI, the second (locate.py) and the size (size.py, on the
response table brought to the pass's place, stations and train: table_at_pass.py). Without a
bridge model only the first stage runs, on the raw accelerations, with ``train`` as given; so it
does with ``train_given`` (an axle counter's times, not a prior).

A pass the record does not hold whole (the train's first axle on the span at the record's start,
or its last still on it at the end) is refused (ScenarioError): the stages need every axle's
strike on the span, and the twin's background a train that starts off the bridge.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from ttbi_common.scenario import ScenarioError
from ttbi_contact.runner.simulation import build_simulation

from ..model.finder_model import FinderModel
from . import detect, locate, table_at_pass, twin_runs
from .kinematics import (LOW_BAND_HZ, TrainKinematics, estimate_kinematics, mid_pass_time_s,
                         scenario_kinematics, sleeper_spacing_m)
from .measurement import Measurement
from .pass_estimate import PassEstimate


def check_whole_pass(meas: Measurement, train: TrainKinematics, span_m: float) -> None:
    """ScenarioError unless the record holds the train's whole pass over the span."""
    t_in = float(train.axle_times_s([0.0])[0, 0])
    t_out = float(train.axle_times_s([span_m])[0, -1])
    t0, t1 = float(meas.t_s[0]), float(meas.t_s[-1])
    if not (t0 <= t_in and t_out <= t1):
        raise ScenarioError("bag", f"a record of t = {t0:.3f}..{t1:.3f} s",
                            f"the train's whole pass over the span: its first axle enters at t = {t_in:.3f} s and "
                            f"its last leaves at t = {t_out:.3f} s ({train.axle_offsets_m.size} axles at "
                            f"{train.speed_mps * 3.6:.1f} km/h)")


STRIKE_GUARD_S = (0.010, 0.060)
"""An RSSI's strike is left out of the kinematics fit from this long before each axle's strike to
this long after it (the deck rings about 30 ms after a strike)."""
STRIKES_MIN_SCORE = 12.0
"""A first-stage score from which the RSSI's strikes set the train's speed (twice the bundled
model's threshold: strikes that stand well above the noise)."""
SPEED_MIN_LEAD = 1.0
"""With no speed told and no strong RSSI to set it, a pass whose kinematics' best fit leads the
best fit at another speed (kinematics.runner_up_fit) by less than this score is refused: its record
does not tell the train's speed (the score is in units of the noise's spread: two fits this close
are a toss-up). A defect-free one-car pass at 71.7 km/h, three stations, 0.02 m/s^2 noise, had been
fitted 17 % fast and 3.6 m off, leading the right speed by 0.49. Development passes (one car on the
calibrated deck, defect-free, seeds of their own): at 60-100 km/h, 3-7 stations, 0.005-0.05 m/s^2,
48 answered, every lead at least 1.3; at most 80 km/h, at most 4 stations, at least 0.015 m/s^2
(the corner where the record tells least), 50 answered (20 refused for their score), four with a
lead below 1.0: one 1.27 % slow and 0.45 m off, three right (scores 6.5-7.4, a little above
kinematics.MIN_SCORE); seven others outside the aims (at most 2.4 %, 0.32 m) led by 1.06-3.35."""


def strike_masks(train: TrainKinematics, x_m: float, t_s) -> tuple:
    """The samples the kinematics fit keeps with an RSSI at ``x_m`` (m), (high band, low band): in
    both all but those within STRIKE_GUARD_S of an axle's strike."""
    t = np.asarray(t_s, dtype=float)
    high = np.ones(t.size, dtype=bool)
    for strike in train.axle_times_s([x_m])[0]:
        if np.isfinite(strike):
            high &= ~((t >= strike - STRIKE_GUARD_S[0]) & (t <= strike + STRIKE_GUARD_S[1]))
    return high, high


def calibrated(train: TrainKinematics, model: FinderModel) -> TrainKinematics:
    """The estimated kinematics with the uncertainties the model's calibration gives (the speed's
    fit half-width times its factor, the start's at least its calibrated spread)."""
    cal = model.kinematics_calibration
    if not train.estimated or not cal:
        return train
    speed_sigma = None if train.speed_sigma_mps is None else train.speed_sigma_mps * cal.get("speed_sigma_factor", 1.0)
    x0_sigma = max(train.x0_sigma_m or 0.0, cal.get("x0_sigma_m", 0.0))
    return dataclasses.replace(train, speed_sigma_mps=speed_sigma, x0_sigma_m=x0_sigma)


STRIKES_HALF_WIDTH = 0.05
STRIKES_HALF_WIDTH_NO_PRIOR = 0.5
"""The strikes' speed is sought within +-5 % of the first fit's, or +-50 % where no speed was told:
the first fit then starts from the deck's ringing time, which a strong RSSI's strikes shorten
(measured: 0.96-1.71 times the train's speed)."""
CLEANED_HALF_WIDTH = 0.01
"""The last kinematics fit of a pass with a strong RSSI searches the speed +-1 % about the strikes'."""


SAME_SPEED = 2e-4
SAME_START_M = 0.01
"""Two fits of a pass closer than this in speed (relative) and start (m) are one candidate."""
SLEEPER_SHIFTS_MAX = 3
"""The last step of a pass with a strong RSSI tries the train this many sleeper spacings ahead and
behind at most (one first, further while the outermost fits best)."""
SHIFT_MIN_GAIN = 0.10
"""... and takes a shift only where it explains the record by at least this fraction better than
the train's own start (_sleeper_with_the_rssi: the product of the two left-overs): a shift that
was right left 31 % less (and of two candidate trains, the one a sleeper off left 48 % more),
wrong ones 2-3 % less (a long cavity near a support, a bridge model off; measured on the sum of the
left-overs with the low band up to the detection band, before QUASI_STATIC_FRACTION)."""
QUASI_STATIC_FRACTION = 0.7
"""The sleeper decision's low band ends at this fraction of the bridge model's first loaded
frequency. Below it the deck follows the train's weight as it crosses (quasi-static), which a
bridge model a few per cent off in E, mass or damping changes in amplitude (taken out by a scale
per station), not in timing; from the first mode up, the free vibration's phase drifts with the
model's frequency error. Development passes (their own seeds; one car, the bridge off as in the
study): of the true train and its whole spacings ahead and behind, the band up to 0.7 f1 with its
scale per station told the true start in 16 of 16 (its left-over 1 % to 18 times less), the band
up to the detection band without one, as before, in 13; through the finder, 3 of 4 passes placed
a sleeper off were placed right (64 passes; on 52 passes of the right bridge, one car and three,
both decks, the same positions within 2 mm)."""


def _start_kept_at_mid_pass(train: TrainKinematics, v_mps: float, a_mps2: float, span_m: float,
                            duration_s: float) -> float:
    """The leading axle's start (m) of a train at speed v_mps and speed change a_mps2 that is where
    ``train`` is at mid-pass (kinematics.mid_pass_time_s: the time its fit is surest of)."""
    t_mid = mid_pass_time_s(span_m, train.x0_m, train.axle_offsets_m, train.speed_mps, duration_s)
    return train.x0_m + (train.speed_mps - v_mps) * t_mid + 0.5 * (train.acceleration_mps2 - a_mps2) * t_mid ** 2


def _refit_without_the_rssi(model, meas, train, span_m, base, run, smooth, det, det_train=None) -> tuple:
    """The kinematics of a pass whose RSSI rings the deck strongly (STRIKES_MIN_SCORE): the RSSI's
    response is not in the twin's defect-free pass the kinematics fit against, and pulls it (a
    long or deep one by a sleeper spacing or more). So:

    1. the strikes line up only at the train's speed and speed change: those
       (detect.strikes_kinematics), the start moved so that the train is where the first fit had
       it at mid-pass, and the start fitted again without the strikes (strike_masks), within half
       a sleeper spacing (anywhere the record holds the whole pass where the strikes' speed is
       more than CLEANED_HALF_WIDTH from the first fit's: that fit's start then tells nothing);
       the strikes' speed change is held in this fit and the first two of step 3 (where
       the strikes do not tell it, a short train's: the first fit's or none, whichever lines them
       up better; the refits, left to seek it, took -1.0 to +0.6 m/s^2 for one-car trains at
       constant speed, pulled by what is left of the RSSI's response: step 4 judges the third);
    2. with these kinematics the second stage fits the template to the RSSI, and the template's
       whole response, so scaled, is taken off the record;
    3. the kinematics fitted again on that record without the strikes, the start anywhere the
       record holds the whole pass: the speed within CLEANED_HALF_WIDTH of the strikes', and the
       strikes' speed kept (measured: at 175 km/h a one-car fit drifted 0.6 % from the strikes'
       speed, which was right to 0.03 %; the next step chooses between the two); where the
       strikes do not tell the speed change, a third fit keeps their speed when they come and
       fits the change (a one-car train braking at 0.5 m/s^2 otherwise came out 0.43 % slow at
       mid-pass);
    4. of those trains, and the best of them also whole sleeper spacings ahead or behind, the one
       whose twin's pass with the RSSI explains the record best (_sleeper_with_the_rssi; each
       train's RSSI sought again from its strikes' times; the chosen train's fit is the pass's
       second stage: its template was run at the RSSI's place, which the first stage's peak, the
       start of another fit, is only within a few centimetres of).

    ``det_train``: the train the first stage's ``det`` was made with, where not ``train``
    (_strikes_at_their_speed). Returns (that train, the second stage's fit of the RSSI with it in
    step 4, or None)."""
    duration = float(meas.t_s[-1] - meas.t_s[0])
    excess = meas.acc_mps2 - smooth
    v, a, told = detect.strikes_kinematics(meas.t_s, meas.sample_rate_hz, excess, train, span_m, model,
                                           half_width=STRIKES_HALF_WIDTH if train.prior else STRIKES_HALF_WIDTH_NO_PRIOR)
    refit = {"held_acceleration_mps2": a, "min_score": 0.0}
    x0 = _start_kept_at_mid_pass(train, v, a, span_m, duration)
    half = 0.5 * sleeper_spacing_m(base)
    window = (x0 - half, x0 + half) if abs(v / train.speed_mps - 1.0) <= CLEANED_HALF_WIDTH else None
    struck = estimate_kinematics(meas, base, TrainKinematics(v, x0, train.axle_offsets_m, a),
                                 run, keep=strike_masks(det_train or train, det.x_m, meas.t_s), half_width=0.0,
                                 x0_window_m=window, **refit)
    check_whole_pass(meas, struck, span_m)
    smooth, det = _stages_one(model, meas, struck, span_m, base, run)
    fitted = locate.refine_from_peaks(meas, det, base, struck, model, run=run, smooth=smooth)
    rssi = locate.fitted_response(meas, base, struck, model, fitted, smooth, run)
    cleaned = Measurement(meas.t_s, meas.acc_mps2 - rssi, meas.stations)
    # the cleaned record's fit with its speed and with the strikes': the one the full model explains best
    keep = strike_masks(struck, fitted.x_m, meas.t_s)
    final = estimate_kinematics(cleaned, base, struck, run, keep=keep, half_width=CLEANED_HALF_WIDTH, **refit)
    at_strikes = estimate_kinematics(cleaned, base, struck, run, keep=keep, half_width=0.0, **refit)
    fits = [final, at_strikes]
    if not told:
        # the strikes tell the speed when they come, not its change: that fitted on the cleaned record
        strike_time = float(np.nanmean(struck.axle_times_s([fitted.x_m])[0]))
        fits.append(estimate_kinematics(cleaned, base, struck, run, keep=keep, half_width=0.0, min_score=0.0,
                                        speed_held_at_s=strike_time))
    candidates = [(t, _moved_with(fitted.x_m, struck, t)) for t in _distinct(fits)]
    chosen, runs, chosen_fit = _sleeper_with_the_rssi(meas, base, model, candidates, fitted.kind, run)
    runs += sum(t.twin_runs for t in fits[1:])
    final = dataclasses.replace(chosen, twin_runs=final.twin_runs, note=final.note)
    final.twin_runs += train.twin_runs + struck.twin_runs + 2 + fitted.twin_runs + runs
    final.note += "; refitted without the RSSI's response (its strikes' speed, the template fitted to it)"
    check_whole_pass(meas, final, span_m)
    return final, chosen_fit


def _strikes_at_their_speed(model, meas, train, span_m, smooth, det) -> tuple:
    """With no speed told, a first fit whose RSSI does not ring the deck strongly at its speed
    (below STRIKES_MIN_SCORE): the strikes' own speed and speed change sought as
    _refit_without_the_rssi seeks them (detect.strikes_kinematics, +-STRIKES_HALF_WIDTH_NO_PRIOR),
    and the first stage with the train at them, the train where the first fit had it at mid-pass.
    A strong RSSI pulls the fit of a train whose speed nothing told off its speed, and the strikes
    of a fit off by more than the comb's window do not line up (measured: a 1.14 mm x 87 mm cavity
    under one car at 167 km/h, fitted at 155.9 km/h, scored 4.6; its strikes lined up at 167.07
    km/h and scored 17.5 there). Returns (the train, the detection) at the strikes' speed where it
    scores at least STRIKES_MIN_SCORE, else (train, det). No twin run: the first fit's defect-free
    pass stays taken off."""
    excess = meas.acc_mps2 - smooth
    v, a, _ = detect.strikes_kinematics(meas.t_s, meas.sample_rate_hz, excess, train, span_m, model,
                                        half_width=STRIKES_HALF_WIDTH_NO_PRIOR)
    if v == train.speed_mps and a == train.acceleration_mps2:
        return train, det
    x0 = _start_kept_at_mid_pass(train, v, a, span_m, float(meas.t_s[-1] - meas.t_s[0]))
    moved = dataclasses.replace(train, speed_mps=float(v), x0_m=float(x0), acceleration_mps2=float(a))
    at_strikes = detect.detect(meas.t_s, meas.sample_rate_hz, excess, moved, span_m, model)
    return (moved, at_strikes) if at_strikes.score >= STRIKES_MIN_SCORE else (train, det)


def check_speed_told_apart(train: TrainKinematics) -> None:
    """ScenarioError where the kinematics' best fit leads its runner-up at another speed by less
    than SPEED_MIN_LEAD (a pass with no speed told whose record does not tell it)."""
    other = train.runner_up
    if other and other["best_score"] - other["score"] < SPEED_MIN_LEAD:
        raise ScenarioError("bag", f"deck accelerations with no speed told (two speeds fit alike: "
                                   f"{other['best_speed_kmh']:.1f} km/h at mid-pass scored "
                                   f"{other['best_score']:.2f}, {other['speed_kmh']:.1f} km/h {other['score']:.2f})",
                            f"a record whose best fit leads by at least {SPEED_MIN_LEAD} in score, or the speed "
                            f"told (--speed-kmh, or the scenario's as a prior)")


def _distinct(trains: list) -> list:
    """The trains without those the same as one before them (SAME_SPEED, SAME_START_M, the same
    speed change)."""
    out = []
    for t in trains:
        if not any(abs(t.speed_mps / u.speed_mps - 1.0) < SAME_SPEED and abs(t.x0_m - u.x0_m) < SAME_START_M
                   and abs(t.acceleration_mps2 - u.acceleration_mps2) < 1e-9 for u in out):
            out.append(t)
    return out


def _moved_with(x_m: float, before: TrainKinematics, after: TrainKinematics) -> float:
    """Where (m) the leading axle of ``after`` is when that of ``before`` reaches ``x_m``: an RSSI
    placed with ``before``, placed with ``after`` (its strikes come at the same times)."""
    t = float(before.axle_times_s([x_m])[0, 0])
    return float(after.x0_m + after.speed_mps * t + 0.5 * after.acceleration_mps2 * t * t)


def _sleeper_with_the_rssi(meas: Measurement, base: dict, model: FinderModel, candidates: list, kind: str,
                           run) -> tuple:
    """Of the ``candidates`` [(train, where it places the RSSI, m)], and the best of them also whole
    sleeper spacings ahead or behind (the RSSI as many spacings along: its strikes then come at the
    same times), the one whose twin's pass explains the record best: the least product of two
    left-overs (so that each counts by its relative change, and neither's size sets the choice),
    (a) the energy left in the quasi-static band (LOW_BAND_HZ[0] to QUASI_STATIC_FRACTION of the
    bridge model's first loaded frequency) once the defect-free pass, scaled per station by least
    squares, is taken off, and (b) the energy left in the detection band once the template of
    ``kind`` fitted to the RSSI is taken off too (locate.refine's residual). The sleeper ringing repeats
    every spacing and the forced response nearly so, which is why the defect-free fits can tie;
    the RSSI's own ringing at the stations does not (where on the span it rings them tells the
    spacings apart), nor does the train's weight on the span (a spacing is 0.6 m of it). Shifts
    of one spacing first, further (up to SLEEPER_SHIFTS_MAX) while the outermost fits best; the
    best shift taken where it explains the record clearly better than the train's own start
    (SHIFT_MIN_GAIN). Two twin runs per train tried. Returns (that train, the twin runs made, the
    second stage's fit of the RSSI with that train: locate.refine's, its twin_runs 0, counted in
    the runs made; None where no candidate holds the whole pass)."""
    spacing = sleeper_spacing_m(base)
    span_m = float(base["bridge"]["length_m"])
    fs = meas.sample_rate_hz
    quasi_static = (LOW_BAND_HZ[0], QUASI_STATIC_FRACTION * first_loaded_frequency_hz(base))
    measured_low = locate.bandpassed(meas.acc_mps2, fs, quasi_static)
    runs = 0

    def left_over(train: TrainKinematics, x_rssi_m: float, k: int, half_width_m: float):
        """(the two left-overs' product ((m/s^2)^4: each summed over samples and stations), the
        train, the RSSI's fit) k spacings along, the RSSI sought within half_width_m of x_rssi_m + k
        spacings, or None."""
        nonlocal runs
        cand = dataclasses.replace(train, x0_m=train.x0_m + k * spacing)
        try:
            check_whole_pass(meas, cand, span_m)
        except ScenarioError:
            return None
        smooth = locate.smooth_response(meas, base, cand, run)
        fitted = locate.refine(meas, x_rssi_m + k * spacing, base, cand, model, run=run, smooth=smooth, kind=kind,
                               half_width_m=half_width_m)
        runs += 2
        modelled_low = locate.bandpassed(smooth, fs, quasi_static)
        scale = np.sum(measured_low * modelled_low, axis=0) / np.maximum(np.sum(modelled_low ** 2, axis=0), 1e-300)
        low = float(np.sum((measured_low - scale * modelled_low) ** 2))
        return low * float(np.min(fitted.residual)), cand, fitted

    # each candidate's own RSSI first (its strikes' times, sought as widely as the second stage
    # does), then its whole spacings
    first = [left_over(t, x, 0, locate.SEARCH_HALF_WIDTH_M) for t, x in candidates]
    first = [f for f in first if f is not None]
    if not first:
        return candidates[0][0], runs, None
    here = min(first, key=lambda f: f[0])
    train, x_rssi = here[1], here[2].x_m
    tried = {0: here}
    for k in (-1, 1):
        tried[k] = left_over(train, x_rssi, k, 0.5 * spacing)

    def best_shift() -> int:
        return min((v[0], j) for j, v in tried.items() if v is not None)[1]

    for direction in (-1, 1):
        k = direction
        while abs(k) < SLEEPER_SHIFTS_MAX and tried.get(k) is not None and best_shift() == k:
            k += direction
            tried[k] = left_over(train, x_rssi, k, 0.5 * spacing)
    k = best_shift()
    if k != 0 and tried[k][0] > (1.0 - SHIFT_MIN_GAIN) * here[0]:
        k = 0
    return tried[k][1], runs, dataclasses.replace(tried[k][2], twin_runs=0)


_FIRST_FREQUENCY_HZ = {}


def first_loaded_frequency_hz(base: dict) -> float:
    """The first loaded frequency (Hz) of the bridge model of ``base``, with its track
    (TrackBridgeModel.loaded_bridge_frequencies_Hz; the train plays no part in it), computed once
    per bridge and track in a process (0.4-0.6 s)."""
    track = {k: v for k, v in (base.get("track") or {}).items() if not k.endswith("_length_m")}
    key = json.dumps([base.get("bridge"), track], sort_keys=True, default=str)
    if key not in _FIRST_FREQUENCY_HZ:
        _FIRST_FREQUENCY_HZ[key] = float(build_simulation(base).track_bridge.loaded_bridge_frequencies_Hz(1)[0])
    return _FIRST_FREQUENCY_HZ[key]


def _stages_one(model, meas, train, span_m, base, run):
    """The twin's background (with a bridge model) and the first stage for one kinematics."""
    smooth = None if base is None else locate.smooth_response(meas, base, train, run)
    excess = meas.acc_mps2 if smooth is None else meas.acc_mps2 - smooth
    return smooth, detect.detect(meas.t_s, meas.sample_rate_hz, excess, train, span_m, model)


def _run_length(scenario: dict) -> tuple[str, float | None]:
    """(the scenario but for how long it runs, its run length in s or None for its natural end):
    two runs with the same first part are the same run, the shorter one its first seconds (the exit
    track, cut to the run's end, is longer under the longer run's train, beyond its wheels)."""
    s = dict(scenario, run={k: v for k, v in (scenario.get("run") or {}).items() if k != "duration_s"},
             track={k: v for k, v in (scenario.get("track") or {}).items() if k != "exit_length_m"})
    duration = (scenario.get("run") or {}).get("duration_s")
    return json.dumps(s, sort_keys=True, default=repr), None if duration is None else float(duration)


def once_per_scenario(run):
    """``run`` (scenario -> AccelRecord) that runs each scenario once and hands out its record again
    when asked for the same scenario, or its first seconds when asked for the same run made shorter
    (_run_length; the records are only read): a pass's stages ask for some twin runs twice (the
    chosen train's defect-free pass, in the sleeper check and again before the last first stage; the
    template where the second stage fitted it, in taking its response off the record
    (locate.fitted_response) and in bringing the table to the pass (table_at_pass.py)), and its
    kinematics fits the same reference pass at different lengths (kinematics.reference_extent)."""
    records = {}

    def run_once(scenario: dict):
        key, duration = _run_length(scenario)
        made = records.setdefault(key, {})
        if duration in made:
            return made[duration]
        longer = [d for d in made if d is not None and duration is not None and d >= duration]
        if longer:
            rec = made[min(longer)]
            keep = rec.t_s <= duration + 1e-9
            return dataclasses.replace(rec, t_s=rec.t_s[keep], acc_mps2=rec.acc_mps2[keep])
        made[duration] = run(scenario)
        return made[duration]
    return run_once


def estimate_pass(model: FinderModel, meas: Measurement, train: TrainKinematics | None, span_m: float,
                  base: dict | None = None, refine: bool = True, run=twin_runs.run_accel,
                  train_given: bool = False) -> PassEstimate:
    """The estimate of one pass (module doc); ``run(scenario) -> AccelRecord`` runs the twin (in
    this process by default; each scenario once: once_per_scenario). ``train_given``: ``train`` is
    exact (an axle counter's), not a prior: it is not estimated. Where the first stage finds a
    strong RSSI, its strikes set the train's speed and the start is fitted again without them
    (STRIKES_MIN_SCORE); with no speed told, also where it finds one only at the strikes' own speed
    (_strikes_at_their_speed)."""
    estimate = base is not None and not train_given
    run = once_per_scenario(run)
    if base is not None:
        model.check(base)
    if estimate:
        prior = train
        train = estimate_kinematics(meas, base, prior, run)
    if train is None:
        raise ScenarioError("--speed-kmh", None, "a speed and axle positions, or a scenario with the bridge model")
    check_whole_pass(meas, train, span_m)
    smooth, det = _stages_one(model, meas, train, span_m, base, run)
    det_train = train
    if estimate and prior is None and det.score < STRIKES_MIN_SCORE:
        det_train, det = _strikes_at_their_speed(model, meas, train, span_m, smooth, det)
        if det.score < STRIKES_MIN_SCORE:
            check_speed_told_apart(train)
    if estimate and det.score >= STRIKES_MIN_SCORE:
        train, refitted = _refit_without_the_rssi(model, meas, train, span_m, base, run, smooth, det, det_train)
        smooth, det = _stages_one(model, meas, train, span_m, base, run)
    else:
        refitted = None
    train = calibrated(train, model)
    est = PassEstimate(meas.stations, meas.sample_rate_hz, train, float(span_m), smooth is not None, det,
                       background_runs=0 if smooth is None else 1, background_mps2=smooth)
    if not det.present or base is None or not refine:
        return est
    # a pass refitted without its RSSI has its second stage from the refit's last step, where the
    # template was run at the RSSI's place with this train; another's from the first stage's peaks
    est.refinement = (refitted if refitted is not None else
                      locate.refine_from_peaks(meas, det, base, train, model, run=run, smooth=smooth))
    est.size, est.table_factors, runs = table_at_pass.estimate(meas, base, train, model, est.refinement, smooth, run)
    est.refinement.twin_runs += runs
    return est


__all__ = ["check_speed_told_apart", "check_whole_pass", "estimate_pass", "scenario_kinematics"]
