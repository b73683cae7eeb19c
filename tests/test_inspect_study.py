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
