"""Regenerate the reference histories that tests/test_reference_histories.py holds the code to.

    source scripts/env.sh && python tests/make_reference_histories.py

Runs the bundled default scenario (the paper's base model, section 4.1) and
``sprung_mass_biggs`` (section 3.2, Case 1) in process, without bag or output folder
(ttbi_contact.runner.run_simulation), and writes each one's histories to
tests/data/reference_histories/<scenario>.npz (np.savez_compressed, float64 and int64):

- per solver step: time and step size (s), wheel-rail force of every wheel (N), committed
  wheel-centre displacement of every wheel (m, up; VehicleModel.wheel_state after the step),
  contact points carrying force per wheel, STM iterations (evaluations) of the step;
- per sensor sample: time (s), deck acceleration (m/s^2) and deflection (m) at every station,
  total ballast-deck interface force (N), car body acceleration (m/s^2), and the largest force
  of every ballast-deck connection over the run (N).

The wheel positions of the run's histories are left out: they are the vehicle's kinematics
(x0 + v t), not a result. Run this only when a change of the numbers is intended, and say in
the commit why they changed; the references were made from the code of the commit that added
this script.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data" / "reference_histories"
DEFAULT_SCENARIO = "paper_base_140kmh_rssi_quarter"
SCENARIOS = (DEFAULT_SCENARIO, "sprung_mass_biggs")
# The run's histories kept (RunRecorder.arrays), and the one recorded here from every step.
RUN_KEYS = ("step_t_s", "step_dt_s", "wheel_force_N", "contact_points", "iterations", "sample_t_s",
            "bridge_acc_mps2", "bridge_disp_m", "interface_force_N", "body_acc_mps2", "interface_force_local_max_N")
WHEEL_DISP_KEY = "wheel_disp_m"


class _WheelDisplacements:
    """Run listener: the committed wheel-centre displacements (m, up) after every step."""

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.rows = []

    def on_step(self, t, dt, state, iterations):
        self.rows.append(self.vehicle.wheel_state()[0])

    def on_sample(self, t):
        pass


def reference_histories(scenario: str) -> dict:
    """The histories of one in-process run of ``scenario`` (a bundled name), as stored."""
    from ttbi_contact.runner import run_simulation
    from ttbi_contact.simulation import load_simulation

    sim = load_simulation(scenario)
    wheels = _WheelDisplacements(sim.vehicle)
    result = run_simulation(sim, write_bag=False, listeners=(wheels,))
    if not result.summary["complete"]:
        raise RuntimeError(f"{scenario}: the run did not complete: {result.summary.get('error')}")
    out = {key: np.asarray(result.histories[key]) for key in RUN_KEYS}
    out[WHEEL_DISP_KEY] = np.array(wheels.rows, dtype=float).reshape(len(wheels.rows), -1)
    return out


def data_path(scenario: str) -> Path:
    return DATA_DIR / f"{scenario}.npz"


def main() -> int:
    DATA_DIR.mkdir(parents=True, exist_ok=True)
    for scenario in SCENARIOS:
        histories = reference_histories(scenario)
        np.savez_compressed(data_path(scenario), **histories)
        shapes = ", ".join(f"{k} {v.shape}" for k, v in histories.items())
        print(f"{data_path(scenario)}: {data_path(scenario).stat().st_size / 1e6:.2f} MB; {shapes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
