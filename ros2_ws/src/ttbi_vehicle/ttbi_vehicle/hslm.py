"""The ten High Speed Load Model trains HSLM-A1 ... A10 of EN 1991-2 (Eurocode 1, traffic loads
on bridges; the dynamic analysis of 6.4.6 takes them): their axle geometry and point forces.

Source. EN 1991-2 defines HSLM-A by a table of four numbers per train (in EN 1991-2:2003
Table 6.3 with Figure 6.12; Annex E, Table E.1 and Figure E.2 in the later numbering) and a
figure of the fixed power car and end coach geometry. The values here are those of that table
and figure as CALDINTAV tabulates them axle by axle (the railway bridge dynamics program of the
Computational Mechanics Group of the Technical University of Madrid, Software Impacts 2024;
repository SoftwareImpacts/SIMPAC-2024-175, files caldintav/trains/a01.def ... a10.def); the
ten files were read axle by axle and every axle of every train is reproduced by
:func:`hslm_axle_positions_m` (tests/test_hslm.py holds the rule to those positions).

Table (N intermediate coaches, coach length D in m, bogie axle spacing d in m, point force P in kN)::

    A1 18 18 2.0 170    A2 17 19 3.5 200    A3 16 20 2.0 180    A4 15 21 3.0 190    A5 14 22 2.0 170
    A6 13 23 2.0 180    A7 13 24 2.0 190    A8 12 25 2.5 190    A9 11 26 2.0 210    A10 11 27 2.0 210

Fixed geometry (the figure), the same at both ends of the train (it is symmetric), from the
leading axle:

- power car: four axles at 0, 3, 14 and 17 m (two bogies with 3 m axle spacing, 11 m between
  their inner axles);
- 3.525 m from the power car's last axle to the end coach's first axle; the end coach's own
  bogie has the axle spacing d;
- the articulated (shared) bogies, N + 1 of them, axle spacing d, their centres at
  17 + 3.525 / 2 + k D (k = 1 ... N + 1): D is measured from the middle of the 3.525 m gap,
  so the end coach, the N intermediate coaches and the other end coach each span D;
- then the other end coach's own bogie and the other power car, mirrored.

That is 2 N + 14 axles, each carrying P; the train is 2 (17 + 3.525 / 2) + (N + 2) D long
from its first axle to its last (A1: 397.525 m, A10: 388.525 m). This project's models are
per rail (half track), so each axle's force on the rail is P / 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POWER_CAR_AXLES_M = (0.0, 3.0, 14.0, 17.0)
"""Axle positions of the power car from its first axle (m): EN 1991-2, HSLM-A figure."""
POWER_CAR_TO_END_COACH_M = 3.525
"""From the power car's last axle to the end coach's first axle (m): the same figure."""
POWER_CAR_BOGIE_SPACING_M = 3.0
"""Axle spacing of the power car's bogies (m)."""


@dataclass(frozen=True)
class HslmTrain:
    """One HSLM-A train: EN 1991-2, Table E.1 (2003 edition: Table 6.3)."""

    name: str                     # "A1" ... "A10"
    intermediate_coaches: int     # N
    coach_length_m: float         # D
    bogie_axle_spacing_m: float   # d
    axle_force_N: float           # P, per axle (both rails)

    @property
    def n_axles(self) -> int:
        """2 N + 14."""
        return 2 * self.intermediate_coaches + 14

    @property
    def force_per_rail_N(self) -> float:
        """P / 2: the force of one axle on one rail (this project's half-track models)."""
        return 0.5 * self.axle_force_N


HSLM_A = {t.name: t for t in (
    HslmTrain("A1", 18, 18.0, 2.0, 170e3), HslmTrain("A2", 17, 19.0, 3.5, 200e3),
    HslmTrain("A3", 16, 20.0, 2.0, 180e3), HslmTrain("A4", 15, 21.0, 3.0, 190e3),
    HslmTrain("A5", 14, 22.0, 2.0, 170e3), HslmTrain("A6", 13, 23.0, 2.0, 180e3),
    HslmTrain("A7", 13, 24.0, 2.0, 190e3), HslmTrain("A8", 12, 25.0, 2.5, 190e3),
    HslmTrain("A9", 11, 26.0, 2.0, 210e3), HslmTrain("A10", 11, 27.0, 2.0, 210e3))}
"""EN 1991-2 HSLM-A1 ... A10 by name (module doc)."""

HSLM_NAMES = tuple(HSLM_A)
"""'A1' ... 'A10', in the order of the table."""


def hslm_train(name: str) -> HslmTrain:
    """The train of that name ('A1' ... 'A10'); KeyError for another name."""
    return HSLM_A[name]


def hslm_bogies_m(train: HslmTrain) -> list:
    """Every bogie of the train, front to back, as (centre m, axle spacing m), positions from the
    leading axle (m, growing backwards): the front power car's two, the end coach's own, the
    N + 1 articulated ones, the other end coach's own and the rear power car's two (module doc)."""
    d, D, N = train.bogie_axle_spacing_m, train.coach_length_m, train.intermediate_coaches
    half_pc = 0.5 * POWER_CAR_BOGIE_SPACING_M
    front = [(POWER_CAR_AXLES_M[0] + half_pc, POWER_CAR_BOGIE_SPACING_M),
             (POWER_CAR_AXLES_M[2] + half_pc, POWER_CAR_BOGIE_SPACING_M),
             (POWER_CAR_AXLES_M[3] + POWER_CAR_TO_END_COACH_M + 0.5 * d, d)]
    coupling = POWER_CAR_AXLES_M[3] + 0.5 * POWER_CAR_TO_END_COACH_M      # middle of the 3.525 m gap
    articulated = [(coupling + k * D, d) for k in range(1, N + 2)]
    length = 2.0 * coupling + (N + 2) * D                                  # first axle to last
    rear = [(length - centre, spacing) for centre, spacing in reversed(front)]
    return front + articulated + rear


def hslm_axle_positions_m(train: HslmTrain) -> np.ndarray:
    """Every axle's distance behind the leading axle (m, ascending from 0): 2 N + 14 of them."""
    x = [c + s * side for c, s in hslm_bogies_m(train) for side in (-0.5, 0.5)]
    return np.array(x) - x[0]


def hslm_length_m(train: HslmTrain) -> float:
    """From the first axle to the last (m)."""
    return float(hslm_axle_positions_m(train)[-1])
