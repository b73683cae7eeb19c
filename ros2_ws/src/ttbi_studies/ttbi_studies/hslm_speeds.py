"""The speeds of the EN 1991-2 dynamic check (6.4.6.2) for one HSLM train: the range, the
resonance speeds and the grid that resolves their peaks.

EN 1991-2 (Eurocode 1, traffic loads on bridges):

- 6.4.6.2(1): a series of speeds up to the Maximum Design Speed, in general 1.2 times the
  maximum line speed at the site;
- 6.4.6.2(3): from 40 m/s (144 km/h) up to the Maximum Design Speed, with smaller speed steps
  in the vicinity of the resonant speeds (the start is lower where the user gives one);
- 6.4.4, eq. (6.9): the resonant speeds v_i = n0 lambda_i, lambda_i = D / i the principal
  wavelengths of the train's excitation (i = 1, 2, 3, ...), n0 the bridge's first natural
  frequency (loaded with the permanent loads, 6.4.2) and D the train's coach length.

The grid rule (:func:`speed_grid_kmh`), stated here and in docs/assessment.md:

1. every multiple of BASE_STEP_KMH (5 km/h) in [v_start, v_max], and both ends;
2. around every resonant speed v_i = n0 D / i: v_i itself and v_i (1 + k w / 4), k = -4 ... 4,
   those of them inside [v_start, v_max] (a resonance just outside the range still has the
   flank of its peak inside), where w = max(zeta, 0.44 / (i (N + 1))) is the relative
   half-width at half power of the resonance peak: zeta (the first mode's damping ratio) for
   a peak set by damping, 0.44 / (i (N + 1)) for one set by the train's N + 1 repeated coach
   loads (the peak of a sum of K equal pulses, |sum_k exp(i k phi)| = |sin(K phi / 2) /
   sin(phi / 2)|, is at half power at phi = 2.78 / K, a relative speed change of
   2.78 / (2 pi i K) = 0.44 / (i K)). The step w / 4 misses the top of a peak of that width
   by at most 1.5 % (a Lorentzian 1 / (1 + (delta / w)^2) sampled every w / 4 is at least
   1 / (1 + 1/64) of its top).
"""

from __future__ import annotations

import math

import numpy as np

EN1991_START_MPS = 40.0
"""EN 1991-2 6.4.6.2(3): the series of speeds starts at 40 m/s."""
DESIGN_SPEED_FACTOR = 1.2
"""EN 1991-2 6.4.6.2(1): the Maximum Design Speed is 1.2 x the maximum line speed."""
BASE_STEP_KMH = 5.0
"""The grid's step away from resonances (km/h)."""
POINTS_EACH_SIDE = 4
"""Speeds either side of a resonant speed, w / 4 apart (the peak's half-width w covered)."""
MAX_HALF_WIDTH = 0.5
"""Resonant speeds up to this relative distance outside the range are refined too (the points of
their peak that fall inside the range): a peak just above the Maximum Design Speed still rises
inside the range."""
PULSE_HALF_POWER = 0.44
"""2.78 / (2 pi): the half-power half-width of K equal periodic pulses is 0.44 / K of the
harmonic's order (module doc)."""


def resonant_speeds_kmh(n0_hz: float, coach_length_m: float, v_min_kmh: float, v_max_kmh: float) -> list:
    """(i, v_i km/h) for every v_i = n0 D / i (EN 1991-2 eq. (6.9)) in [v_min, v_max], i ascending."""
    out = []
    i = max(1, math.ceil(3.6 * n0_hz * coach_length_m / v_max_kmh - 1e-12))
    while True:
        v = 3.6 * n0_hz * coach_length_m / i
        if v < v_min_kmh - 1e-9:
            break
        if v <= v_max_kmh + 1e-9:
            out.append((i, v))
        i += 1
    return out


def resonance_half_width(damping_ratio: float, harmonic: int, repeats: int) -> float:
    """w: the relative half-power half-width of the resonance peak at harmonic i of a train of
    ``repeats`` equal coach loads on a mode of damping ratio zeta (module doc, rule 2)."""
    return max(float(damping_ratio), PULSE_HALF_POWER / (harmonic * repeats))


def speed_grid_kmh(v_start_kmh: float, v_max_kmh: float, n0_hz: float, coach_length_m: float,
                   intermediate_coaches: int, damping_ratio: float) -> np.ndarray:
    """The speeds (km/h, ascending, rounded to 0.01 km/h) of one train's check (module doc)."""
    lo, hi = float(v_start_kmh), float(v_max_kmh)
    base = BASE_STEP_KMH * np.arange(math.ceil(lo / BASE_STEP_KMH - 1e-9), math.floor(hi / BASE_STEP_KMH + 1e-9) + 1)
    speeds = [lo, hi, *base]
    for i, v in resonant_speeds_kmh(n0_hz, coach_length_m, lo / (1.0 + MAX_HALF_WIDTH), hi / (1.0 - MAX_HALF_WIDTH)):
        w = resonance_half_width(damping_ratio, i, intermediate_coaches + 1)
        speeds += [v * (1.0 + k * w / POINTS_EACH_SIDE) for k in range(-POINTS_EACH_SIDE, POINTS_EACH_SIDE + 1)]
    speeds = np.round(np.asarray(speeds, dtype=float), 2)
    return np.unique(speeds[(speeds >= round(lo, 2)) & (speeds <= round(hi, 2))])
