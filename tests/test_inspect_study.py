"""The finder's study (ttbi_inspect.offline.evaluate): its categories and how it runs their passes.

The three categories of a deck and train inspect the same passes told the speed exactly, 1-2 % off
and not at all; the study measures each such pass once (cases.run_same_pass) and must give what
inspecting each case on its own gives (cases.run_case), on a real twin pass.
"""

from __future__ import annotations

import pytest

from ttbi_inspect.model.store import find_model
from ttbi_inspect.offline import cases, evaluate

pytestmark = [pytest.mark.physics]


def test_the_categories_of_a_deck_and_train_share_their_passes():
    cats = evaluate.categories(scale=0.2)
    todo = [c for cat in cats for c in evaluate.category_cases(cat)]
    groups = evaluate.same_pass_groups(todo)
    assert sum(len(g) for g in groups) == len(todo)
    by_size = {}
    for g in groups:
        by_size.setdefault(len(g), []).append(g)
        assert len({cases.same_pass(c) for c in g}) == 1
    # 4 decks-and-trains x (1 pass with an RSSI + 1 without) told three things; the bridge-off and
    # the braking categories' passes inspected once each
    assert sorted(by_size) == [1, 3]
    assert len(by_size[3]) == 4 * 2
    for g in by_size[3]:
        assert sorted(c["prior"] if isinstance(c["prior"], str) else "off" for c in g) == ["exact", "none", "off"]
        assert len({c["category"] for c in g}) == 3


def test_a_pass_measured_once_gives_what_each_case_on_its_own_gives():
    """A defect-free one-car pass (the cheapest the study has) told the speed exactly and 2 % off."""
    cat = evaluate.Category("t", evaluate.CALIBRATED, 1, 0.02, 0, 1, 4242)
    off = evaluate.category_cases(cat)[0]
    exact = dict(off, id=off["id"] + "-exact", prior="exact", category="t exact")
    assert cases.same_pass(off) == cases.same_pass(exact)
    nominal = cases.nominal_scenario(off["deck"], off["cars"])
    model, _ = find_model(nominal)
    together = cases.run_same_pass([off, exact], model, nominal)
    alone = [cases.run_case(c, model, nominal=nominal) for c in (off, exact)]
    for t, a in zip(together, alone):
        assert t["error"] is None and a["error"] is None
        assert t["case"] == a["case"]
        assert t["estimate"] == a["estimate"]
        assert t["kinematics"] == a["kinematics"]
        assert t["wall_s"] > 0.0
    with pytest.raises(ValueError, match="do not measure one pass"):
        cases.run_same_pass([off, dict(off, speed_kmh=off["speed_kmh"] + 1.0)], model, nominal)


def test_the_study_figures_of_the_resolved_depths():
    """study_metrics on four sized defects of known errors (the figures' arithmetic, not the finder):
    true depths 1.0 mm; estimates 1.1 (range 0.9-1.2: resolved, in range), 0.8 (0.7-1.3: resolved,
    in range), 0.6 (0.3-1.4: unresolved, lower end below the truth), 1.5 (1.2-1.5: resolved, out of
    range); a fifth case missed and one defect-free pass."""
    from ttbi_inspect.offline import study_metrics

    def sized(depth_mm, low_mm, high_mm):
        return {"case": {"rssi": {"position_m": 5.0, "amplitude_m": -1.0e-3}},
                "estimate": {"rssi_present": True, "position_m": 5.01, "kind": "cavity", "depth_m": depth_mm * 1e-3,
                             "depth_range_m": [low_mm * 1e-3, high_mm * 1e-3]}}
    results = [sized(1.1, 0.9, 1.2), sized(0.8, 0.7, 1.3), sized(0.6, 0.3, 1.4), sized(1.5, 1.2, 1.5),
               {"case": {"rssi": {"position_m": 5.0, "amplitude_m": -1.0e-3}},
                "estimate": {"rssi_present": False, "depth_m": None}},
               {"case": {"rssi": None}, "estimate": {"rssi_present": False, "depth_m": None}}]
    m = study_metrics.metrics(results)
    assert (m["sized"], m["detected"], m["defect_free_cases"], m["false_alarms"]) == (4, 4, 1, 0)
    assert m["depth_in_range"] == pytest.approx(0.75)
    assert m["depth_resolved_share"] == pytest.approx(0.75)
    assert m["depth_resolved_error_median_pct"] == pytest.approx(20.0)          # of 10, 20, 50 %
    assert m["depth_resolved_error_p90_pct"] == pytest.approx(44.0)             # numpy's linear percentile
    assert m["depth_resolved_in_range"] == pytest.approx(2 / 3)
    assert m["depth_unresolved_above_lower_end"] == pytest.approx(1.0)
    assert m["depth_error_median_pct"] == pytest.approx(30.0)                   # of 10, 20, 40, 50 %
