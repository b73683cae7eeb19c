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
from .kinematics import TrainKinematics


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
    Strikes outside the record are left out of the average."""
    n, n_st = bp.shape
    w = max(1, int(round(ring_s * fs_hz)))
    k = np.rint((np.nan_to_num(strike_t_s, nan=-1e9) - t0_s) * fs_hz).astype(np.int64)
    idx = k[:, :, None] + np.arange(w)[None, None, :]                  # X, N, W
    inside = (idx >= 0) & (idx < n)
    seg = np.where(inside[..., None], bp[np.clip(idx, 0, n - 1)], 0.0)  # X, N, W, S
    count = np.maximum(inside.sum(axis=1), 1)                           # X, W
    mean = seg.sum(axis=1) / count[..., None]
    return np.sum(count[..., None] * mean ** 2, axis=(1, 2))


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


def strikes_kinematics(t_s: np.ndarray, fs_hz: float, acc_mps2: np.ndarray, train: TrainKinematics,
                       span_m: float, model: FinderModel, half_width: float = 0.05,
                       step: float = 0.0002) -> tuple[float, float]:
    """The train's speed at t = 0 (m/s) and its speed change (m/s^2) that line up an RSSI's strikes
    best: the comb's peak over the span (and a little beyond it, so that the start's error is
    absorbed). Only the defect's place relative to the train enters the strike times, so they come
    out of the long axle spacings (17 m between a car's bogies) without the start.

    Speeds train.speed_mps (1 +- half_width) in steps of 10 ``step``, with the train's speed change
    and with none (a first fit's speed change can be wrong by as much as the range it searched:
    measured -0.93 m/s^2 for a three-car train at constant speed whose 1.5 mm RSSI rang the deck);
    then, with the better of the two, speeds within 10 ``step`` of the best in ``step``. The speed
    change is not sought finer here: a car's four strikes span too short a time to tell it (the
    comb's peak then chose the end of any range tried), and the kinematics fit after this one
    seeks it along the ridge of equal speed (kinematics.estimate_kinematics)."""
    bp = bandpassed(acc_mps2, fs_hz, model.band_hz)
    bp = bp / robust_sigma(bp)
    x = np.arange(-2.0, span_m + 2.0 + 1e-9, model.grid_step_m)

    def peak(v, a):
        moved = TrainKinematics(float(v), train.x0_m, train.axle_offsets_m, float(a))
        return float(coherent_comb(bp, float(t_s[0]), fs_hz, moved.axle_times_s(x), model.ring_s).max())

    coarse = [(peak(v, a), float(v), float(a)) for a in sorted({float(train.acceleration_mps2), 0.0})
              for v in train.speed_mps * (1.0 + np.arange(-half_width, half_width + 1e-12, 10 * step))]
    _, v_best, a = max(coarse)
    fine = v_best * (1.0 + np.arange(-10 * step, 10 * step + 1e-12, step))
    return float(fine[int(np.argmax([peak(v, a) for v in fine]))]), a


def detect(t_s: np.ndarray, fs_hz: float, acc_mps2: np.ndarray, train: TrainKinematics, span_m: float,
           model: FinderModel) -> Detection:
    """Score and first-stage position of an RSSI on a span of ``span_m`` (m) from the deck
    accelerations ``acc_mps2`` (samples x stations, sampled at ``fs_hz`` from t_s[0] s) of a pass
    of ``train``, with the model's band, window, grid and threshold."""
    bp = bandpassed(acc_mps2, fs_hz, model.band_hz)
    bp = bp / robust_sigma(bp)
    x = np.arange(model.end_margin_m, span_m - model.end_margin_m + 1e-9, model.grid_step_m)
    c = coherent_comb(bp, float(t_s[0]), fs_hz, train.axle_times_s(x), model.ring_s)
    dof = max(1, int(round(model.ring_s * fs_hz))) * bp.shape[1]
    # Score: the peak over the median of C along the span (what every x shares: sleeper passing,
    # the smooth-rail response) in standard deviations sqrt(2 dof) of the noise-only chi-square.
    z = (c - np.median(c)) / np.sqrt(2.0 * dof)
    i = int(np.argmax(z))
    return Detection(float(z[i]), bool(z[i] > model.threshold), float(model.threshold), float(x[i]), x, z,
                     peak_half_width_m(x, z, model.grid_step_m))
