"""Is the defect growing? Its depth against the pass time, with a rate and a one-sided test.

One pass alone says little about a shallow defect's depth (its posterior spans much of the prior,
and its median leans to the prior's middle), so the trend is not a line through the passes'
depth estimates. It is fitted to their evidence, as the fused depth is (fusion.py): every pass's
sub-band scales a_k at its time t_k are explained by a defect of length l whose depth changes
linearly,

    d(t_k) = d_0 + r (t_k - t_mean),

through the twin's response table, with the table's error common to all passes
(size.fused_negative_log_likelihood's likelihood, with a depth of its own for each pass). The
negative log-likelihood is evaluated on a grid of d_0, r and l (the rates a second time on a finer
grid about the best); the rate is where its profile
over r is lowest, its standard error half the interval where the profile rises by 1/2, and the
growth's one-sided p-value that of the likelihood-ratio statistic 2 (nll(r = 0) - nll(r_best))
against chi-square with one degree of freedom, halved (the rate is tested in one direction;
Self and Liang 1987, J. Am. Stat. Assoc. 82(398), for the halving at a boundary). A growth is
reported when that p-value is below ``alpha`` (GROWTH_ALPHA).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..model.finder_model import FinderModel
from . import size

GROWTH_ALPHA = 0.01
"""The one-sided significance level of a growth (1 %: one defect in a hundred that does not grow
is reported as growing)."""
RATE_POINTS = 81
"""Rates on the grid: evenly spaced over +- the prior's depth range per the passes' time span."""
FINE_RATE_POINTS = 41
"""... and again this many within two of those steps about the lowest point of the profile."""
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
    profile_nll: np.ndarray          # min over depth and length of the nll at each rate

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
              depth0_m: np.ndarray, rates_m_per_s: np.ndarray, length_m: np.ndarray) -> np.ndarray:
    """-log p(all passes' scales | d_0, r, l) on the grid depth0 x rates x lengths (module doc;
    size.passes_negative_log_likelihood); +inf where a pass's depth leaves the model's depth prior."""
    t = np.asarray(times_s, dtype=float)
    tau = t - t.mean()
    lo, hi = model.depth_prior_m
    outside = np.zeros((depth0_m.size, rates_m_per_s.size, length_m.size), dtype=bool)
    predicted = []
    for v, tk in zip(speeds_kmh, tau):
        d = depth0_m[:, None] + rates_m_per_s[None, :] * tk                       # depth0 x rates
        outside |= ((d < lo) | (d > hi))[:, :, None]
        g = size.predicted_scales(model, kind, v, np.clip(d.ravel(), lo, hi), length_m)   # lengths x (d0 r) x bands
        predicted.append(np.moveaxis(g.reshape(length_m.size, depth0_m.size, rates_m_per_s.size, -1), 0, 2))
    nll = size.passes_negative_log_likelihood(scales, sigmas, predicted, model.scale_floor)
    return np.where(outside, np.inf, nll)


def depth_trend(model: FinderModel, kind: str, scales: list, sigmas: list, speeds_kmh: list, times_s,
                alpha: float = GROWTH_ALPHA) -> DepthTrend | None:
    """The depth's trend of the passes (their sub-band scales and sigmas at the fused position,
    speeds in km/h, times in s); None with fewer than 3 passes or all at one time."""
    t = np.asarray(times_s, dtype=float)
    if t.size < 3 or np.ptp(t) <= 0.0:
        return None
    depth_grid, length_grid = size.grids(model)
    span = model.depth_prior_m[1] - model.depth_prior_m[0]
    rates = np.linspace(-span, span, RATE_POINTS) / float(np.ptp(t))
    if 0.0 not in rates:
        rates = np.sort(np.append(rates, 0.0))
    nll = trend_nll(model, kind, scales, sigmas, speeds_kmh, t, depth_grid, rates, length_grid)
    # the profile again on a fine grid about its lowest point (FINE_RATE_POINTS within +- 2 steps)
    j = int(np.argmin(nll.min(axis=(0, 2))))
    step = float(rates[1] - rates[0]) if rates.size > 1 else span / float(np.ptp(t))
    fine = np.linspace(rates[j] - 2.0 * step, rates[j] + 2.0 * step, FINE_RATE_POINTS)
    fine = fine[~np.isin(fine, rates)]
    nll = np.concatenate([nll, trend_nll(model, kind, scales, sigmas, speeds_kmh, t, depth_grid, fine, length_grid)],
                         axis=1)
    order = np.argsort(np.concatenate([rates, fine]))
    rates, nll = np.concatenate([rates, fine])[order], nll[:, order, :]
    profile = nll.min(axis=(0, 2))
    j = int(np.argmin(profile))
    i, _, k = np.unravel_index(int(np.argmin(nll[:, j, :])), (depth_grid.size, 1, length_grid.size))
    within = np.nonzero(profile <= profile[j] + 0.5)[0]
    sigma = max(0.5 * float(rates[within[-1]] - rates[within[0]]), 0.5 * float(np.min(np.diff(rates))))
    j0 = int(np.nonzero(rates == 0.0)[0][0])
    statistic = max(2.0 * float(profile[j0] - profile[j]), 0.0)
    p = 0.5 * float(stats.chi2.sf(statistic, 1)) if rates[j] > 0.0 else 1.0 - 0.5 * float(stats.chi2.sf(statistic, 1))
    return DepthTrend(int(t.size), float(t.min()), float(t.max()), float(t.mean()), float(depth_grid[i]),
                      float(length_grid[k]), float(rates[j]), sigma, p, float(alpha), rates, profile)
