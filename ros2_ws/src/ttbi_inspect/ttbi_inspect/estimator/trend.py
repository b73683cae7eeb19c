"""Is the defect growing? Its depth against the pass time, with a rate and a one-sided test.

One pass alone says little about a shallow defect's depth (its posterior spans much of the prior,
and its median leans to the prior's middle), so the trend is not a line through the passes'
depth estimates. It is fitted to their evidence, as the fused depth is (fusion.py): every pass's
sub-band scales a_k at its time t_k are explained by a defect of length l whose depth changes
linearly,

    d(t_k) = d_0 + r (t_k - t_mean),

through the twin's response table brought to each pass (its factors c_k at the fused position:
fusion.py), with the table's error common to all passes
(size.fused_negative_log_likelihood's likelihood, with a depth of its own for each pass). The
likelihood is evaluated on a grid of d_0, r and l and, under a uniform prior over the grid (the
depths within the model's prior, rates up to the prior's depth range over the passes' time span),
marginalised over d_0 and l (Bayesian model updating on a grid, as size.py does for one pass;
a profile, the minimum over d_0 and l, is as rough as the depth grid is coarse against what many
passes tell). The rate is the marginal posterior's median, its standard uncertainty half the
16-84 % interval, and the growth's one-sided p-value the posterior probability that the rate is
zero or less (the Bayesian counterpart of a one-sided test of r > 0; e.g. Gelman et al. 2013,
"Bayesian Data Analysis", ch. 6). A growth is reported when it is below ``alpha`` (GROWTH_ALPHA).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.finder_model import FinderModel
from . import size

GROWTH_ALPHA = 0.01
"""The one-sided significance level of a growth (1 %: one defect in a hundred that does not grow
is reported as growing)."""
RATE_POINTS = 161
"""Rates on the grid: evenly spaced over +- the prior's depth range per the passes' time span (odd,
so that r = 0 is on it)."""
DAY_S = 86400.0


@dataclass
class DepthTrend:
    """The depth's straight-line trend over the passes (module doc); depths in m, times in s."""

    passes: int
    t_first_s: float
    t_last_s: float
    t_mean_s: float
    depth_at_mean_time_m: float
    length_m: float
    rate_m_per_s: float
    rate_sigma_m_per_s: float
    p_value: float
    alpha: float
    rate_grid_m_per_s: np.ndarray
    profile_nll: np.ndarray          # -log of the rate's marginal posterior on rate_grid_m_per_s

    @property
    def growing(self) -> bool:
        return self.rate_m_per_s > 0.0 and self.p_value < self.alpha

    def depth_at(self, t_s) -> np.ndarray:
        """The fitted depth (m) at times ``t_s``."""
        return self.depth_at_mean_time_m + self.rate_m_per_s * (np.asarray(t_s, dtype=float) - self.t_mean_s)

    def to_json(self) -> dict:
        return {"passes": self.passes, "t_first_s": self.t_first_s, "t_last_s": self.t_last_s,
                "rate_m_per_day": self.rate_m_per_s * DAY_S, "rate_sigma_m_per_day": self.rate_sigma_m_per_s * DAY_S,
                "depth_first_m": float(self.depth_at(self.t_first_s)), "depth_last_m": float(self.depth_at(self.t_last_s)),
                "length_m": self.length_m, "p_value_growth": self.p_value, "alpha": self.alpha,
                "growing": self.growing}


def trend_nll(model: FinderModel, kind: str, scales: list, sigmas: list, speeds_kmh: list, times_s,
              depth0_m: np.ndarray, rates_m_per_s: np.ndarray, length_m: np.ndarray,
              band_factors: list | None = None) -> np.ndarray:
    """-log p(all passes' scales | d_0, r, l) on the grid depth0 x rates x lengths (module doc;
    size.passes_negative_log_likelihood); +inf where a pass's depth leaves the model's depth prior;
    ``band_factors``: each pass's table factors (size.predicted_scales), or None."""
    t = np.asarray(times_s, dtype=float)
    tau = t - t.mean()
    lo, hi = model.depth_prior_m
    outside = np.zeros((depth0_m.size, rates_m_per_s.size, length_m.size), dtype=bool)
    predicted = []
    factors = band_factors if band_factors is not None else [None] * len(speeds_kmh)
    for v, tk, c in zip(speeds_kmh, tau, factors):
        d = depth0_m[:, None] + rates_m_per_s[None, :] * tk                       # depth0 x rates
        outside |= ((d < lo) | (d > hi))[:, :, None]
        g = size.predicted_scales(model, kind, v, np.clip(d.ravel(), lo, hi), length_m, c)  # lengths x (d0 r) x bands
        predicted.append(np.moveaxis(g.reshape(length_m.size, depth0_m.size, rates_m_per_s.size, -1), 0, 2))
    nll = size.passes_negative_log_likelihood(scales, sigmas, predicted, model.scale_floor)
    return np.where(outside, np.inf, nll)


def depth_trend(model: FinderModel, kind: str, scales: list, sigmas: list, speeds_kmh: list, times_s,
                alpha: float = GROWTH_ALPHA, band_factors: list | None = None) -> DepthTrend | None:
    """The depth's trend of the passes (their sub-band scales and sigmas at the fused position,
    speeds in km/h, times in s; ``band_factors``: each pass's table factors, or None); None with
    fewer than 3 passes or all at one time."""
    t = np.asarray(times_s, dtype=float)
    if t.size < 3 or np.ptp(t) <= 0.0:
        return None
    depth_grid, length_grid = size.grids(model)
    span = model.depth_prior_m[1] - model.depth_prior_m[0]
    rates = np.linspace(-span, span, RATE_POINTS) / float(np.ptp(t))     # RATE_POINTS odd: r = 0 on it
    nll = trend_nll(model, kind, scales, sigmas, speeds_kmh, t, depth_grid, rates, length_grid, band_factors)
    post = np.exp(-(nll - np.min(nll)))                                    # depth0 x rates x lengths
    post /= post.sum()
    p_rate = post.sum(axis=(0, 2))
    q16, q50, q84 = _quantiles(rates, p_rate, (0.16, 0.5, 0.84))
    j0 = int(np.argmin(np.abs(rates)))
    p = float(p_rate[:j0].sum() + 0.5 * p_rate[j0])
    d0 = _quantiles(depth_grid, post.sum(axis=(1, 2)), (0.5,))[0]
    length = _quantiles(length_grid, post.sum(axis=(0, 1)), (0.5,))[0]
    sigma = max(0.5 * (q84 - q16), 0.5 * float(rates[1] - rates[0]))
    profile = -np.log(np.maximum(p_rate, 1e-300))
    return DepthTrend(int(t.size), float(t.min()), float(t.max()), float(t.mean()), float(d0), float(length),
                      float(q50), float(sigma), p, float(alpha), rates, profile)


def _quantiles(grid: np.ndarray, p: np.ndarray, qs) -> list:
    """Quantiles ``qs`` of a distribution p on ``grid`` (linear in the cumulative between points)."""
    c = np.cumsum(p) - 0.5 * p
    c = c / max(c[-1] + 0.5 * p[-1], 1e-300)
    return [float(np.interp(q, c, grid)) for q in qs]


def fused_trend(model: FinderModel, fused) -> DepthTrend | None:
    """The depth's trend over a fused estimate's passes at the fused position (fusion.FusedEstimate:
    each pass's sub-band scales and sigmas, speed and time), of those whose second stage agrees
    with the others on the place (fusion.AGREE_M); None without a fused second stage, with fewer
    than 3 such passes or all at one time."""
    at = fused.agreeing
    if fused.kind is None or not at:
        return None
    return depth_trend(model, fused.kind, [p.refinement.band_scales for p in at], [p.refinement.band_sigmas for p in at],
                       [p.speed_kmh for p in at], [p.time_s for p in at],
                       band_factors=[p.table_factors for p in at])
