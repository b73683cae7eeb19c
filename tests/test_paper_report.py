"""The reproduction's finding-by-finding table (ttbi_studies.paper_findings / paper_report) on
synthetic results: each verdict follows from the numbers, and changes when the numbers do."""

from __future__ import annotations

import ast
import copy
from pathlib import Path

import pytest

from ttbi_studies import paper_findings as pfind
from ttbi_studies.paper_report import ablation_lines, findings_lines

pytestmark = [pytest.mark.physics]

BANDS_SMOOTH = {"span_2_8": {"peak_mps2": {"quasi_static": 0.02, "mode_1": 0.20, "mode_2": 0.010, "higher": 0.03}},
                "span_4_8": {"peak_mps2": {"quasi_static": 0.03, "mode_1": 0.25, "mode_2": 0.002, "higher": 0.02}}}


def _bands(scale_mode2: float, scale_higher: float) -> dict:
    out = copy.deepcopy(BANDS_SMOOTH)
    for st in out.values():
        st["peak_mps2"]["mode_2"] *= scale_mode2
        st["peak_mps2"]["higher"] *= scale_higher
    return out


def _family(**over) -> dict:
    """A family's results that reproduce every finding (the paper's numbers, or close to them)."""
    r = {
        "fig09_force_increase": 0.62, "fig09_max_force_rssi_N": 161e3, "fig09_max_force_smooth_N": 99.4e3,
        "fig06_depth_m": 0.8e-3,
        "fig11_effect_max_place_m": 4.0, "fig11_effect_max_speed_kmh": 180.0, "fig11_effect_max_mps2": 0.3,
        "frequencies_Hz": [5.3, 19.8, 44.0], "frequencies_source": "loaded",
        "critical_speeds": [{"mode": 2, "spacing_m": 2.5, "harmonic": 1, "speed_kmh": 178.2}],
        "fig11_effect_at_180_by_place_mps2": {"0": 0.01, "2": 0.08, "4": 0.30, "6": 0.05, "8": 0.01, "10": 0.06,
                                              "12": 0.28, "14": 0.07, "16": 0.01},
        "fig11_effect_speed_correlation": 0.8, "fig11_effect_mean_by_speed_mps2": {"40": 0.01, "200": 0.2},
        "fig09_rssi_quarter_bands": _bands(10.0, 5.0), "fig09_smooth_bands": BANDS_SMOOTH,
        "fig12_local_train_increase_max": 0.16, "fig12_local_increase_max": 0.04, "fig12_train_increase_max": 0.05,
        "fig12_total_increase_max": 0.01,
        "fig13_peak_force_length_m": 0.30, "fig13_peak_force_N": 140e3, "fig13_force_shortest_N": 110e3,
        "fig13_force_longest_N": 101e3,
        "fig14_force_smooth_N": 101e3, "fig14_force_cavity_N": 150e3, "fig14_force_bulge_N": 205e3,
        "fig14_acc_smooth_mps2": 0.051, "fig14_acc_cavity_mps2": 0.21, "fig14_acc_bulge_mps2": 0.28,
    }
    r.update(over)
    return r


def _verdicts(results) -> dict:
    return {(row["id"], row["family"]): row["verdict"] for row in pfind.findings_table(results)}


def test_a_family_with_the_papers_numbers_reproduces_every_finding_it_has_numbers_for():
    v = _verdicts({"families": {"x": _family()}})
    assert v.pop(("F12b", "x")) == "not run"            # no position of the largest connection given
    assert set(v.values()) == {"yes"}, v


@pytest.mark.parametrize("key, value, finding, verdict", [
    ("fig09_force_increase", 2.86, "F9", "no"),                 # 3.9x as the light deck gives
    ("fig09_force_increase", 0.85, "F9", "partly"),             # 42 % off
    ("fig11_effect_max_place_m", 8.0, "F11a", "partly"),        # right speed, midspan
    ("fig11_effect_speed_correlation", -0.7, "F11c", "no"),     # shrinks with speed
    ("fig11_effect_speed_correlation", 0.3, "F11c", "partly"),
    ("fig12_local_train_increase_max", 0.012, "F12a", "no"),
    ("fig13_peak_force_length_m", 0.067, "F13", "partly"),      # rises and falls, but far below R
    ("fig14_force_cavity_N", 350e3, "F14f", "no"),              # cavity above the bulge, 2.4x off
    ("fig14_force_cavity_N", 190e3, "F14f", "partly"),          # 28 % off
    ("fig14_acc_smooth_mps2", 0.24, "F14a", "no"),
])
def test_each_verdict_follows_the_numbers(key, value, finding, verdict):
    v = _verdicts({"families": {"x": _family(**{key: value})}})
    assert v[(finding, "x")] == verdict
    # and only that finding changed
    others = {k: val for k, val in v.items() if k[0] not in (finding, "F12b")}
    assert set(others.values()) == {"yes"}


def test_least_effect_elsewhere_than_midspan_and_no_mode_2_are_no():
    by = dict(_family()["fig11_effect_at_180_by_place_mps2"], **{"8": 0.2})
    v = _verdicts({"families": {"x": _family(fig11_effect_at_180_by_place_mps2=by,
                                             fig09_rssi_quarter_bands=_bands(1.2, 1.1))}})
    assert v[("F11b", "x")] == "no" and v[("F10", "x")] == "no"
    v = _verdicts({"families": {"x": _family(fig09_rssi_quarter_bands=_bands(1.2, 3.0))}})
    assert v[("F10", "x")] == "partly"                    # higher modes only


def test_the_light_deck_numbers_give_no_and_the_explanations_come_from_runs():
    light = _family(fig09_force_increase=2.86, fig14_force_cavity_N=350.8e3, fig14_force_bulge_N=332.4e3,
                    fig14_acc_smooth_mps2=0.24, fig14_acc_cavity_mps2=0.41, fig14_acc_bulge_mps2=1.57,
                    fig14_smooth_bands={"span_4_8": {"dominant_band": "higher", "peak_mps2": {
                        "quasi_static": 0.08, "mode_1": 0.03, "mode_2": 0.01, "higher": 0.15}}},
                    cancellation_speeds_2_5m_kmh=[100.6, 33.5])
    ablation = {"light": {"a": {"fig09_force_increase": 2.86}, "d500": {"fig09_force_increase": 0.58,
                                                                       "fig14_force_cavity_N": 152e3,
                                                                       "fig14_force_bulge_N": 150e3}}}
    rows = {r["id"]: r for r in pfind.findings_table({"families": {"light": light}, "ablation": ablation})}
    assert rows["F9"]["verdict"] == "no" and "d500" in rows["F9"]["why"] and "+58 %" in rows["F9"]["why"]
    assert rows["F14f"]["verdict"] == "no"                # cavity > bulge and 2.4x off
    assert rows["F14f"]["why"] == "open"                  # d500 gets 148 but not 210 kN within 20 %
    assert rows["F14a"]["verdict"] == "no"
    assert "cancellation" in rows["F14a"]["why"] and "101 km/h" in rows["F14a"]["why"]
    assert rows["F11b"]["why"] == "open"                   # no run explains it
    # without a run that shows a reason, F9's why is the geometry of Figure 6, not invented
    rows = {r["id"]: r for r in pfind.findings_table({"families": {"light": light}})}
    assert "Figure 6" in rows["F9"]["why"]


def test_ablation_rows_and_report_lines():
    results = {"families": {"light": _family()}, "ablation": {"light": {
        "a": {"fig09_force_increase": 2.86, "fig14_force_smooth_N": 99.5e3, "fig14_force_cavity_N": 350.8e3,
              "fig14_force_bulge_N": 332.4e3},
        "d500": {"fig09_force_increase": 0.55, "fig14_force_smooth_N": 99e3, "fig14_force_cavity_N": 150e3,
                 "fig14_force_bulge_N": 200e3}}}}
    rows = pfind.ablation_rows(results)
    assert [r["matches"] for r in rows] == [[], ["+60 %", "148 kN", "210 kN"]]
    text = "\n".join(ablation_lines(results))
    assert "| light | (d500) | +55 % | 99 / 150 / 200 kN | +60 %, 148 kN, 210 kN |" in text
    assert "(d500) on the light bridge" in text
    table = "\n".join(findings_lines(results))
    assert "| F9 | 140 km/h, RSSI at L/4: wheel-rail force up to +60 % | light | +62 % (161.0 vs 99.4 kN) | **yes** |" in table


def test_sprung_mass_reference_stays_independent_of_the_simulator():
    """The Figure 8 reference lives in the package but imports only numpy and scipy."""
    import ttbi_studies.sprung_mass_reference as ref
    tree = ast.parse(Path(ref.__file__).read_text())
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            modules |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, "no relative imports"
            modules.add(node.module.split(".")[0])
    assert modules <= {"__future__", "numpy", "scipy"}, modules
