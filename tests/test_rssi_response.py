"""The RSSI's part of a run (ttbi_studies.rssi_response), the sampled histories (ttbi_studies.sampled)
and the bridges the reproduction derives (ttbi_studies.paper_bridges), against closed forms.

Synthetic records of known parts: a force history with a spike between its steps (its impulse is
the triangle's area), rectangular lobes (their impulses), sinusoids (the low-pass's gain, the
energy shares). The bridge with the paper's f2 is checked by the eigen-analysis of the whole
track-bridge model (ttbi_bridge), not by the closed form it was solved with.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttbi_studies import rssi_response as rr
from ttbi_studies.sampled import interval_means, train_load_N

pytestmark = [pytest.mark.physics]


def test_interval_means_keep_the_impulse_of_a_spike_between_coarse_steps():
    """Coarse steps of 0.5 ms with 50 us fine steps inside one of them, where a triangular spike
    of 300 kN over 0.3 ms sits: the means are exact (the trapezoidal rule is exact on a piecewise
    linear history) and the spike's 45 N s is all in its interval."""
    dt, fine = 5e-4, 5e-5
    t = list(dt * np.arange(1, 11))                                  # 0.5 .. 5 ms
    t_fine = [2e-3 + fine * k for k in range(1, 10)]                 # inside [2, 2.5] ms
    times = np.array(sorted(t + t_fine))
    spike = np.interp(times, [2.1e-3, 2.25e-3, 2.4e-3], [0.0, 300e3, 0.0], left=0.0, right=0.0)
    force = 100e3 + 2e6 * times + spike                              # a ramp plus the spike
    means = interval_means(times, force, dt)
    ramp = 100e3 + 2e6 * dt * (np.arange(10) + 0.5)
    ramp[0] = 100e3 + 2e6 * dt                                       # before the first step: its value
    expected = ramp.copy()
    expected[4] += 0.5 * 300e3 * 0.3e-3 / dt                         # 45 N s spread over the interval
    assert means.shape == (10,)
    assert np.allclose(means, expected, rtol=0, atol=1e-6)
    assert (means[4] - ramp[4]) * dt == pytest.approx(45.0, rel=1e-12)


def test_train_load_sums_the_wheels():
    t = 5e-4 * np.arange(1, 201)
    forces = np.column_stack([90e3 + 0 * t, 100e3 + 1e3 * np.sin(2 * np.pi * 20 * t)])
    load = train_load_N({"step_t_s": t, "wheel_force_N": forces}, 5e-4)
    assert load.shape == (200,)
    both = interval_means(t, forces.sum(axis=1), 5e-4)
    assert np.array_equal(load, both)


def test_largest_lobe_impulse_of_rectangular_lobes():
    step = 5e-4
    x = np.zeros(100)
    x[10:14] = -10e3                       # 2 ms at -10 kN: 20 N s
    x[14:16] = 25e3                        # 1 ms at +25 kN: 25 N s
    x[40:42] = -12e3                       # 12 N s: a smaller negative lobe
    assert rr.largest_lobe_impulse_Ns(x, step, -1) == pytest.approx(20.0, rel=1e-12)
    assert rr.largest_lobe_impulse_Ns(x, step, +1) == pytest.approx(25.0, rel=1e-12)
    assert rr.largest_lobe_impulse_Ns(np.zeros(5), step) == 0.0


def test_the_lowpass_passes_the_band_and_halves_at_the_cut_off():
    step = 5e-4
    t = step * np.arange(40000)                                      # 20 s: the ends' transients are far away
    mid = slice(8000, 32000)
    for f, gain in ((20.0, 1.0), (150.0, 0.5), (600.0, 0.0)):
        y = rr.lowpass(np.sin(2 * np.pi * f * t), step, 150.0)[mid]
        assert np.max(np.abs(y)) == pytest.approx(gain, abs=2e-3), f
    # the peak of a band-limited change that starts and ends at zero (as an RSSI run minus its smooth
    # run does): a 20 Hz and a 600 Hz part under a slow envelope, only the first kept
    envelope = np.sin(np.pi * t / t[-1]) ** 2
    change = envelope * (3e3 * np.sin(2 * np.pi * 20 * t) + 50e3 * np.sin(2 * np.pi * 600 * t))
    assert rr.band_limited_peak_N(change, step, 150.0) == pytest.approx(3e3, rel=5e-3)


def test_energy_shares_and_quantiles_of_two_sinusoids():
    step = 1e-3
    t = step * np.arange(8192)
    x = 3.0 * np.sin(2 * np.pi * 40.0 * t) + 1.0 * np.sin(2 * np.pi * 120.0 * t)
    share_40 = 9.0 / 10.0                                            # energy goes as the amplitude squared
    assert rr.energy_share_below(x, step, 80.0) == pytest.approx(share_40, abs=2e-3)
    assert rr.energy_share_below(x, step, 200.0) == pytest.approx(1.0, abs=1e-4)      # leakage: 5e-5
    assert rr.energy_quantile_Hz(x, step, 0.5) == pytest.approx(40.0, abs=0.5)
    assert rr.energy_quantile_Hz(x, step, 0.95) == pytest.approx(120.0, abs=0.5)
    with pytest.raises(ValueError, match="share"):
        rr.energy_quantile_Hz(x, step, 0.0)


def test_the_rssi_part_is_the_difference_over_the_common_samples():
    a = np.arange(12.0).reshape(6, 2)
    b = np.ones((5, 2))
    assert np.array_equal(rr.deck_part_mps2(a, b), a[:5] - 1.0)
    assert np.array_equal(rr.force_change_N([3.0, 4.0, 5.0], [1.0, 1.0]), [2.0, 3.0])


@pytest.mark.parametrize("base, f2_Hz, v2_kmh", [("paper_base_140kmh_smooth", 20.92, 188.3),
                                                 ("paper_calibrated_140kmh_smooth", 21.74, 195.7)])
def test_the_mode2_speed_and_the_bridge_with_the_papers_f2(base, f2_Hz, v2_kmh):
    """The model's own 2.5 m x f2 speed (docs/model.md: 188.3 and 195.7 km/h), and the bridge whose
    loaded f2 the section's shear stiffness moves to 20 Hz: the eigen-analysis of the whole model
    finds f2 within 0.01 Hz of it and f1 within 0.05 % of the bundled bridge's."""
    from ttbi_common.scenario import load_scenario_file
    from ttbi_contact.runner.simulation import resolve_scenario
    from ttbi_studies.paper_bridges import bridge_with_loaded_f2, loaded_frequencies_Hz, mode2_speed_kmh
    scenario = load_scenario_file(resolve_scenario(base))
    f = loaded_frequencies_Hz(scenario)
    assert f[1] == pytest.approx(f2_Hz, abs=0.01)
    assert mode2_speed_kmh(scenario) == pytest.approx(v2_kmh, abs=0.05)
    moved = bridge_with_loaded_f2(scenario, 20.0)
    changed = dict(scenario, bridge=dict(scenario["bridge"], shear_modulus_Pa=moved["shear_modulus_Pa"],
                                         second_moment_m4=moved["second_moment_m4"]))
    g = loaded_frequencies_Hz(changed)
    assert g[1] == pytest.approx(20.0, abs=0.01)
    assert g[0] == pytest.approx(f[0], rel=5e-4)
    assert 0.01 < moved["shear_modulus_Pa"] / float(scenario["bridge"]["youngs_modulus_Pa"]) < 0.4
    assert math.isclose(3.6 * 2.5 * g[1], 180.0, abs_tol=0.1)
