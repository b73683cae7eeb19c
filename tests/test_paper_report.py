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


# ---------------------------------------------------------------------------------------------
# the explanations' rules (paper_explanations' quantities -> paper_findings' reasons)
# ---------------------------------------------------------------------------------------------

def _mode2_study(mode2_by_place: dict, effect_by_place: dict, speed: float = 188.3, f2: float = 20.92) -> dict:
    places = [float(p) for p in mode2_by_place]
    return {"speed_kmh": speed, "frequencies_Hz": [5.59, f2, 43.3], "smooth_peak_mps2": 0.918,
            "smooth_band_max_mps2": {"quasi_static": 0.27, "mode_1": 0.81, "mode_2": 0.09, "higher": 0.12},
            "by_place": {p: {"effect_mps2": effect_by_place[p],
                             "part_band_max_mps2": {"quasi_static": 0.0, "mode_1": 0.0005, "mode_2": mode2_by_place[p],
                                                    "higher": 0.2, "raw": 0.2}} for p in mode2_by_place},
            "effect_max_place_m": max(places, key=lambda p: effect_by_place[f"{p:g}"]),
            "effect_min_place_m": min(places, key=lambda p: effect_by_place[f"{p:g}"]),
            "mode2_max_place_m": max(places, key=lambda p: mode2_by_place[f"{p:g}"]),
            "mode2_min_place_m": min(places, key=lambda p: mode2_by_place[f"{p:g}"]),
            "mode2_shape_correlation": 0.94, "mode2_part_max_mps2": max(mode2_by_place.values()),
            "mode2_part_over_peak": max(mode2_by_place.values()) / 0.918, "higher_share_of_part": 0.995}


MODE2_BAND = {"2": 0.0107, "4": 0.0149, "6": 0.0123, "8": 0.0074, "10": 0.0122, "12": 0.0152, "14": 0.0107}
EFFECT = {"2": 0.0, "4": -0.014, "6": 0.099, "8": 0.045, "10": -0.021, "12": 0.046, "14": 0.008}


def test_the_mode2_runs_explain_f11a_and_f11b_by_the_band_and_the_peak():
    light = _family(fig11_effect_max_place_m=14.0, fig11_effect_max_speed_kmh=40.0,
                    fig11_effect_at_180_by_place_mps2={"2": 0.04, "4": 0.05, "6": 0.09, "8": 0.08, "10": 0.0,
                                                       "12": 0.03, "14": -0.001},
                    mode2=_mode2_study(MODE2_BAND, EFFECT),
                    mode2_paper_f2=_mode2_study(MODE2_BAND, EFFECT, speed=180.0, f2=20.0))
    rows = {r["id"]: r for r in pfind.findings_table({"families": {"light": light}})}
    assert rows["F11a"]["verdict"] == "no" and rows["F11b"]["verdict"] == "no"   # the verdicts stay the grid's
    a = rows["F11a"]["why"]
    assert "own mode-2 speed (188 km/h" in a and "largest with the RSSI at 3/8 (+0.099" in a
    assert "mode-2 band largest at 6/8 and least at 4/8" in a and "as the paper reads it" in a
    assert "1.7 % of the peak" in a and "f2 moved to 20.0 Hz" in a
    b = rows["F11b"]["why"]
    assert "least at 4/8 (0.0074 m/s² against 0.0152 at the antinodes), the node of mode 2" in b
    assert "the effect on the peak is least at 5/8" in b
    # a mode-2 band that does not follow mode 2: not "as the paper reads it", no node
    flat = dict(MODE2_BAND, **{"8": 0.0200})
    light["mode2"] = _mode2_study(flat, EFFECT)
    rows = {r["id"]: r for r in pfind.findings_table({"families": {"light": light}})}
    assert "as the paper reads it" not in rows["F11a"]["why"] and "the node of mode 2" not in rows["F11b"]["why"]


def _f11c(**over) -> dict:
    r = {"f11c_place_corr_part_lowpass_min": 0.99, "f11c_place_corr_part_raw_max": -0.99, "f11c_force_band_Hz": 150.0,
         "f11c_ratio_spread_lowpass": 1.8, "f11c_ratio_spread_raw": 17.8, "f11c_part_share_below_band_min": 0.92,
         "f11c_part_f50_Hz_median": 67.0, "f11c_base_length_m": 0.06,
         "f11c_mean_by_speed": {"40": {"lowpass_N": 38.2e3, "impulse_Ns": 136.0, "raw_N": 144e3},
                                "200": {"lowpass_N": 3.7e3, "impulse_Ns": 42.0, "raw_N": 302e3}},
         "f11c_by_length": {"0.06": {"effect_speed_correlation": -0.88, "effect_peak_speed_kmh": 40.0},
                            "0.3": {"effect_speed_correlation": -0.52, "effect_peak_speed_kmh": 80.0},
                            "1": {"effect_speed_correlation": 0.99, "effect_peak_speed_kmh": 200.0}},
         "fig11_effect_speed_correlation": -0.87, "fig11_effect_mean_by_speed_mps2": {"40": 1.2, "200": 0.028}}
    r.update(over)
    return r


def test_f11c_is_explained_by_the_band_limited_force_and_the_rssi_length():
    row = pfind.judge_f11_speed(_f11c())
    assert row["verdict"] == "no"
    why = row["why"]
    assert why.startswith("the deck follows the train's load change in the band it passes (low-passed at 150 Hz)")
    assert "r >= +0.99" in why and "r <= -0.99" in why and "x1.8" in why and "x17.8" in why
    assert "falls from 38.2 kN at 40 km/h to 3.7 at 200" in why and "from 136 to 42 N s" in why
    assert "the paper's statement holds for 1000 mm, not for the paper's own RSSI" in why
    # the deck following neither: said so; no length growing with speed: said so
    why = pfind.judge_f11_speed(_f11c(f11c_place_corr_part_lowpass_min=0.6, f11c_by_length={
        "0.06": {"effect_speed_correlation": -0.9, "effect_peak_speed_kmh": 40.0}}))["why"]
    assert why.startswith("the deck follows neither") and "it grows with speed for none of them" in why
    assert pfind.judge_f11_speed(_f11c(f11c_place_corr_part_lowpass_min=None))["why"] == "open"


def _definitions(train: float) -> dict:
    names = {"total": 0.08, "train": train, "train_en1990": 0.03, "local": 0.26, "local_train": 0.33,
             "local_train_interior": 0.29, "midspan_train": 0.48}
    return {k: {"what": k.replace("_", " "), "increase": v, "place_m": 14.0, "speed_kmh": 40.0} for k, v in names.items()}


def test_f12a_is_judged_on_the_deck_total_train_induced_and_lists_every_definition():
    row = pfind.judge_f12_increase(_family(f12_definitions=_definitions(0.125)))
    assert row["verdict"] == "yes" and row["we_get"] == "+12 % (train)"
    assert "Within 20 % of +15 %: train." in row["why"]
    assert "local train +33 %" in row["why"] and "midspan train +48 %" in row["why"]
    assert "the connection at midspan +48 % with the RSSI over it" in row["why"]
    assert pfind.judge_f12_increase(_family(f12_definitions=_definitions(0.03)))["verdict"] == "no"


def _ablation(base: float, stiff: float, shear: float, shear_on: bool) -> dict:
    def entry(ratio, on=not shear_on):
        return {"speed_kmh": 120.0, "shear_at_bridge_ends": on, "smooth": {"end_over_midspan": ratio}, "rssi": {}}
    return {"base": entry(base), "stiff_deck": entry(stiff), "shear_at_bridge_ends": entry(shear, shear_on)}


def test_f12b_names_the_cause_the_ablation_removes():
    light = _family(fig12_local_force_position_m=0.2, f12_smooth_end_over_midspan={"40": 1.38, "200": 1.49},
                    f12_ablation=_ablation(1.38, 1.01, 1.70, shear_on=False))
    row = pfind.judge_f12_midspan(light)
    assert row["verdict"] == "no"
    assert "end / midspan 1.38-1.49" in row["why"] and "a deck that does not bend 1.01 (97 % of the ends' excess gone)" in row["why"]
    assert "the deck does not yield" in row["why"]
    assert "shear across the bridge ends off 1.70 (the excess 84 % larger)" in row["why"] and "no neighbour" in row["why"]
    calibrated = dict(light, f12_ablation=_ablation(1.20, 1.12, 1.06, shear_on=True))
    why = pfind.judge_f12_midspan(calibrated)["why"]
    assert "on 1.06 (70 % of the ends' excess gone)" in why and "no neighbour" in why and "does not yield" not in why


def test_f10_is_explained_by_the_band_split_of_the_rssis_own_part():
    light = _family(fig09_rssi_quarter_bands=_bands(1.3, 3.3), fig09_part_higher_share=0.998, fig09_part_f50_Hz=63.0,
                    fig09_part_f95_Hz=124.0,
                    fig09_part_band_max_mps2={"quasi_static": 0.0, "mode_1": 0.0002, "mode_2": 0.011, "higher": 0.226,
                                              "raw": 0.226},
                    fig09_smooth_band_max_mps2={"quasi_static": 0.03, "mode_1": 0.25, "mode_2": 0.0137, "higher": 0.09})
    row = pfind.judge_f10(light)
    assert row["verdict"] == "partly"
    assert row["why"].startswith("99.8 % of the energy of the RSSI's own part of the record (RSSI minus smooth) lies above")
    assert "Its mode 2 is 80 % of the smooth run's (0.0137 m/s²), so mode 2 does not double" in row["why"]
    assert "half its energy is above 63 Hz, 95 % below 124 Hz" in row["why"]
