"""Depth and length of the RSSI: the measured template scales against the twin's response table.

The second stage (locate.py) measures, in each sub-band k of locate.SUB_BANDS_HZ, the scale a_k
of the template's response D_T that fits the measured excess, with its standard error s_k. The
twin's response table (response_table.py) gives the scale g_k(d, l; v, kind) that a defect of
depth d and length l of that kind gives at the train speed v. Depth and length are then the
Bayesian model updating of the RSSI bridge paper's defect parameters on that table (Beck and
Katafygiotis 1998, "Updating models and their uncertainties. I: Bayesian statistical framework",
J. Eng. Mech. 124(4); the posterior evaluated on a grid of the parameter space, Tarantola 2005,
"Inverse Problem Theory", SIAM, ch. 1-2):

    p(d, l | a) ~ prod_k N(a_k; g_k(d, l), s_k^2 + (f g_k)^2)

with a uniform prior over depth 0.1-1.5 mm and length 20-200 mm (the ranges the inspection is
made for) and f (``SCALE_FLOOR``) the table's relative model error, measured on the tuning set
(the response of one pass is not exactly the reference position's: other stations, another
place on the span, the random profile). Reported: the marginal medians of d and l, the depth's
standard uncertainty (half the 16-84 % interval) and the 2.5-97.5 % interval of each.

Where the length is not identified, the posterior says so by a wide interval: the two bands'
scales fix the strike's size and only weakly its frequency content, so a short deep cavity and a
longer shallower one can give the same response; a wheel of radius R follows a cavity only down
to (l/2)^2 / (2 R) (and flies over a short one), so for short cavities the depth is bounded
from below only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from .response_table import TABLE_FILE

DEPTH_PRIOR_M = (0.1e-3, 1.5e-3)
LENGTH_PRIOR_M = (0.020, 0.200)
DEPTH_GRID_M = np.linspace(*DEPTH_PRIOR_M, 57)
LENGTH_GRID_M = np.linspace(*LENGTH_PRIOR_M, 73)
SCALE_FLOOR = 0.20
"""Relative model error of the response table, from the tuning set (python -m ttbi_inspect.calibrate,
37 refined passes): 68 % of the measured sub-band scales lie within their statistical error and
0.07 of the table's at the true depth and length; with 0.07 the depth's 1-sigma interval held
only 54 % of the tuning errors (the posterior is not Gaussian), with 0.20 it holds 65 %, 2 sigma
100 %, and the 95 % ranges of depth and length 97 % each. Never measured on the held-out set."""


@dataclass
class Size:
    depth_m: float
    depth_sigma_m: float
    depth_range_m: tuple       # 2.5-97.5 % of the posterior
    length_m: float
    length_range_m: tuple      # 2.5-97.5 % of the posterior


@lru_cache(maxsize=1)
def _table() -> dict:
    return json.loads(TABLE_FILE.read_text())


@lru_cache(maxsize=8)
def _interpolators(kind: str) -> list:
    t = _table()["kinds"][kind]
    pts = (np.log(t["speeds_kmh"]), np.log(t["lengths_m"]), np.log(t["depths_m"]))
    s = np.log(np.maximum(np.asarray(t["scale"], dtype=float), 1e-6))
    return [RegularGridInterpolator(pts, s[..., k]) for k in range(s.shape[-1])]


def predicted_scales(kind: str, speed_kmh: float, depth_m, length_m) -> np.ndarray:
    """g_k(d, l; v, kind) on the grid of ``length_m`` x ``depth_m``: (lengths, depths, bands)."""
    t = _table()["kinds"][kind]
    v = float(np.clip(speed_kmh, t["speeds_kmh"][0], t["speeds_kmh"][-1]))
    ll, dd = np.meshgrid(np.log(length_m), np.log(depth_m), indexing="ij")
    pts = np.column_stack([np.full(ll.size, np.log(v)), ll.ravel(), dd.ravel()])
    return np.stack([np.exp(f(pts)).reshape(ll.shape) for f in _interpolators(kind)], axis=-1)


def _quantiles(grid: np.ndarray, p: np.ndarray, qs) -> list:
    c = np.cumsum(p)
    c = c / c[-1]
    return [float(np.interp(q, c, grid)) for q in qs]


def posterior(a, sigma_a, kind: str, speed_kmh: float, floor: float = SCALE_FLOOR) -> np.ndarray:
    """p(d, l | a) on LENGTH_GRID_M x DEPTH_GRID_M (normalised to sum 1)."""
    g = predicted_scales(kind, speed_kmh, DEPTH_GRID_M, LENGTH_GRID_M)
    var = np.asarray(sigma_a, dtype=float) ** 2 + (floor * g) ** 2
    nll = 0.5 * np.sum((np.asarray(a, dtype=float) - g) ** 2 / var + np.log(var), axis=-1)
    p = np.exp(-(nll - nll.min()))
    return p / p.sum()


def estimate(a, sigma_a, kind: str, speed_kmh: float, floor: float = SCALE_FLOOR) -> Size:
    """Depth and length (m) with their uncertainties from the sub-band scales a (sigma_a)."""
    p = posterior(a, sigma_a, kind, speed_kmh, floor)
    pd, pl = p.sum(axis=0), p.sum(axis=1)
    d16, d50, d84, d025, d975 = _quantiles(DEPTH_GRID_M, pd, (0.16, 0.5, 0.84, 0.025, 0.975))
    l50, l025, l975 = _quantiles(LENGTH_GRID_M, pl, (0.5, 0.025, 0.975))
    return Size(d50, 0.5 * (d84 - d16), (d025, d975), l50, (l025, l975))
