"""Depth and length of the RSSI: the measured template scales against the twin's response table.

The second stage (locate.py) measures, in each sub-band k of the finder model's ``sub_bands_hz``,
the scale a_k of the template's response D_T that fits the measured excess, with its standard
error s_k. The model's response table (offline/response_table.py) gives the scale
g_k(d, l; v, kind) that a defect of depth d and length l of that kind gives at the train speed v.
Depth and length are then the Bayesian model updating of the RSSI bridge paper's defect
parameters on that table (Beck and Katafygiotis 1998, "Updating models and their uncertainties.
I: Bayesian statistical framework", J. Eng. Mech. 124(4); the posterior evaluated on a grid of
the parameter space, Tarantola 2005, "Inverse Problem Theory", SIAM, ch. 1-2):

    p(d, l | a) ~ prod_k N(a_k; g_k(d, l), s_k^2 + (f g_k)^2)

with a uniform prior over the model's ``depth_prior_m`` and ``length_prior_m`` and f its
``scale_floor``, the table's relative model error measured on the tuning set (the response of
one pass is not exactly the reference position's: other stations, another place on the span, the
random profile). Reported: the marginal medians of d and l, the depth's standard uncertainty
(half the 16-84 % interval) and the shortest interval holding 95 % of each (shortest_range).
The negative log-likelihood on the grid is kept with them (:class:`SizePosterior`); the evidence
of several passes of one defect is combined with the table's error common to all of them
(:func:`fused_negative_log_likelihood`).

Where the length is not identified, the posterior says so by a wide interval: the lower bands'
scales fix the strike's size and only weakly its frequency content, so a short deep cavity and a
longer shallower one can give the same response there (the bundled models' third band, 225-450
Hz, tells them apart, with more model error: docs/inspect.md, "Limits"); a wheel of radius R
follows a cavity only down to (l/2)^2 / (2 R) (and flies over a short one), so for short
cavities the depth is bounded from below only. Deeper still, the wheel does not follow a cavity at all: at speed it loses contact
and flies over it, landing on the far flank with an impulse that hardly grows with the depth (twin
runs, three cars at 167 km/h over a 70 mm cavity on the calibrated deck: the deck's response in every
sub-band 1.1 times larger at 1.5 mm than at 0.75 mm, a bulge's 2.1-3.0 times; docs/inspect.md,
"Limits"). No estimator of the deck's accelerations tells such depths apart, and the posterior says
so by a wide range: ``depth_resolved`` marks the estimates whose 95 % range is narrow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from ..model.finder_model import FinderModel

DEPTH_POINTS = 57
LENGTH_POINTS = 73
"""The posterior's grid: this many depths and lengths, evenly spaced over the priors."""


RESOLVED_RANGE_RATIO = 2.0
"""A depth counts as resolved where the upper end of its 95 % range is at most this many times its
lower end (about +-20 % at one sigma); a wider range is what the signals leave open (module doc)."""


def depth_is_resolved(depth_range_m) -> bool:
    """Whether a depth's 95 % range (low, high) spans at most RESOLVED_RANGE_RATIO."""
    low, high = depth_range_m
    return bool(high <= RESOLVED_RANGE_RATIO * low)


@dataclass
class SizePosterior:
    """Depth and length (m) of one kind, with the evidence: the negative log-likelihood ``nll`` on
    ``length_grid_m`` x ``depth_grid_m`` (up to a constant) and the posterior ``p`` (sums to 1)."""

    kind: str
    depth_m: float
    depth_sigma_m: float
    depth_range_m: tuple       # the shortest 95 % interval of the posterior (shortest_range)
    length_m: float
    length_range_m: tuple      # the shortest 95 % interval of the posterior
    depth_grid_m: np.ndarray
    length_grid_m: np.ndarray
    nll: np.ndarray
    p: np.ndarray

    @property
    def depth_resolved(self) -> bool:
        """Whether the depth's 95 % range spans at most RESOLVED_RANGE_RATIO (upper over lower end)."""
        return depth_is_resolved(self.depth_range_m)


def grids(model: FinderModel) -> tuple:
    """(depth grid, length grid) of the posterior over the model's priors (m)."""
    return np.linspace(*model.depth_prior_m, DEPTH_POINTS), np.linspace(*model.length_prior_m, LENGTH_POINTS)


_INTERPOLATORS: dict = {}
"""(id of a model, kind) -> (the model, its interpolators): made once per model and kind (the model
is kept with them, so that its id is not given to another while the entry lives)."""


def _interpolators(model: FinderModel, kind: str) -> list:
    """One interpolator of log(scale) per sub-band, in (log v, log l, log d)."""
    key = (id(model), kind)
    if key not in _INTERPOLATORS:
        t = model.table(kind)
        pts = (np.log(t.speeds_kmh), np.log(t.lengths_m), np.log(t.depths_m))
        s = np.log(t.scale)  # positive: response_table.SCALE_MIN, FinderModel checks
        _INTERPOLATORS[key] = (model, [RegularGridInterpolator(pts, s[..., k]) for k in range(s.shape[-1])])
    return _INTERPOLATORS[key][1]


def predicted_scales(model: FinderModel, kind: str, speed_kmh: float, depth_m, length_m,
                     band_factors=None) -> np.ndarray:
    """g_k(d, l; v, kind) on the grid of ``length_m`` x ``depth_m``: (lengths, depths, bands); the
    speed held to the table's range; ``band_factors``: c_k, the table brought to one pass's
    conditions (table_at_pass.py), c_k g_k."""
    t = model.table(kind)
    v = float(np.clip(speed_kmh, t.speeds_kmh[0], t.speeds_kmh[-1]))
    ll, dd = np.meshgrid(np.log(length_m), np.log(depth_m), indexing="ij")
    pts = np.column_stack([np.full(ll.size, np.log(v)), ll.ravel(), dd.ravel()])
    g = np.stack([np.exp(f(pts)).reshape(ll.shape) for f in _interpolators(model, kind)], axis=-1)
    return g if band_factors is None else g * np.asarray(band_factors, dtype=float)


def _quantiles(grid: np.ndarray, p: np.ndarray, qs) -> list:
    c = np.cumsum(p)
    c = c / c[-1]
    return [float(np.interp(q, c, grid)) for q in qs]


RANGE_MASS = 0.95
RANGE_TRIALS = 101
"""The reported ranges: the shortest interval that holds this much of the marginal posterior (the
highest-density one where that has one peak), among RANGE_TRIALS intervals whose lower ends lie at
evenly spaced quantiles from 0 to 1 - RANGE_MASS. Where the posterior piles up at an end of the
prior (a defect as deep as the table goes), the range then reaches that end; the 2.5-97.5 %
interval would leave the end out however sure the posterior is of it."""


def shortest_range(grid: np.ndarray, p: np.ndarray, mass: float = RANGE_MASS) -> tuple:
    """(low, high): the shortest interval of ``grid`` that holds ``mass`` of the posterior ``p``
    (RANGE_TRIALS)."""
    lower = np.linspace(0.0, 1.0 - mass, RANGE_TRIALS)
    lo = np.array(_quantiles(grid, p, lower))
    hi = np.array(_quantiles(grid, p, lower + mass))
    k = int(np.argmin(hi - lo - 1e-12 * lower))
    return float(lo[k]), float(hi[k])


def negative_log_likelihood(model: FinderModel, a, sigma_a, kind: str, speed_kmh: float,
                            floor: float | None = None, band_factors=None) -> np.ndarray:
    """-log p(a | d, l) on the length x depth grid (up to a constant); ``floor``: the scale floor
    (default the model's); ``band_factors``: the table at the pass's conditions (predicted_scales)."""
    depth_grid, length_grid = grids(model)
    g = predicted_scales(model, kind, speed_kmh, depth_grid, length_grid, band_factors)
    f = model.scale_floor if floor is None else floor
    var = np.asarray(sigma_a, dtype=float) ** 2 + (f * g) ** 2
    return 0.5 * np.sum((np.asarray(a, dtype=float) - g) ** 2 / var + np.log(var), axis=-1)


PASS_ERRORS = (0.0, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3)
"""The relative error of the table that differs from pass to pass (its speed, stations, profile,
the kinematics' error), unknown: the passes' likelihood is averaged over these values (a uniform
prior over them), so that the passes' own scatter says how large it is."""


def passes_negative_log_likelihood(scales: list, sigmas: list, predicted: list, common_error: float) -> np.ndarray:
    """-log p(a_1 .. a_K | g_1 .. g_K) of K passes of one defect (up to a constant): each pass's
    sub-band scales a_k (standard errors s_k) against the table's g_k (arrays of any grid shape,
    the sub-bands last). The table's relative error has a part common to the passes of the defect
    (the same place, stations and kind), one e_b ~ N(0, f_c^2) per sub-band b on all passes,
    a_kb = g_kb (1 + e_b) + noise, marginalised: with r = a - g and the covariance
    diag(s^2) + f_c^2 g g^T (Sherman-Morrison),

        nll_b = 1/2 [sum r^2/s^2 - f_c^2 (sum r g/s^2)^2 / (1 + f_c^2 sum g^2/s^2)
                     + sum log s^2 + log(1 + f_c^2 sum g^2/s^2)];

    and a part f_p of its own in each pass, s_k^2 -> s_k^2 + f_p^2 g_k^2, averaged over PASS_ERRORS.
    For one pass and f_p = 0 this is :func:`negative_log_likelihood`'s term with floor f_c."""
    f2 = float(common_error) ** 2
    per_error = []
    for fp in PASS_ERRORS:
        rr = rg = gg = logs = 0.0
        for a, sig, g in zip(scales, sigmas, predicted):
            s2 = np.asarray(sig, dtype=float) ** 2 + (fp * g) ** 2
            r = np.asarray(a, dtype=float) - g
            rr = rr + r * r / s2
            rg = rg + r * g / s2
            gg = gg + g * g / s2
            logs = logs + np.log(s2)
        per_error.append(0.5 * np.sum(rr - f2 * rg * rg / (1.0 + f2 * gg) + logs + np.log1p(f2 * gg), axis=-1))
    stack = np.stack(per_error)
    low = stack.min(axis=0)
    return low - np.log(np.mean(np.exp(-(stack - low)), axis=0))


def fused_negative_log_likelihood(model: FinderModel, scales: list, sigmas: list, kind: str, speeds_kmh: list,
                                  floor: float | None = None, band_factors: list | None = None) -> np.ndarray:
    """-log p(a_1 .. a_K | d, l) of K passes of one defect on the length x depth grid (up to a
    constant), each pass at its speed v_k (:func:`passes_negative_log_likelihood`, the model's scale
    floor the common error): a fused depth is only as sure as the table is, however many passes.
    ``band_factors``: each pass's c_k, the table brought to that pass (table_at_pass.py), or None."""
    depth_grid, length_grid = grids(model)
    factors = band_factors if band_factors is not None else [None] * len(speeds_kmh)
    predicted = [predicted_scales(model, kind, v, depth_grid, length_grid, c) for v, c in zip(speeds_kmh, factors)]
    return passes_negative_log_likelihood(scales, sigmas, predicted, model.scale_floor if floor is None else floor)


def posterior_from(model: FinderModel, kind: str, nll: np.ndarray) -> SizePosterior:
    """Depth and length (m) with their uncertainties from a negative log-likelihood on the grid."""
    depth_grid, length_grid = grids(model)
    p = posterior_of(nll)
    pd, pl = p.sum(axis=0), p.sum(axis=1)
    d16, d50, d84 = _quantiles(depth_grid, pd, (0.16, 0.5, 0.84))
    l50 = _quantiles(length_grid, pl, (0.5,))[0]
    return SizePosterior(kind, d50, 0.5 * (d84 - d16), shortest_range(depth_grid, pd), l50,
                         shortest_range(length_grid, pl), depth_grid, length_grid, nll, p)


def posterior_of(nll: np.ndarray) -> np.ndarray:
    """The posterior (sums to 1) of a negative log-likelihood under the uniform prior."""
    p = np.exp(-(nll - nll.min()))
    return p / p.sum()


def estimate(model: FinderModel, a, sigma_a, kind: str, speed_kmh: float, floor: float | None = None,
             band_factors=None) -> SizePosterior:
    """Depth and length (m) with their uncertainties from the sub-band scales a (sigma_a);
    ``band_factors``: the table at the pass's conditions (predicted_scales)."""
    return posterior_from(model, kind, negative_log_likelihood(model, a, sigma_a, kind, speed_kmh, floor, band_factors))
