"""First stage: is there an RSSI, and where? A matched filter on the train's axle pattern.

Physics: every axle i (position x_i0 at t = 0, speed v) strikes a defect at x at
t_i(x) = (x - x_i0) / v (the RSSI bridge paper, section 2: the wheel-rail impact at the RSSI),
and each strike rings the deck in its higher modes for a few tens of ms. The smooth-rail deck
response of a passing train lies in the first bridge modes (paper section 4.4: T1 = 0.18 s,
f2 about 22 Hz on the calibrated bridge), the impacts' response above them (measured on the
twin: 40-60 Hz and up, the same shape for every depth and length). So:

1. band-pass each station's acceleration above the bridge's first two modes (the model's ``band_hz``) and
   divide by its robust noise level (1.4826 x median absolute value), so that stations with
   different noise weigh alike;
2. for every candidate position x on the span, cut a window of ``ring_s`` after each axle's
   strike time t_i(x) from every station, average the windows over the axles and take the
   energy of that average: C(x) (:func:`coherent_comb`). The strike response adds up
   coherently, the noise does not: the matched filter (Turin 1960, "An introduction to matched
   filters", IRE Trans. Inf. Theory 6(3)) for a pulse repeated at the train's pattern of strike
   times, with the pulse shape estimated from the data (a comb whose teeth are the axles);
   summing the energies instead (incoherently) scored a 1 mm cavity at 0.05 m/s^2 noise only
   2-3 background sigmas on the twin, the coherent average 4-6;
3. the position is the argmax of C over the span (ends excluded: the axles' entry and exit
   form the same comb at x = 0 and x = L), the score the peak's height over the median of C
   along the span in standard deviations of the noise-only chi-square, sqrt(2 dof).

The band, the window, the candidate grid and the threshold are the finder model's
(ttbi_inspect.model.finder_model: ``band_hz``, ``ring_s``, ``end_margin_m``, ``grid_step_m``,
``threshold``, chosen from defect-free runs with sensor noise by ttbi_inspect.offline.tune).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from ..model.finder_model import FinderModel
from .comb_kernel import comb_energy
from .kinematics import ACCELERATIONS_MPS2, TrainKinematics, mid_pass_time_s


@dataclass
class Detection:
    """The first stage's outcome, with its evidence: the comb C(x) over the candidate positions."""

    score: float
    present: bool
    threshold: float
    x_m: float                 # first-stage position (argmax of the comb)
    x_grid_m: np.ndarray
    comb: np.ndarray           # C(x), normalised to the background (robust sigmas)
    sigma_m: float             # half-width of the comb peak at half its height (at least the grid step)
    dof: int = 1               # degrees of freedom of C for noise alone (window samples x stations)


def band(band_hz: tuple, fs_hz: float) -> tuple[float, float]:
    """The band-pass (Hz) of ``band_hz`` at sample rate fs: its upper edge at most 0.45 fs."""
    return band_hz[0], min(band_hz[1], 0.45 * fs_hz)


def bandpassed(acc_mps2: np.ndarray, fs_hz: float, band_hz: tuple) -> np.ndarray:
    """Zero-phase 4th-order Butterworth band-pass of each column (m/s^2) in ``band_hz`` (:func:`band`)."""
    lo, hi = band(band_hz, fs_hz)
    sos = signal.butter(4, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
    return signal.sosfiltfilt(sos, np.asarray(acc_mps2, dtype=float), axis=0)


def robust_sigma(x: np.ndarray) -> np.ndarray:
    """1.4826 x median |x - median| per column: the noise level, little moved by a few impacts."""
    med = np.median(x, axis=0)
    return np.maximum(1.4826 * np.median(np.abs(x - med), axis=0), 1e-12)


def coherent_comb(bp: np.ndarray, t0_s: float, fs_hz: float, strike_t_s: np.ndarray, ring_s: float) -> np.ndarray:
    """C(x): the axle-averaged window after the strike times t_i(x) (samples x stations), its
    energy times the number of axles averaged. ``bp``: band-passed accelerations in noise sigmas
    sampled at ``fs_hz`` from ``t0_s``; ``strike_t_s``: when each axle reaches each candidate
    position x (candidates x axles, s; TrainKinematics.axle_times_s; NaN: never).

    Averaging the N windows keeps the strike response (the same for every axle) and divides the
    noise variance by N; for noise alone C is chi-square with (window samples x stations) degrees
    of freedom (a generalised likelihood-ratio detector for an unknown pulse repeated at known
    delays, the matched filter of Turin 1960 with the pulse estimated from the data).
    Strikes outside the record are left out of the average: the record is read with w zeros
    before and after it (w the window's samples), and each sample's count of axles is of those
    inside. With S_x the sum over the axles (count N_x), N_x mean^2 = S_x^2 / N_x (comb_kernel)."""
    n, n_st = bp.shape
    w = max(1, int(round(ring_s * fs_hz)))
    k = np.rint((np.nan_to_num(strike_t_s, nan=-1e9) - t0_s) * fs_hz)
    k = np.clip(k, -w, n).astype(np.int64) + w                          # X, N: into the padded record
    padded = np.concatenate([np.zeros((w, n_st)), bp, np.zeros((w, n_st))])
    return comb_energy(padded, np.ascontiguousarray(k), w, n)


def comb_dof(model: FinderModel, fs_hz: float, stations: int) -> int:
    """Degrees of freedom of C for noise alone: the window's samples times the stations."""
    return max(1, int(round(model.ring_s * fs_hz))) * stations


def comb_peak_sigma(excess: float, dof: int) -> float:
    """The standard deviation of C at a peak ``excess`` above its noise-alone mean: C is then a
    non-central chi-square of ``dof`` degrees of freedom and non-centrality lambda = excess, of
    variance 2 dof + 4 lambda (a strong RSSI's comb is sure of its peak, a weak one's is not)."""
    return float(np.sqrt(2.0 * dof + 4.0 * max(excess, 0.0)))


def peak_half_width_m(x_m: np.ndarray, z: np.ndarray, floor_m: float) -> float:
    """Half-width (m) of the peak of z(x) at half its height over the median: the first stage's
    position uncertainty (at least ``floor_m``, the grid step)."""
    i = int(np.argmax(z))
    half = 0.5 * z[i]
    lo, hi = i, i
    while lo > 0 and z[lo - 1] >= half:
        lo -= 1
    while hi < z.size - 1 and z[hi + 1] >= half:
        hi += 1
    return float(max(0.5 * (x_m[hi] - x_m[lo]), floor_m))


STRIKES_COARSE_GRID = 5
"""The strikes' coarse searches take every this many of the model's candidate positions (0.1 m:
a comb's peak is as wide as its window after the strikes, ring_s x v, 0.5 m at 60 km/h), the fine
ones all."""
STRIKES_ACCELERATION_STEP_MPS2 = 0.1
STRIKES_TIME_RESOLUTION_S = 0.002
"""The strikes tell the train's speed change where a change of STRIKES_ACCELERATION_STEP_MPS2
moves the first and last strikes by at least STRIKES_TIME_RESOLUTION_S (s) against the middle
ones (a T^2 / (8 v), T the train's length over its speed): measured, the comb's peak chose the end
of a +-0.2 m/s^2 range for a one-car train at 66 km/h (1.6 ms for 0.2 m/s^2) and peaked sharply at
the true change for a three-car one at 82 km/h (56 ms for 0.93 m/s^2)."""


def strikes_kinematics(t_s: np.ndarray, fs_hz: float, acc_mps2: np.ndarray, train: TrainKinematics,
                       span_m: float, model: FinderModel, half_width: float = 0.05,
                       step: float = 0.0002) -> tuple[float, float, bool]:
    """The train's speed at t = 0 (m/s) and its speed change (m/s^2) that line up an RSSI's strikes
    best: the comb's peak over the span (and a little beyond it, so that the start's error is
    absorbed), the train at each speed tried where the first fit had it at mid-pass
    (kinematics.mid_pass_time_s; from its start, a first fit 48 % fast put the RSSI 12 m off the
    span). Only the defect's place relative to the train enters the strike times, so they come out
    of the long axle spacings (17 m between a car's bogies) without the start.

    Speeds train.speed_mps (1 +- half_width) in steps of 10 ``step``, with the train's speed change
    and with none (a first fit's speed change can be wrong by as much as the range it searched:
    measured -0.93 m/s^2 for a three-car train at constant speed whose 1.5 mm RSSI rang the deck);
    then, with the better of the two, speeds within 10 ``step`` of the best in ``step``; where the
    strikes tell the speed change (STRIKES_TIME_RESOLUTION_S), speed changes over the whole range
    in STRIKES_ACCELERATION_STEP_MPS2 and a tenth of it, each with the speed at the strikes' mean
    time (where they tell it) searched the same way. Where the best lines the strikes up by less
    than START_SIGMAS standard deviations of the comb's peak (start_positions) better than the
    train's own speed and speed change do, these are returned (measured: a 0.42 mm x 28 mm bulge
    under one car, its four strikes lined up best 4.9 % off a first fit right to 0.3 %). Returns
    (v, a, whether the strikes told a)."""
    bp = bandpassed(acc_mps2, fs_hz, model.band_hz)
    bp = bp / robust_sigma(bp)
    fine_x = np.arange(-2.0, span_m + 2.0 + 1e-9, model.grid_step_m)
    coarse_x = fine_x[::STRIKES_COARSE_GRID]
    t0 = float(t_s[0])
    t_mid = mid_pass_time_s(span_m, train.x0_m, train.axle_offsets_m, train.speed_mps, float(t_s[-1] - t0))
    x_mid = train.x0_m + train.speed_mps * t_mid + 0.5 * train.acceleration_mps2 * t_mid ** 2

    def comb(v, a, x=fine_x):
        # the train where the first fit had it at mid-pass, which its fit is surest of
        moved = TrainKinematics(float(v), x_mid - v * t_mid - 0.5 * a * t_mid ** 2, train.axle_offsets_m, float(a))
        c = coherent_comb(bp, t0, fs_hz, moved.axle_times_s(x), model.ring_s)
        i = int(np.argmax(c))
        return float(c[i]), moved, float(x[i])

    coarse = [(comb(v, a, coarse_x)[0], float(v), float(a)) for a in sorted({float(train.acceleration_mps2), 0.0})
              for v in train.speed_mps * (1.0 + np.arange(-half_width, half_width + 1e-12, 10 * step))]
    _, v_best, a = max(coarse)
    fine = [(comb(v, a)[0], float(v), a) for v in v_best * (1.0 + np.arange(-10 * step, 10 * step + 1e-12, step))]
    best = max(fine)
    duration_s = -float(train.axle_offsets_m[-1]) / best[1]
    told = STRIKES_ACCELERATION_STEP_MPS2 * duration_s ** 2 / (8.0 * best[1]) >= STRIKES_TIME_RESOLUTION_S
    if told:
        # speed changes over the whole range on the coarse positions, then about the best on all
        centre = best
        for a_step, a_range, v_step, x in ((STRIKES_ACCELERATION_STEP_MPS2, 1.0, 10 * step, coarse_x),
                                           (0.1 * STRIKES_ACCELERATION_STEP_MPS2, STRIKES_ACCELERATION_STEP_MPS2, step,
                                            fine_x)):
            _, v0, a0 = centre
            _, moved, x_peak = comb(v0, a0)
            t_strikes = float(np.nanmean(moved.axle_times_s([x_peak])[0])) - t0
            v_mid = v0 + a0 * t_strikes
            steps = a0 + a_step * np.arange(-round(a_range / a_step), round(a_range / a_step) + 1)
            centre = max((comb(v - a * t_strikes, a, x)[0], float(v - a * t_strikes), float(a))
                         for a in np.clip(steps, *ACCELERATIONS_MPS2)
                         for v in v_mid * (1.0 + np.arange(-10 * v_step, 10 * v_step + 1e-12, v_step)))
        best = max(best, centre)
    # only strikes that line up clearly better than at the train's own kinematics tell them
    dof = comb_dof(model, fs_hz, bp.shape[1])
    if best[0] - comb(train.speed_mps, train.acceleration_mps2)[0] < START_SIGMAS * comb_peak_sigma(best[0] - dof, dof):
        return float(train.speed_mps), float(train.acceleration_mps2), False
    return best[1], best[2], told


def detect(t_s: np.ndarray, fs_hz: float, acc_mps2: np.ndarray, train: TrainKinematics, span_m: float,
           model: FinderModel) -> Detection:
    """Score and first-stage position of an RSSI on a span of ``span_m`` (m) from the deck
    accelerations ``acc_mps2`` (samples x stations, sampled at ``fs_hz`` from t_s[0] s) of a pass
    of ``train``, with the model's band, window, grid and threshold."""
    bp = bandpassed(acc_mps2, fs_hz, model.band_hz)
    bp = bp / robust_sigma(bp)
    x = np.arange(model.end_margin_m, span_m - model.end_margin_m + 1e-9, model.grid_step_m)
    c = coherent_comb(bp, float(t_s[0]), fs_hz, train.axle_times_s(x), model.ring_s)
    dof = comb_dof(model, fs_hz, bp.shape[1])
    # Score: the peak over the median of C along the span (what every x shares: sleeper passing,
    # the smooth-rail response) in standard deviations sqrt(2 dof) of the noise-only chi-square.
    z = (c - np.median(c)) / np.sqrt(2.0 * dof)
    i = int(np.argmax(z))
    return Detection(float(z[i]), bool(z[i] > model.threshold), float(model.threshold), float(x[i]), x, z,
                     peak_half_width_m(x, z, model.grid_step_m), dof)


START_SIGMAS = 2.0
"""The second stage starts from the comb's peaks within this many of the highest one's standard
deviations below it (start_positions)."""


def start_positions(det: Detection, separation_m: float, most: int) -> list:
    """Where the second stage starts (m): the comb's highest peak, and its other local peaks as high
    as it within START_SIGMAS of its spread, each farther than ``separation_m`` from those before
    (at most ``most``, highest first). The spread of the comb at a peak of height z (noise-only
    sigmas sqrt(2 dof) above the median, ``dof`` degrees of freedom): comb_peak_sigma of the excess
    z sqrt(2 dof), in those sigmas sqrt(1 + 2 z sqrt(2 / dof)): a weak or short RSSI's comb can be
    flat over a metre (measured: a 0.62 mm x 40 mm bulge at 9.20 m under three cars at 157 km/h,
    z = 14.3 at 9.88 m and 10.9 at the bulge)."""
    z, x = det.comb, det.x_grid_m
    top = float(z.max())
    unit = np.sqrt(2.0 * max(det.dof, 1))
    floor = top - START_SIGMAS * comb_peak_sigma(top * unit, max(det.dof, 1)) / unit
    peaks = [i for i in range(1, z.size - 1) if z[i] >= z[i - 1] and z[i] >= z[i + 1] and z[i] >= floor]
    out = []
    for i in sorted(peaks, key=lambda j: -z[j]):
        if all(abs(x[i] - y) > separation_m for y in out):
            out.append(float(x[i]))
        if len(out) == most:
            break
    return out if det.x_m in out else [det.x_m] + out[:most - 1]
