"""The calibration sweep (ttbi_studies.calibration): its cases keep T1 = 0.18 s, the curve is read
from the sweep's records, and the figure is written."""

import numpy as np
import pytest

from reference_solutions import timoshenko_simply_supported_frequencies_hz
from ttbi_studies.calibration import (CHOSEN_MASS_T_PER_M, ENDS_KEY, MASSES_T_PER_M, PAPER_PEAK_MPS2,
                                      calibration_sweep, plot_calibration, run_calibration)
from ttbi_studies.spec import load_sweep

pytestmark = [pytest.mark.physics]


def test_every_case_keeps_the_first_period_and_has_its_mass(tmp_path):
    sweep = load_sweep(calibration_sweep(), output=tmp_path / "cal")
    assert len(sweep.cases) == 2 * len(MASSES_T_PER_M)
    masses = []
    for case in sweep.cases:
        b = case.scenario["bridge"]
        assert case.scenario["vehicle"]["speed_kmh"] == 100.0
        assert case.scenario["irregularities"]["rssi"] == []
        f1 = timoshenko_simply_supported_frequencies_hz(
            float(b["youngs_modulus_Pa"]), float(b["shear_modulus_Pa"]), float(b["shear_coefficient"]),
            float(b["area_m2"]), float(b["second_moment_m4"]), float(b["density_kg_per_m3"]),
            float(b["length_m"]), 1)[0]
        assert 1.0 / f1 == pytest.approx(0.18, rel=1e-4)
        masses.append(float(b["area_m2"]) * float(b["density_kg_per_m3"]) / 1e3)
    assert sorted(set(np.round(masses, 9))) == sorted(MASSES_T_PER_M)
    assert {case.parameters[ENDS_KEY] for case in sweep.cases} == {True, False}


def test_curve_of_the_chosen_mass_and_its_figure(tmp_path):
    """One car on the short model (two runs): the chosen bridge without shear across the ends
    is at the paper's 0.05 m/s^2 within 20 % here too; the shear across the ends lowers it."""
    curve = run_calibration(tmp_path / "cal", quick=True, workers=1, masses_t_per_m=[CHOSEN_MASS_T_PER_M])
    assert curve["missing"] == []
    chosen = curve["chosen"]
    assert chosen["mass_t_per_m"] == CHOSEN_MASS_T_PER_M
    assert abs(chosen["peak_mps2"] / PAPER_PEAK_MPS2 - 1.0) < 0.2
    with_ends = curve["curves"]["shear_at_bridge_ends"][0]
    assert with_ends["peak_mps2"] < chosen["peak_mps2"]
    png = plot_calibration(curve, tmp_path / "fig" / "calibration.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
