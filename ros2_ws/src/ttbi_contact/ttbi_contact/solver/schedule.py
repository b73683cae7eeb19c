"""The step schedule of a run: coarse steps, split into fine steps near an RSSI (paper 3.1).

The run advances in coarse steps of ``solver.coarse_step_s`` up to the first coarse boundary at
or after ``run.duration_s``; a coarse interval during which any wheel is inside an RSSI's fine
window (``solver.fine_window_m`` before its start and after its end, plus the half width of a
wide detection zone before it) is split into ``coarse_step_s / fine_step_s`` fine steps. Sensor
sample instants fall on coarse boundaries, every ``1 / (sample_rate_Hz coarse_step_s)`` coarse
steps. :func:`step_schedule` is the one place that computes this; the STM solver
(stm.StaggeredTimeMarching) walks it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ttbi_vehicle.longitudinal_motion import travel_m

NO_SAMPLE = np.nan      # sample_t_s of a step that does not end at a sensor sample instant


@dataclass(frozen=True)
class StepSchedule:
    """Every step of a run, in order (arrays of one entry per step).

    The run starts at ``start_t_s`` (s). ``t_s[n]`` is the time (s) at the end of step n + 1,
    ``dt_s[n]`` its size (s); ``checkpoint[n]`` marks a step that ends a coarse interval (where a
    run reports progress and may stop); ``sample_t_s[n]`` is the sensor sample instant (s) at the
    end of the step, or NaN. ``end_t_s`` is the time the run is planned to reach (s).
    """

    start_t_s: float
    t_s: np.ndarray
    dt_s: np.ndarray
    checkpoint: np.ndarray
    sample_t_s: np.ndarray
    end_t_s: float

    @property
    def n_steps(self) -> int:
        return int(self.t_s.size)


def fine_coarse_intervals(wheel_x0_m: np.ndarray, speed_mps: float, rssi_extents_m: np.ndarray,
                          window_before_m: float, window_after_m: float, zone_half_width_m: float,
                          coarse_step_s: float, n_coarse: int, acceleration_mps2: float = 0.0) -> np.ndarray:
    """For each coarse step c (t from c dt_c to (c + 1) dt_c), whether any wheel is inside an
    RSSI's fine-step window during it, so that it is split into fine steps (paper 3.1).

    ``rssi_extents_m``: (start, end) of each RSSI (m); the window before one grows by the half
    width of a wide detection zone, ``zone_half_width_m``. All wheels move alike, from the speed
    ``speed_mps`` (m/s) at t = 0 with the constant acceleration ``acceleration_mps2`` (m/s^2), so
    their positions at the coarse-step boundaries are x_w(0) + v0 t + a t^2 / 2
    (ttbi_vehicle.longitudinal_motion): one array operation before the run. The speed stays
    positive over the run (ttbi_contact.runner.scenario_bounds.check_vehicle_motion), so the
    positions grow with t and a wheel's window is where it actually arrives, however it brakes.
    """
    rssi = np.asarray(rssi_extents_m, dtype=float).reshape(-1, 2)
    if rssi.size == 0 or n_coarse <= 0:
        return np.zeros(max(n_coarse, 0), dtype=bool)
    boundaries_s = coarse_step_s * np.arange(n_coarse + 1)
    x = np.asarray(wheel_x0_m, dtype=float)[None, :] + travel_m(speed_mps, acceleration_mps2, boundaries_s[:, None])
    lo = rssi[:, 0] - window_before_m - zone_half_width_m
    hi = rssi[:, 1] + window_after_m
    # Wheel positions grow with t: a wheel is in a window during [t0, t1] if x(t1) >= lo and x(t0) <= hi.
    start, end = x[:-1, :, None], x[1:, :, None]
    return np.any((end >= lo) & (start <= hi), axis=(1, 2))


def step_schedule(vehicle, contact, solver, duration_s: float, sample_period_s: float) -> StepSchedule:
    """The schedule of a run of ``duration_s`` (s): ``vehicle`` gives the wheel positions at
    t = 0, the speed at t = 0 and the acceleration, ``contact`` the RSSI extents and the wide zones' half width,
    ``solver`` (stm.SolverParameters) the step sizes and fine windows."""
    coarse = solver.coarse_step_s
    n_fine = int(round(coarse / solver.fine_step_s))
    n_coarse = int(round(duration_s / coarse + 0.5 - 1e-9))   # ceil, robust to rounding
    per_sample = int(round(sample_period_s / coarse))
    fine = fine_coarse_intervals(vehicle.wheel_positions_m(0.0), vehicle.speed_mps, contact.rssi_extents,
                                 solver.fine_window_before_m, solver.fine_window_after_m, contact.wide_half_width_m,
                                 coarse, n_coarse, vehicle.acceleration_mps2)
    t, dt, checkpoint, sample = [], [], [], []
    for c in range(n_coarse):
        sub = n_fine if fine[c] else 1
        step = coarse / sub
        for s in range(sub):
            t.append(c * coarse + (s + 1) * step)       # as the runs have always computed it
            dt.append(step)
            checkpoint.append(s == sub - 1)
            sample.append((c + 1) * coarse if s == sub - 1 and (c + 1) % per_sample == 0 else NO_SAMPLE)
    return StepSchedule(0.0, np.array(t, dtype=float), np.array(dt, dtype=float), np.array(checkpoint, dtype=bool),
                        np.array(sample, dtype=float), n_coarse * coarse)


def fixed_steps(step_sizes_s, t0_s: float = 0.0) -> StepSchedule:
    """A schedule of the given step sizes from t0_s (kernel warm-ups, single-step tests): each
    step ends at the previous step's time plus its size, each is a checkpoint, none samples."""
    dt = np.asarray(step_sizes_s, dtype=float).reshape(-1)
    t, now = [], float(t0_s)
    for step in dt:
        now += float(step)
        t.append(now)
    return StepSchedule(float(t0_s), np.array(t, dtype=float), dt, np.ones(dt.size, dtype=bool),
                        np.full(dt.size, NO_SAMPLE), now)
