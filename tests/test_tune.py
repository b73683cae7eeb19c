"""The detection threshold's tuning (ttbi_inspect.offline.tune, build_model.threshold_passes).

Real twin passes through the finder's first stage on a real Dask LocalCluster of one worker
process: one defect-free tuning pass on the exact bridge and one with the true bridge off its
model, the threshold calibrate.threshold_from_scores makes of their scores, and that threshold
written into a copy of the bundled model with nothing else in it changed.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from ttbi_inspect.offline import build_model, calibrate, tune

pytestmark = [pytest.mark.physics]

MODELS = Path(build_model.__file__).resolve().parents[1] / "model"


@pytest.fixture(autouse=True)
def _generous_dask_timeouts():
    import dask
    import distributed  # noqa: F401  (its defaults first)
    with dask.config.set({"distributed.comm.timeouts.connect": "300s", "distributed.comm.timeouts.tcp": "300s"}):
        yield


def test_the_threshold_from_passes_on_the_exact_bridge_and_off_it_written_into_the_model(tmp_path, capsys):
    model_file = tmp_path / "calibrated_deck_one_car.json"
    shutil.copy(MODELS / "calibrated_deck_one_car.json", model_file)
    before = json.loads(model_file.read_text())
    assert tune.main(["--runs", "1", "--workers", "1", "--write", str(model_file)]) == 0
    out = json.loads(capsys.readouterr().out)
    passes = {p["id"]: p for p in out["passes"]}
    assert sorted(passes) == ["tune-f000", "tune-off-f000"]
    assert passes["tune-f000"]["bridge_off"] is None
    off = passes["tune-off-f000"]["bridge_off"]
    assert abs(off["E"] - 1.0) <= 0.06 and abs(off["density"] - 1.0) <= 0.03 and abs(off["damping_ratio"] - 0.02) <= 0.01
    scores = [p["score"] for p in out["passes"] if p["score"] is not None]
    assert scores, out
    top = max(scores)
    assert out["threshold"] == calibrate.threshold_from_scores(scores) == math.ceil((top + 0.9) / 0.5) * 0.5
    after = json.loads(model_file.read_text())
    assert after["threshold"] == out["threshold"]
    assert "with the true bridge off its model" in after["provenance"]["threshold"]
    assert {k: v for k, v in after.items() if k not in ("threshold", "provenance")} == \
        {k: v for k, v in before.items() if k not in ("threshold", "provenance")}


def test_a_model_of_another_train_is_not_written(tmp_path, capsys):
    model_file = tmp_path / "calibrated_deck_three_cars.json"
    shutil.copy(MODELS / "calibrated_deck_three_cars.json", model_file)
    text = model_file.read_text()
    assert tune.main(["--runs", "1", "--workers", "1", "--write", str(model_file)]) == 2
    err = capsys.readouterr().err
    assert "--write" in err and "3 car(s)" in err and "1 car(s)" in err
    assert model_file.read_text() == text
