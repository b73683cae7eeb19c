"""Many passes of one bridge (ttbi_inspect.estimator.fusion, .trend, .size).

- The 95 % range against closed forms: a normal posterior's is its central +-1.96 sigma; an
  exponential one piled at the prior's end reaches that end, from 1 + 0.05 ln 0.05.
- The likelihood of many passes against closed forms: for one pass and no per-pass error it is
  the single pass's; the common error's Sherman-Morrison marginal equals the Gaussian with the
  full covariance written out.
- The trend on sub-band scales made from the model's own response table (the forward model the
  estimator inverts, with the table's errors drawn as the likelihood assumes): a growing depth's
  rate recovered within its stated sigma (three of them) and reported as growing; a constant
  depth not.
- Fusion on real twin passes (the one-car train on the calibrated deck): five
  passes of a 0.15 mm x 70 mm cavity at 0.03 m/s^2 noise, two or more of whose single scores are
  below the threshold, fused above it and above every single one, placed within 0.10 m, the table
  brought to each pass at the fused position; three defect-free passes fused stay below it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttbi_inspect.estimator import size, trend
from ttbi_inspect.estimator.finder import estimate_pass
from ttbi_inspect.estimator.fusion import PassRecord, fuse, fused_comb
from ttbi_inspect.model.finder_model import default_model
from ttbi_inspect.offline import cases

MODEL = default_model()


def test_the_95_percent_range_is_the_shortest_interval():
    """size.shortest_range on a fine grid: a normal posterior (mean 0.5, sigma 0.05) gives 0.5 +-
    1.96 sigma; p ~ exp(-(1 - x) / 0.05) on [0, 1], piled at the end, gives [1 + 0.05 ln 0.05, 1]
    (the 2.5-97.5 % interval, [0.8156, 0.9987], leaves the end out). Within 0.002: the grid step
    and the quantiles' spacing (1/2000)."""
    x = np.linspace(0.0, 1.0, 4001)
    lo, hi = size.shortest_range(x, np.exp(-0.5 * ((x - 0.5) / 0.05) ** 2))
    assert abs(lo - (0.5 - 1.96 * 0.05)) < 0.002 and abs(hi - (0.5 + 1.96 * 0.05)) < 0.002
    lo, hi = size.shortest_range(x, np.exp(-(1.0 - x) / 0.05))
    assert abs(lo - (1.0 + 0.05 * np.log(0.05))) < 0.002 and hi > 0.999


def test_passes_likelihood_reduces_to_the_single_pass_one():
    rng = np.random.default_rng(3)
    depth, length = size.grids(MODEL)
    g = size.predicted_scales(MODEL, "cavity", 140.0, depth, length)
    bands = len(MODEL.sub_bands_hz)
    a, s = [0.4, 0.3, 0.25][:bands], [0.02, 0.05, 0.08][:bands]
    one = size.negative_log_likelihood(MODEL, a, s, "cavity", 140.0, floor=0.2)
    saved = size.PASS_ERRORS
    try:
        size.PASS_ERRORS = (0.0,)
        many = size.passes_negative_log_likelihood([a], [s], [g], 0.2)
    finally:
        size.PASS_ERRORS = saved
    assert np.allclose(many - many.min(), one - one.min(), atol=1e-9)
    # the common error's marginal against the Gaussian with the covariance written out, one band
    k = 4
    gk, ak, sk = rng.uniform(0.2, 1.0, k), rng.uniform(0.2, 1.0, k), rng.uniform(0.01, 0.1, k)
    f = 0.15
    cov = np.diag(sk ** 2) + f * f * np.outer(gk, gk)
    r = ak - gk
    exact = 0.5 * (r @ np.linalg.solve(cov, r) + np.linalg.slogdet(cov)[1])
    size.PASS_ERRORS = (0.0,)
    try:
        sm = size.passes_negative_log_likelihood([[x] for x in ak], [[x] for x in sk], [np.array([x]) for x in gk], f)
    finally:
        size.PASS_ERRORS = saved
    assert float(sm) == pytest.approx(exact, rel=1e-12)


def _scales_of(depths_m, length_m, speeds_kmh, rng, common=0.1, per_pass=0.05, noise=0.02):
    """Sub-band scales of passes of one defect from the model's table, with a common error per band,
    a per-pass error and a measurement noise (what size.passes_negative_log_likelihood assumes)."""
    bands = len(MODEL.sub_bands_hz)
    e_common = rng.normal(0.0, common, bands)
    scales, sigmas = [], []
    for d, v in zip(depths_m, speeds_kmh):
        g = size.predicted_scales(MODEL, "cavity", v, np.array([d]), np.array([length_m]))[0, 0]
        a = g * (1.0 + e_common) * (1.0 + rng.normal(0.0, per_pass, bands)) + rng.normal(0.0, noise, bands)
        scales.append(list(a))
        sigmas.append([noise] * bands)
    return scales, sigmas


def test_trend_recovers_a_growing_depth_and_leaves_a_constant_one():
    rng = np.random.default_rng(11)
    n = 20
    t = np.arange(n) * trend.DAY_S
    speeds = rng.uniform(60.0, 200.0, n)
    growing = 0.3e-3 + (0.6e-3 / (n - 1)) * np.arange(n)
    scales, sigmas = _scales_of(growing, 0.07, speeds, rng)
    tr = trend.depth_trend(MODEL, "cavity", scales, sigmas, list(speeds), t)
    true_rate = 0.6e-3 / (n - 1) / trend.DAY_S
    print("growing:", tr.to_json(), "true mm/day", true_rate * trend.DAY_S * 1e3)
    assert tr.growing and tr.p_value < 1e-3
    assert abs(tr.rate_m_per_s - true_rate) < 3.0 * tr.rate_sigma_m_per_s
    assert abs(tr.rate_m_per_s / true_rate - 1.0) < 0.3
    for seed in (12, 13, 14):
        rng = np.random.default_rng(seed)
        scales, sigmas = _scales_of(np.full(n, 0.6e-3), 0.07, speeds, rng)
        tr = trend.depth_trend(MODEL, "cavity", scales, sigmas, list(speeds), t)
        print("constant:", tr.to_json())
        assert not tr.growing
        assert abs(tr.rate_m_per_s) < 3.0 * tr.rate_sigma_m_per_s + 1e-12


@pytest.fixture(scope="module")
def passes():
    """Five passes of a shallow cavity and three defect-free ones, one installation (all stations)."""
    nominal = cases.nominal_scenario(cases.DEFAULT_DECK, 1)
    drawn = cases.draw_cases(0, 8, 424242, prior=0.02, stations=range(1, 8))
    out = {"defect": [], "free": []}
    for k, case in enumerate(drawn):
        case = dict(case, noise_mps2=0.03)
        which = "defect" if k < 5 else "free"
        if which == "defect":
            case["rssi"] = {"position_m": 10.3, "length_m": 0.07, "amplitude_m": -0.15e-3}
        meas = cases.measure(case, nominal)
        est = estimate_pass(MODEL, meas, cases.prior_kinematics(case, nominal), 16.0, nominal, refine=False)
        out[which].append(PassRecord(case["id"], k * 86400.0, meas, nominal, est))
    return out


@pytest.mark.physics
def test_shallow_cavity_found_by_fusing_passes_none_found_alone(passes):
    singles = [r.estimate.detection.score for r in passes["defect"]]
    fused = fuse(passes["defect"], MODEL)
    print("single scores", singles, "fused", fused.score, fused.position_m, fused.kind,
          fused.size and fused.size.depth_m)
    assert sum(score < MODEL.threshold for score in singles) >= 2     # measured: two of the five below 5.0
    assert fused.score > max(MODEL.threshold, max(singles))             # measured: 8.7
    assert abs(fused.position_m - 10.3) < 0.10 and fused.kind == "cavity"   # measured: +0.062 m
    assert len(fused.at_fused) == 5
    lo, hi = fused.size.depth_range_m
    assert lo <= 0.15e-3 <= hi
    # the table brought to each pass at the fused size (table_at_pass.py), and the fused size read on
    # it: the cavity at 10.3 m responds more than the table's at 5.0 m below 225 Hz (measured: the
    # factors 1.06-1.14 in the two lower sub-bands; the third tells nothing of so shallow a defect
    # and keeps 1)
    factors = np.array([p.table_factors for p in fused.at_fused])
    print("table factors at the fused position", np.round(factors, 3).tolist())
    assert factors.shape == (5, 3)
    assert np.all((factors[:, :2] > 1.02) & (factors[:, :2] < 1.3))
    kept = [p for p in fused.at_fused if p.agrees]
    again = size.posterior_from(MODEL, "cavity", size.fused_negative_log_likelihood(
        MODEL, [p.refinement.band_scales for p in kept], [p.refinement.band_sigmas for p in kept], "cavity",
        [p.speed_kmh for p in kept], band_factors=[p.table_factors for p in kept]))
    assert again.depth_m == fused.size.depth_m and again.length_m == fused.size.length_m


@pytest.mark.physics
def test_defect_free_passes_fused_stay_below_the_threshold(passes):
    x, z = fused_comb([r.estimate for r in passes["free"]])
    print("fused defect-free score", float(z.max()))
    assert float(z.max()) < MODEL.threshold
    assert not fuse(passes["free"], MODEL).rssi_present
