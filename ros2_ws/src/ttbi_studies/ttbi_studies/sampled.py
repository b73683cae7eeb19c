"""The sample-rate histories a study keeps of a run (sweep ``outputs: sampled``): what the deck
felt and what the train put on the rail, without the solver-step series.

The full histories (``outputs: histories``) hold every solver step of every wheel (force, position,
contact points): megabytes for a slow three-car run. A study of many cases that asks how the deck
answers the train's load needs only

- ``sample_t_s`` (s), ``bridge_acc_mps2`` (samples x stations, m/s^2) and ``interface_force_N``
  (the deck total, N): the sensor records as the run sampled them;
- ``train_load_N``: the train's total wheel-rail force (N, the sum over the wheels) as its mean
  over each coarse step k, from k dt to (k + 1) dt with dt = ``train_load_step_s`` (the run's
  ``solver.coarse_step_s``): the exact integral of the force, linear between the solver's steps,
  divided by dt. An impact of a millisecond keeps its impulse (a point sample would keep a
  random part of it), and the means of two runs on the same coarse grid can be subtracted.

The long arrays are float32 (relative precision 6e-8, far finer than anything the studies read
from them); the times stay float64.
"""

from __future__ import annotations

import numpy as np

SAMPLED_KEYS = ("sample_t_s", "bridge_acc_mps2", "interface_force_N", "train_load_N", "train_load_step_s")


def interval_means(step_t_s, values, step_s: float) -> np.ndarray:
    """Mean of a history over each interval [k step_s, (k + 1) step_s), k = 0, 1, ...

    ``step_t_s``: the times (s, increasing, the first one > 0) at which ``values`` were computed;
    the history is taken as linear between them and as the first value from t = 0 to the first
    time (a run starts at rest on its static solution). Only whole intervals up to the last time
    are returned. The integral is the trapezoidal rule over the history's own points, so a
    history whose points include every interval boundary is integrated exactly."""
    t = np.asarray(step_t_s, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or y.shape != t.shape or t.size < 1:
        raise ValueError(f"step_t_s, values: got shapes {t.shape} and {y.shape}; need equal 1-D shapes")
    if not step_s > 0.0:
        raise ValueError(f"step_s: got {step_s!r}; need a positive interval")
    t = np.concatenate([[0.0], t])
    y = np.concatenate([[y[0]], y])
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    n = int(np.floor(t[-1] / step_s + 1e-9))
    edges = step_s * np.arange(n + 1)
    return np.diff(np.interp(edges, t, integral)) / step_s


def train_load_N(histories: dict, step_s: float) -> np.ndarray:
    """The train's total wheel-rail force (N, sum over the wheels) as its mean over each coarse step
    (:func:`interval_means` of the full histories' ``step_t_s`` and ``wheel_force_N``)."""
    force = np.asarray(histories["wheel_force_N"], dtype=float)
    return interval_means(histories["step_t_s"], force.reshape(force.shape[0], -1).sum(axis=1), step_s)


def sampled_histories(histories: dict, coarse_step_s: float) -> dict:
    """The ``outputs: sampled`` arrays (module doc) of a run's full histories
    (ttbi_contact.runner.run_output.RunRecorder.arrays)."""
    return {"sample_t_s": np.asarray(histories["sample_t_s"], dtype=float),
            "bridge_acc_mps2": np.asarray(histories["bridge_acc_mps2"], dtype=np.float32),
            "interface_force_N": np.asarray(histories["interface_force_N"], dtype=np.float32),
            "train_load_N": train_load_N(histories, coarse_step_s).astype(np.float32),
            "train_load_step_s": np.float64(coarse_step_s)}
