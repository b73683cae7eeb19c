"""The default scenario and the sprung mass give today's numbers (tests/data/reference_histories).

A change to the core that is meant to keep behaviour and numbers (a refactor, a faster kernel)
must reproduce the committed histories of both runs (tests/make_reference_histories.py says
what they hold and how they were made): every float history to 1e-12 of its largest magnitude,
the step schedule, the iteration counts and the contact-point counts exactly.
"""

import numpy as np
import pytest

from make_reference_histories import SCENARIOS, data_path, reference_histories

pytestmark = [pytest.mark.physics]

RELATIVE_TOLERANCE = 1e-12


def relative_differences(got: dict, reference) -> dict:
    """Per history: max |got - reference| / max |reference| (0 for an all-zero reference)."""
    out = {}
    for key in reference.files:
        ref = reference[key]
        value = np.asarray(got[key])
        assert value.shape == ref.shape, f"{key}: shape {value.shape}, reference {ref.shape}"
        if ref.size == 0:
            out[key] = 0.0
            continue
        scale = float(np.max(np.abs(ref)))
        difference = float(np.max(np.abs(value.astype(float) - ref.astype(float))))
        out[key] = difference / scale if scale > 0.0 else difference
    return out


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_run_reproduces_its_reference_histories(scenario):
    reference = np.load(data_path(scenario))
    got = reference_histories(scenario)
    assert set(got) == set(reference.files)
    # The step schedule, the iterations and the contact points are counts: equal.
    for key in ("step_dt_s", "iterations", "contact_points"):
        np.testing.assert_array_equal(got[key], reference[key], err_msg=key)
    differences = relative_differences(got, reference)
    worst = max(differences, key=differences.get)
    print(f"{scenario}: largest relative difference {differences[worst]:.3g} ({worst})")
    too_far = {k: v for k, v in differences.items() if v > RELATIVE_TOLERANCE}
    assert not too_far, f"{scenario}: histories differ by more than {RELATIVE_TOLERANCE} of their largest: {too_far}"
    # The references are runs that did something: wheel forces and deck response are there.
    assert np.max(reference["wheel_force_N"]) > 0.0 and np.max(np.abs(reference["bridge_acc_mps2"])) > 0.0
