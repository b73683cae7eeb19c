"""The RSSI's part of a run: a run with the RSSI minus the smooth run at the same speed, for the
train's load on the rail and for the deck accelerations, and what the deck feels of the first.

The model is linear between the wheel-rail contact and the deck (rail, pad, sleeper, ballast,
deck; docs/model.md), and a smooth run and a run with the RSSI share the same sleeper passing and
moving loads, so their difference is what the RSSI adds. Both records are on the same grid: the
deck's sensor samples, and the coarse steps of the train's load (ttbi_studies.sampled).

- :func:`force_change_N`, :func:`deck_part_mps2`: the differences;
- :func:`lowpass`: the zero-phase 4th-order Butterworth low-pass of
  ttbi_contact.assessment.force_filter (forward and backward: gain 1/2 at the cut-off);
- :func:`band_limited_peak_N`: the largest |change| after that low-pass: the part of the force
  change in the band the deck passes;
- :func:`largest_lobe_impulse_Ns`: the impulse (N s) of the largest stretch of one sign: the
  unloading impulse of a wheel that drops into a cavity (negative) or the strike after it;
- :func:`energy_share_below`, :func:`energy_quantile_Hz`: how much of a record's energy
  (sum |X(f)|^2 over the one-sided spectrum of the zero-padded record) lies below a frequency,
  and the frequency below which a given share lies: the band a deck record occupies.
"""

from __future__ import annotations

import math

import numpy as np

FILTER_ORDER = 4


def _aligned(a, b) -> tuple:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = min(a.shape[0], b.shape[0])
    return a[:n], b[:n]


def force_change_N(load_rssi_N, load_smooth_N) -> np.ndarray:
    """The train's load with the RSSI minus the smooth run's (N), over the samples both have."""
    a, b = _aligned(load_rssi_N, load_smooth_N)
    return a - b


def deck_part_mps2(acc_rssi_mps2, acc_smooth_mps2) -> np.ndarray:
    """The deck accelerations with the RSSI minus the smooth run's (samples x stations, m/s^2)."""
    a, b = _aligned(acc_rssi_mps2, acc_smooth_mps2)
    return a - b


def lowpass(x, step_s: float, cutoff_Hz: float) -> np.ndarray:
    """Zero-phase low-pass (4th-order Butterworth, forward and backward) at ``cutoff_Hz`` of a record
    sampled every ``step_s`` (s); unchanged when the cut-off is at or above the Nyquist frequency."""
    from scipy.signal import butter, sosfiltfilt
    x = np.asarray(x, dtype=float)
    fs = 1.0 / step_s
    if cutoff_Hz >= 0.5 * fs:
        return x.copy()
    sos = butter(FILTER_ORDER, cutoff_Hz, btype="low", fs=fs, output="sos")
    return sosfiltfilt(sos, x, axis=0)


def band_limited_peak_N(change_N, step_s: float, cutoff_Hz: float) -> float:
    """max |lowpass(change)| (N): the part of a force change in the band up to ``cutoff_Hz``."""
    return float(np.max(np.abs(lowpass(change_N, step_s, cutoff_Hz))))


def largest_lobe_impulse_Ns(x, step_s: float, sign: int = -1) -> float:
    """The largest |sum of x| x step_s over the stretches of consecutive samples with the sign
    ``sign`` (-1: negative, +1: positive); 0 when there is none. For interval means
    (ttbi_studies.sampled) this is the impulse (N s) of the stretch."""
    x = np.asarray(x, dtype=float) * (1 if sign > 0 else -1)
    if x.size == 0:
        return 0.0
    keep = x > 0.0
    if not keep.any():
        return 0.0
    # stretches of consecutive kept samples: their sums by cumulative sums at the stretch edges
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(int), [0]])))
    starts, ends = edges[0::2], edges[1::2]
    cum = np.concatenate([[0.0], np.cumsum(np.where(keep, x, 0.0))])
    return float(np.max(cum[ends] - cum[starts]) * step_s)


def _energy(x, step_s: float) -> tuple:
    x = np.asarray(x, dtype=float)
    nfft = 1 << int(math.ceil(math.log2(max(2, 2 * x.size))))
    return np.fft.rfftfreq(nfft, step_s), np.abs(np.fft.rfft(x, nfft)) ** 2


def energy_share_below(x, step_s: float, f_Hz: float) -> float:
    """Share (0..1) of the record's energy at frequencies below ``f_Hz`` (module doc); 1 for a
    record of zeros."""
    f, e = _energy(x, step_s)
    total = float(e.sum())
    return 1.0 if total == 0.0 else float(e[f < f_Hz].sum() / total)


def energy_quantile_Hz(x, step_s: float, share: float) -> float:
    """The lowest frequency (Hz, a bin of the zero-padded spectrum) below and at which ``share``
    (0 < share <= 1) of the record's energy lies."""
    if not 0.0 < share <= 1.0:
        raise ValueError(f"share: got {share!r}; need 0 < share <= 1")
    f, e = _energy(x, step_s)
    total = float(e.sum())
    if total == 0.0:
        return 0.0
    cum = np.cumsum(e) / total
    return float(f[min(int(np.searchsorted(cum, share - 1e-12)), f.size - 1)])
