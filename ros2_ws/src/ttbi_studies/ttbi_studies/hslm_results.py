"""The numbers of the EN 1991-2 dynamic check from the cases' records: per train and speed the
peak EN 1990-filtered deck acceleration and the dynamic amplification of the deflection, the
envelope over the trains, the governing train and speed, PASS or FAIL.

- Deck acceleration (EN 1990 Annex A2, A2.4.4.2.1(4)P): the run's verdict per station
  (ttbi_contact.assessment.verdict: max |a| after the low-pass at max(30 Hz, 1.5 f1, f3) of the
  loaded bridge), the largest over the stations, against 3.5 m/s^2 on ballasted track and 5.0
  on direct fastening.
- Dynamic amplification (EN 1991-2 6.4.6.5(3), eq. (6.14)): 1 + phi'_dyn = max |y_dyn| /
  max |y_stat| at the deck station of the largest static deflection (midspan of a simple
  span); y_dyn is the run's largest deflection there, y_stat the static deflection of the same
  forces on the same model moved along the track (:func:`static_peak_m`: the station's static
  influence line, TrackBridgeModel.station_influence_lines, summed over the axles).
- Envelope: at every speed of any train's grid, the largest of the trains' curves (each linear
  between the speeds it was run at); the governing case is the largest value of a case that ran.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ttbi_vehicle.hslm import HSLM_A, hslm_axle_positions_m

STATIC_STEP_M = 0.02
"""Step of the train's positions along the track for the static peak (m): 1/30 of a sleeper bay
(a 0.01 m step changed the A1 peak on the calibrated deck by less than 1e-5 of it)."""


@dataclass
class TrainCurve:
    """One train's results over its speeds (ascending), NaN where a case has not finished."""

    name: str
    speeds_kmh: np.ndarray
    acc_mps2: np.ndarray            # EN 1990 peak, largest over the stations
    acc_station: list               # the station of each
    raw_acc_mps2: np.ndarray        # max |a| as sampled, largest over the stations
    disp_m: np.ndarray              # max |y_dyn| at the deflection station
    static_m: float                 # max |y_stat| there
    resonances_kmh: tuple = ()
    failed: list = field(default_factory=list)

    @property
    def amplification(self) -> np.ndarray:
        """1 + phi'_dyn = max |y_dyn| / max |y_stat| (EN 1991-2 eq. (6.14))."""
        return self.disp_m / self.static_m


def static_peak_m(track_bridge, train_name: str, station_index: int) -> float:
    """max |y_stat| (m): the largest static deflection at the station over every position of the
    train's moving forces (P / 2 per rail at each axle; module doc)."""
    train = HSLM_A[train_name]
    axles = hslm_axle_positions_m(train)
    lo, hi = track_bridge.rail_line.start_m, track_bridge.rail_line.end_m     # the rail (or the bare beam)
    grid = np.arange(lo, hi + STATIC_STEP_M, STATIC_STEP_M)
    line = track_bridge.station_influence_lines(grid)[station_index]
    leading = np.arange(lo, hi + axles[-1] + STATIC_STEP_M, STATIC_STEP_M)
    y = np.zeros(leading.size)
    for a in axles:
        y += np.interp(leading - a, grid, line, left=0.0, right=0.0)
    return float(np.max(np.abs(y)) * train.force_per_rail_N)


def deflection_station(track_bridge) -> int:
    """The station with the largest static deflection under a unit force moved along the rail."""
    grid = np.linspace(0.0, float(track_bridge.bridge.length_m), 161)
    lines = np.abs(track_bridge.station_influence_lines(grid))
    return int(np.argmax(lines.max(axis=1)))


def _case_values(record: dict, station: str) -> tuple:
    """(EN 1990 peak, its station, raw peak, deflection at ``station``) of a done case."""
    s = record["summary"]
    deck = s["verdict"]["deck"]["stations"]
    best = max(deck, key=lambda d: d["filtered_peak_mps2"])
    return (best["filtered_peak_mps2"], best["station"], max(d["peak_mps2"] for d in deck),
            s["max_bridge_disp_m"][station])


def train_curve(name: str, sweep, records: dict, station: str, static_m: float, resonances=()) -> TrainCurve:
    """The curve of one train from its sweep's records (store.ResultStore.load_records)."""
    speeds, acc, where, raw, disp, failed = [], [], [], [], [], []
    for case in sweep.cases:
        v = float(case.parameters["vehicle.speed_kmh"])
        rec = records.get(case.case_id)
        speeds.append(v)
        if rec is not None and rec.get("status") == "done":
            a, st, r, d = _case_values(rec, station)
        else:
            a, st, r, d = math.nan, None, math.nan, math.nan
            if rec is not None:
                failed.append((v, rec.get("error")))
        acc.append(a), where.append(st), raw.append(r), disp.append(d)
    order = np.argsort(speeds)
    pick = [where[i] for i in order]
    return TrainCurve(name, np.asarray(speeds)[order], np.asarray(acc)[order], pick, np.asarray(raw)[order],
                      np.asarray(disp)[order], static_m, tuple(resonances), failed)


def envelope(curves: list) -> dict:
    """Over every speed any train was run at (km/h, ascending): the largest of the trains'
    curves there (each train's curve linear between the speeds it was run at, as drawn; a train
    counts only inside its own range) and which train it is; the same for the dynamic
    amplification. The governing case (:func:`governing`) is always a case that ran."""
    speeds = np.unique(np.concatenate([c.speeds_kmh for c in curves]))

    def upper(values_of):
        best, who = np.full(speeds.size, -np.inf), [None] * speeds.size
        for c in curves:
            y = values_of(c)
            ok = np.isfinite(y)
            if ok.sum() < 1:
                continue
            inside = (speeds >= c.speeds_kmh[ok][0] - 1e-9) & (speeds <= c.speeds_kmh[ok][-1] + 1e-9)
            at = np.interp(speeds, c.speeds_kmh[ok], y[ok])
            for k in np.flatnonzero(inside & (at > best)):
                best[k], who[k] = at[k], c.name
        return np.where(np.isfinite(best), best, np.nan), who

    acc, acc_train = upper(lambda c: c.acc_mps2)
    amp, amp_train = upper(lambda c: c.amplification)
    return {"speeds_kmh": speeds, "acc_mps2": acc, "acc_train": acc_train,
            "amplification": amp, "amplification_train": amp_train}


def governing(curves: list, limit_mps2: float) -> dict:
    """The largest EN 1990 peak of all trains and speeds, its train and speed, PASS or FAIL
    against ``limit_mps2``; and the largest dynamic amplification with its train and speed."""
    best = {"acc_mps2": -math.inf}
    best_amp = {"amplification": -math.inf}
    for c in curves:
        if np.any(np.isfinite(c.acc_mps2)):
            i = int(np.nanargmax(c.acc_mps2))
            if c.acc_mps2[i] > best["acc_mps2"]:
                best = {"acc_mps2": float(c.acc_mps2[i]), "train": c.name, "speed_kmh": float(c.speeds_kmh[i]),
                        "station": c.acc_station[i]}
        amp = c.amplification
        if np.any(np.isfinite(amp)):
            j = int(np.nanargmax(amp))
            if amp[j] > best_amp["amplification"]:
                best_amp = {"amplification": float(amp[j]), "train": c.name, "speed_kmh": float(c.speeds_kmh[j])}
    complete = all(np.all(np.isfinite(c.acc_mps2)) for c in curves)
    passed = bool(best["acc_mps2"] <= limit_mps2) if math.isfinite(best["acc_mps2"]) else False
    return {**best, "limit_mps2": float(limit_mps2), "passed": passed and complete, "complete": complete,
            "amplification": best_amp}
