"""The deck acceleration band split (ttbi_studies.bands) on synthetic records with known parts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttbi_studies.bands import band_edges_hz, deck_acceleration_bands, split_bands

pytestmark = [pytest.mark.physics]

FREQS_HZ = (5.3, 19.5, 42.0)          # a loaded 16 m deck's first three modes, about
FS_HZ = 1000.0


def _burst(t, centre_s, width_s):
    """Smooth envelope (Gaussian): its spectrum is about 1/width wide, far narrower than the bands."""
    return np.exp(-0.5 * ((t - centre_s) / width_s) ** 2)


def _synthetic():
    """A crossing-like record from rest to rest: a slow quasi-static bump, then bursts at f1, f2, 60 Hz.

    Peaks (m/s^2): 0.04 quasi-static, 0.30 mode 1, 0.20 mode 2, 0.50 at 60 Hz (above sqrt(f2 f3))."""
    t = np.arange(0.0, 8.0, 1.0 / FS_HZ)
    parts = {
        "quasi_static": 0.04 * _burst(t, 4.0, 0.8),                               # below 0.5 f1
        "mode_1": 0.30 * _burst(t, 3.0, 0.6) * np.sin(2 * np.pi * FREQS_HZ[0] * t),
        "mode_2": 0.20 * _burst(t, 4.5, 0.5) * np.sin(2 * np.pi * FREQS_HZ[1] * t),
        "higher": 0.50 * _burst(t, 5.0, 0.3) * np.sin(2 * np.pi * 60.0 * t),
    }
    return t, parts


def test_band_edges_lie_between_the_loaded_modes():
    e = band_edges_hz(FREQS_HZ)
    assert e["quasi_static"] == (0.0, pytest.approx(0.5 * 5.3))
    assert e["mode_1"][1] == pytest.approx(math.sqrt(5.3 * 19.5)) == e["mode_2"][0]
    assert e["mode_2"][1] == pytest.approx(math.sqrt(19.5 * 42.0)) == e["higher"][0]
    assert e["higher"][1] == math.inf
    for f, band in zip(FREQS_HZ[:2], ("mode_1", "mode_2")):
        assert e[band][0] < f < e[band][1]
    with pytest.raises(ValueError, match="frequencies_hz"):
        band_edges_hz([19.5, 5.3, 42.0])


def test_each_known_component_lands_in_its_band():
    t, parts = _synthetic()
    a = sum(parts.values())
    split = split_bands(a, FS_HZ, band_edges_hz(FREQS_HZ))
    # the bands add up to the record
    assert np.max(np.abs(sum(split.values()) - a)) < 1e-12
    for name, part in parts.items():
        # each band reproduces its own component sample by sample within 0.5 % of its peak
        assert np.max(np.abs(split[name] - part)) < 5e-3 * np.max(np.abs(part)), name


def test_band_peaks_raw_and_en1990_peaks():
    t, parts = _synthetic()
    a = sum(parts.values())
    out = deck_acceleration_bands(t, a, FREQS_HZ)
    for name, peak in (("quasi_static", 0.04), ("mode_1", 0.30), ("mode_2", 0.20), ("higher", 0.50)):
        assert out["peak_mps2"][name] == pytest.approx(peak, rel=5e-3), name
    assert out["dominant_band"] == "higher"
    assert out["raw_peak_mps2"] == pytest.approx(np.max(np.abs(a)), rel=1e-12)
    # EN 1990: cut-off max(30 Hz, 1.5 f1, f3) = 42 Hz; the 60 Hz burst is filtered out (gain
    # 1/(1 + (60/42)^8) = 0.05), what remains is about the largest of the slower parts' sum
    assert out["en1990_cutoff_Hz"] == pytest.approx(42.0)
    slow = parts["quasi_static"] + parts["mode_1"] + parts["mode_2"]
    assert out["en1990_peak_mps2"] == pytest.approx(np.max(np.abs(slow)), rel=0.06)
    assert out["en1990_peak_mps2"] < 0.7 * out["raw_peak_mps2"]


def test_non_uniform_samples_are_refused():
    t = np.array([0.0, 0.001, 0.003, 0.004])
    with pytest.raises(ValueError, match="uniformly"):
        deck_acceleration_bands(t, np.zeros(4), FREQS_HZ)
