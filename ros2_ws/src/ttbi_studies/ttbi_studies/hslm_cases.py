"""What the EN 1991-2 dynamic check runs: the bridge as assessed, and one sweep per HSLM train
over its speed grid (hslm_speeds.py), on the sweep machinery (spec, execute, store).

The bridge as assessed (:func:`assessed_scenario`) is the given scenario's track, bridge and
sensors with:

- the vehicle replaced by the train as moving forces (``vehicle.type: hslm``, P / 2 per rail;
  EN 1991-2 6.4.6.1.1: the HSLM check is made with moving point forces);
- a smooth rail (no RSSI, no random profile): EN 1991-2 6.4.6.4 takes the track irregularities
  into account separately, by the factor phi'' of Annex C, not in this analysis;
- the approach and exit of the track set by the rule of docs/model.md ("Trains longer than
  the modelled track") instead of given lengths, unless asked to keep them: the 400 m train
  rides on the track's foundation beyond the modelled track, where a moving force carries
  nothing to the deck (on the calibrated deck at 180 km/h the EN 1990 peak under HSLM-A1 is
  the same, 0.4199 m/s^2, on the rule's 28.5 m and on the bundled 80 m);
- one step size of ASSESSMENT_STEP_S for the whole run (moving forces need no fine steps), on
  until the last axle is FREE_VIBRATION_GAP_M past the bridge;
- optionally the additional damping of EN 1991-2 6.4.6.3.1(3), Figure 6.15 (eq. (6.13)), added
  to the bridge's damping ratio: the allowance for vehicle-bridge interaction that EN 1991-2
  makes when the analysis uses moving forces (spans below 30 m).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from ttbi_common.scenario import ScenarioError
from ttbi_vehicle.hslm import HSLM_A

from .hslm_speeds import resonant_speeds_kmh, speed_grid_kmh
from .spec import load_sweep
from .store import atomic_write_text

ASSESSMENT_STEP_S = 1.0e-3
"""The step of the assessment's runs (s). Chosen by a step study on the calibrated deck under
HSLM-A1 at 180 km/h (its resonance v = n0 D / 2): the EN 1990 peak deck acceleration was
0.4198, 0.4198, 0.4199 and 0.4198 m/s^2 with steps of 0.25, 0.5, 1 and 2 ms (0.03 % apart)."""
SCENARIO_FILE = "assessed_scenario.yaml"
FREE_VIBRATION_GAP_M = 20.0
"""Each run goes on until the last axle is this far past the bridge (m): 0.3 to 0.5 s of free
vibration at 144 to 240 km/h, so that the EN 1990 low-pass sees the record's decay, not its cut."""


def additional_damping_percent(span_m: float) -> float:
    """EN 1991-2 6.4.6.3.1(3), eq. (6.13) (Figure 6.15): the additional damping Delta zeta (%)
    that allows for vehicle-bridge interaction in an analysis with moving forces,
    (0.0187 L - 0.00064 L^2) / (1 - 0.0441 L - 0.0044 L^2 + 0.000255 L^3) for a span L < 30 m
    (m), 0 from 30 m on."""
    L = float(span_m)
    if L >= 30.0 or L <= 0.0:
        return 0.0
    return max(0.0, (0.0187 * L - 0.00064 * L ** 2) / (1.0 - 0.0441 * L - 0.0044 * L ** 2 + 0.000255 * L ** 3))


def assessed_scenario(scenario: dict, keep_track_lengths: bool = False, interaction_damping: bool = False) -> dict:
    """The bridge as assessed (module doc), with a placeholder train (HSLM-A1 at 200 km/h) that
    every case replaces."""
    s = copy.deepcopy(scenario)
    if "bridge" not in s or not isinstance(s["bridge"], dict):
        raise ScenarioError("bridge", s.get("bridge"), "the scenario needs a bridge section")
    s["name"] = f"{s.get('name', 'scenario')}_hslm"
    s["description"] = f"EN 1991-2 HSLM check of: {s.get('description', s.get('name', ''))}"
    s["vehicle"] = {"type": "hslm", "hslm": "A1", "speed_kmh": 200.0}
    s["irregularities"] = {}
    if not keep_track_lengths and isinstance(s.get("track"), dict):
        s["track"].pop("approach_length_m", None)
        s["track"].pop("exit_length_m", None)
    sample_rate = float((s.get("sensors") or {}).get("sample_rate_Hz", 1000.0))
    step = min(ASSESSMENT_STEP_S, 1.0 / sample_rate)
    s["solver"] = dict(s.get("solver") or {}, coarse_step_s=step, fine_step_s=step)
    s["solver"].pop("fine_window_m", None)
    s["run"] = {"end_gap_m": FREE_VIBRATION_GAP_M}
    if interaction_damping:
        damping = dict(s["bridge"].get("damping") or {})
        ratio = float(damping.get("ratio", 0.02))
        damping["ratio"] = ratio + additional_damping_percent(float(s["bridge"]["length_m"])) / 100.0
        s["bridge"]["damping"] = damping
    return s


@dataclass(frozen=True)
class TrainPlan:
    """One train's part of the check: its name, speed grid (km/h) and resonant speeds."""

    name: str
    speeds_kmh: tuple
    resonances_kmh: tuple          # (i, v_i km/h) inside the range


def train_plans(trains, v_start_kmh: float, v_max_kmh: float, n0_hz: float, damping_ratio: float) -> list:
    """The speed grid of every train (hslm_speeds.speed_grid_kmh)."""
    plans = []
    for name in trains:
        t = HSLM_A[name]
        grid = speed_grid_kmh(v_start_kmh, v_max_kmh, n0_hz, t.coach_length_m, t.intermediate_coaches, damping_ratio)
        plans.append(TrainPlan(name, tuple(float(v) for v in grid),
                               tuple(resonant_speeds_kmh(n0_hz, t.coach_length_m, v_start_kmh, v_max_kmh))))
    return plans


def write_assessed_scenario(out: Path, scenario: dict) -> Path:
    """The bridge as assessed, written into the output folder (the sweeps' base)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / SCENARIO_FILE
    atomic_write_text(path, "# The bridge of the EN 1991-2 HSLM check (ttbi_studies.hslm_cases)\n"
                      + yaml.safe_dump(scenario, sort_keys=False))
    return path


def train_sweeps(out: Path, scenario_path: Path, plans: list) -> dict:
    """One sweep per train (name -> spec.Sweep) into out/studies/hslm_<train>: the train's
    speeds, slowest first (the longest runs start first). Every case differs from the
    validated base only in train and speed, both checked when the plans were made, so the
    cases are not checked one by one again."""
    sweeps = {}
    for plan in plans:
        doc = {"name": f"hslm_{plan.name}", "description": f"HSLM-{plan.name} over its speed grid",
               "base": str(scenario_path.resolve()), "set": {"vehicle.hslm": plan.name},
               "parameters": {"vehicle.speed_kmh": sorted(plan.speeds_kmh)}}
        sweeps[plan.name] = load_sweep(doc, output=out / "studies" / f"hslm_{plan.name}", validate=False)
    return sweeps


def check_cases(scenario: dict, plans: list) -> None:
    """Every train at its lowest and highest speed through the scenario check
    (ttbi_contact.runner.simulation.check_scenario): a refusal names the field."""
    from ttbi_contact.runner.simulation import check_scenario
    for plan in plans:
        for v in (plan.speeds_kmh[0], plan.speeds_kmh[-1]):
            s = copy.deepcopy(scenario)
            s["vehicle"] = dict(s["vehicle"], hslm=plan.name, speed_kmh=v)
            check_scenario(s)


def all_sweeps(sweeps: dict) -> list:
    """The sweeps in the order they are submitted: the longest trains' first."""
    return sorted(sweeps.values(), key=lambda sw: -len(sw.cases))


def speed_text(v_kmh: float) -> str:
    """A speed as the report writes it (km/h, up to two decimals)."""
    return f"{v_kmh:.2f}".rstrip("0").rstrip(".") if not math.isnan(v_kmh) else "-"

