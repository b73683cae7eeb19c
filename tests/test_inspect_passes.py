"""Many passes of one bridge (ttbi_inspect.inspect_bags with several bags): each pass a row, the
passes fused, the depth's trend, the report folder, and the refusals.

The bags are made from real in-process runs of the simulator (the calibrated bridge of the RSSI
bridge paper with the one-car train, tracks cut to the train, as tests/test_inspect.py), with the
track-bridge node's sensor noise added the way the node adds it (0.02 m/s^2 RMS), each with the
day of its pass in metadata.yaml (recorded_utc) and the bridge's hash (bridge_sha256), as the
runner's and the twin's bags have them. The passes' speeds stay within the kinematics' search
about the scenario's 140 km/h (+-6 %: a pass at 125 km/h was fitted at the search's edge, 134 km/h,
and not detected). The runs are made once for the module.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from ttbi_bridge.track_bridge_scenario import bridge_sha256
from ttbi_inspect import inspect_bags as inspect_cli
from ttbi_inspect.estimator import twin_runs
from ttbi_inspect.model import store
from ttbi_inspect.model.finder_model import default_model, scenario_key
from ttbi_inspect.offline import twin_passes

from workspace import child_env

NOISE_MPS2 = 0.02
DEFECT_X_M = 7.3                # not the response table's 5.0 m
DEFECT_LENGTH_M = 0.060
PASSES = (                      # (bag, day of December 2026, speed km/h, cavity depth m, noise seed)
    ("mon", 1, 138.0, 0.80e-3, 31),
    ("tue", 2, 145.0, 0.87e-3, 32),
    ("wed", 3, 135.0, 0.93e-3, 33),
    ("thu", 4, 141.0, 1.00e-3, 34),
)


def _utc(day: int, hour: int = 8) -> str:
    return f"2026-12-{day:02d}T{hour:02d}:00:00Z"


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """The scenario file; a folder of four passes of a growing 60 mm cavity at 7.3 m (one a day);
    a bag of sensor noise alone; a bag that ends while the train is on the span; a pass over the
    light deck (another bridge)."""
    root = tmp_path_factory.mktemp("passes")
    base = twin_runs.variant(twin_runs.base_scenario(), cars=1, speed_kmh=140.0, rssi=[])
    scenario = root / "one_car_140.yaml"
    scenario.write_text(yaml.safe_dump(base))
    bridge = {"bridge_sha256": bridge_sha256(base)}
    folder = root / "week"
    records = {}
    for name, day, speed, depth, seed in PASSES:
        rec = twin_runs.run_accel(twin_runs.variant(base, speed_kmh=speed, rssi=[
            {"position_m": DEFECT_X_M, "length_m": DEFECT_LENGTH_M, "amplitude_m": -depth}]))
        rec.acc_mps2 = twin_passes.add_node_noise(rec.acc_mps2, NOISE_MPS2, seed)
        twin_passes.write_accel_bag(folder / name, rec, recorded_utc=_utc(day), custom_data=bridge)
        records[name] = rec
    first = records["mon"]
    noise = twin_runs.AccelRecord(first.t_s, twin_passes.add_node_noise(np.zeros_like(first.acc_mps2), NOISE_MPS2, 41),
                                  first.stations, first.station_x_m)
    noise_bag = twin_passes.write_accel_bag(root / "noise_only", noise, recorded_utc=_utc(2, 12), custom_data=bridge)
    half = first.t_s.size // 2                 # the train's last axle is still on the span here
    short = twin_runs.AccelRecord(first.t_s[:half], first.acc_mps2[:half], first.stations, first.station_x_m)
    short_bag = twin_passes.write_accel_bag(root / "cut_short", short)         # no recorded_utc: its starting time
    light = twin_runs.variant(twin_runs.base_scenario("paper_base_140kmh_rssi_quarter"), cars=1, speed_kmh=140.0,
                              rssi=[])
    rec = twin_runs.run_accel(light)
    rec.acc_mps2 = twin_passes.add_node_noise(rec.acc_mps2, NOISE_MPS2, 42)
    light_bag = twin_passes.write_accel_bag(root / "light_deck", rec, recorded_utc=_utc(3),
                                            custom_data={"bridge_sha256": bridge_sha256(light)})
    return {"root": root, "scenario": scenario, "base": base, "folder": folder, "noise": noise_bag,
            "short": short_bag, "light": light_bag, "records": records}


def _main(args, capsys):
    """The command's main() in this process: (exit status, stdout, stderr)."""
    capsys.readouterr()
    code = inspect_cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def week(bags, tmp_path_factory):
    """The command on the folder of four passes and the two bags it refuses, with --json and --report."""
    out = tmp_path_factory.mktemp("week_out")
    args = [bags["folder"], bags["noise"], bags["short"], "--scenario", bags["scenario"],
            "--json", out / "passes.json", "--report", out / "report"]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = inspect_cli.main([str(a) for a in args])
    return {"code": code, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(), "out": out, "args": args,
            "json": json.loads((out / "passes.json").read_text()) if code == 0 else None}


@pytest.mark.physics
def test_many_passes_rows_fused_and_trend(week):
    """Four passes of a 0.80-1.00 mm x 60 mm cavity at 7.3 m, 135-145 km/h, one a day: each
    inspected (a row with its time, estimated speed, scores, position, kind, depth and length); the
    noise-only bag and the bag cut short are rows with their reasons; the fused position lies within
    0.05 m of the truth (measured 0.013 m; the passes' own 0.002-0.029 m, their trains' start
    estimated from the signals), a cavity, its depth range holding the passes' true depths; the
    trend is fitted to the four passes over their three days, its rate within 3 sigma of the true
    0.067 mm/day (measured 0.012 +- 0.076 mm/day: a wheel follows a 60 mm cavity only about 1 mm
    deep, and each pass's depth range spans 0.1-1.45 mm: marked unresolved)."""
    assert week["code"] == 0, week["stderr"]
    data = week["json"]
    assert set(data) >= {"passes", "fused", "trend"}
    rows = {p["pass"]: p for p in data["passes"]}
    assert list(rows) == ["cut_short", "mon", "tue", "noise_only", "wed", "thu"]          # in time order
    for name, day, speed, _depth, _seed in PASSES:
        row = rows[name]
        assert row["refused"] is None and row["time_utc"] == _utc(day) and row["time_source"] == "recorded_utc"
        assert row["rssi_present"] is True and row["kind"] == "cavity", row
        assert abs(row["position_m"] - DEFECT_X_M) < 0.1, row
        assert row["train"]["estimated"] is True and row["speed_kmh"] == pytest.approx(speed, rel=0.01)
        assert row["score"] > row["threshold"] and row["train"]["score"] > 6.0
        assert row["depth_range_m"][0] <= row["depth_m"] <= row["depth_range_m"][1]
        assert row["depth_resolved"] is False       # a 60 mm cavity the wheels fly over: its range is wide
    assert "the twin recognises" in rows["noise_only"]["refused"] and rows["noise_only"]["refused"].startswith("bag: got")
    assert "whole pass" in rows["cut_short"]["refused"]
    assert rows["cut_short"]["time_utc"] == "1970-01-01T00:00:00Z" and rows["cut_short"]["time_source"] == "starting_time"
    assert "score" not in rows["noise_only"] and "score" not in rows["cut_short"]
    fused = data["fused"]
    assert fused["passes_fused"] == 4 and fused["rssi_present"] is True and fused["kind"] == "cavity"
    assert abs(fused["position_m"] - DEFECT_X_M) < 0.05, fused
    assert fused["score"] > max(rows[n]["score"] for n, *_ in PASSES)        # the evidence adds up
    lo, hi = fused["depth_range_m"]
    assert lo <= 0.80e-3 and 1.00e-3 <= hi and lo <= fused["depth_m"] <= hi
    at = fused["per_pass_at_fused_position"]
    assert [p["pass"] for p in at] == [n for n, *_ in PASSES]
    assert all(abs(p["position_m"] - DEFECT_X_M) < 0.1 and p["kind"] == "cavity" for p in at)
    assert [p["time_utc"] for p in at] == [_utc(day) for _, day, *_ in PASSES]
    trend = data["trend"]
    assert trend["passes"] == 4 and trend["kind"] == "cavity"
    assert (trend["first_utc"], trend["last_utc"]) == (_utc(1), _utc(4))
    assert trend["t_last_s"] - trend["t_first_s"] == pytest.approx(3 * 86400.0)
    true_rate = (PASSES[-1][3] - PASSES[0][3]) / 3.0                             # m/day
    assert 0 < trend["rate_sigma_m_per_day"] < 0.2e-3
    assert abs(trend["rate_m_per_day"] - true_rate) < 3 * trend["rate_sigma_m_per_day"], trend
    assert 0.0 <= trend["p_value_growth"] <= 1.0 and trend["growing"] == (
        trend["rate_m_per_day"] > 0 and trend["p_value_growth"] < trend["alpha"])
    out = week["stdout"]
    for name, *_ in PASSES:
        assert name in out
    assert "noise_only" in out and "refused: bag: got" in out and "4 of 6 passes inspected" in out
    assert f"cavity at x = {fused['position_m']:.3f} m" in out and "mm/day" in out


@pytest.mark.physics
def test_many_passes_report_files(week):
    """report.md (the tables and the verdict in words), passes.csv (the same numbers as the JSON)
    and trend.png; a second run into the same folder is refused unless --overwrite."""
    assert week["code"] == 0, week["stderr"]
    folder, data = week["out"] / "report", week["json"]
    report = (folder / "report.md").read_text()
    fused = data["fused"]
    assert f"a cavity at x = {fused['position_m']:.3f} m" in report
    assert f"{1000 * fused['depth_m']:.2f} mm deep" in report
    assert "mm/day" in report and ("growing" in report or "not shown to grow" in report)
    assert "| thu | 2026-12-04T08:00:00Z |" in report and "refused: bag: got" in report
    assert report.count(" unresolved |") >= 4 and "marked unresolved" in report
    with open(folder / "passes.csv", newline="") as f:
        rows = {r["pass"]: r for r in csv.DictReader(f)}
    assert len(rows) == 6
    by_name = {p["pass"]: p for p in data["passes"]}
    for name, *_ in PASSES:
        assert float(rows[name]["position_m"]) == pytest.approx(by_name[name]["position_m"], abs=1e-4)
        assert float(rows[name]["depth_mm"]) == pytest.approx(1000 * by_name[name]["depth_m"], abs=1e-4)
        assert rows[name]["kind"] == "cavity" and rows[name]["refused"] == ""
        assert rows[name]["depth_resolved"] == str(by_name[name]["depth_resolved"]).lower()
    assert rows["noise_only"]["refused"] == by_name["noise_only"]["refused"] and rows["noise_only"]["position_m"] == ""
    png = (folder / "trend.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    res = subprocess.run([sys.executable, "-m", "ttbi_inspect.inspect_bags", *map(str, week["args"])],
                         env=child_env(), capture_output=True, text=True, timeout=600)
    assert res.returncode == 2
    assert "error: --report: got" in res.stderr and "holds an earlier run" in res.stderr
    assert (folder / "report.md").read_text() == report                 # untouched


@pytest.mark.physics
def test_bags_of_different_bridges_refused(bags, tmp_path, capsys):
    """A pass over the light deck among the calibrated deck's: exit 2 (a process of its own), both
    bags named, by their bridge_sha256; without the hashes, by a station of one name at another
    place; a bag whose span is not the scenario's."""
    mon = bags["folder"] / "mon"
    res = subprocess.run([sys.executable, "-m", "ttbi_inspect.inspect_bags", str(mon), str(bags["light"]),
                          "--scenario", str(bags["scenario"])], env=child_env(), capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith(f"error: bags: got '{mon} and {bags['light']}'; bags of one bridge in one call "
                                 "(these two differ: bridge_sha256 ")
    rec = bags["records"]["tue"]
    moved = twin_runs.AccelRecord(rec.t_s, rec.acc_mps2, rec.stations, rec.station_x_m + np.where(
        np.array(rec.stations) == "span_4_8", 0.5, 0.0))
    a = twin_passes.write_accel_bag(tmp_path / "a", bags["records"]["mon"])
    b = twin_passes.write_accel_bag(tmp_path / "b", moved)
    code, out, err = _main([a, b, "--scenario", bags["scenario"]], capsys)
    assert code == 2 and out == ""
    assert f"error: bags: got '{a} and {b}'; bags of one bridge in one call (these two differ: station span_4_8 " \
           "at x = 8.0000 and 8.5000 m)" in err
    longer = twin_passes.write_accel_bag(tmp_path / "c", rec, custom_data={"bridge_length_m": 20.0})
    code, out, err = _main([a, longer, "--scenario", bags["scenario"]], capsys)
    assert code == 2 and out == ""
    assert f"error: {longer} metadata.yaml bridge_length_m: got 20.0; the scenario's bridge.length_m = 16 m" in err


@pytest.mark.physics
def test_all_passes_refused(bags, tmp_path, capsys):
    """Only the noise-only bag and the one cut short: both rows printed with their reasons, exit 2,
    no JSON written."""
    out = tmp_path / "none.json"
    code, stdout, err = _main([bags["noise"], bags["short"], "--scenario", bags["scenario"], "--json", out], capsys)
    assert code == 2
    assert "noise_only" in stdout and "cut_short" in stdout and stdout.count("refused: ") == 2
    assert "0 of 2 passes inspected" in stdout
    assert "error: bags: got '2 bags, none inspected'; at least one pass" in err
    assert not out.exists()


@pytest.mark.physics
def test_model_found_in_the_cache(bags, tmp_path, monkeypatch, capsys):
    """A scenario whose key is not the bundled model's (its solver allows more iterations): refused
    with exit 2 and the bundled model's message while the cache is empty; found once a model with
    its key is in the cache ($TTBI_FINDER_MODELS: the bundled model's values saved under that key)."""
    monkeypatch.setenv(store.CACHE_ENV, str(tmp_path / "cache"))
    other = dict(bags["base"], solver=dict(bags["base"]["solver"], max_iterations=60))
    path = tmp_path / "more_iterations.yaml"
    path.write_text(yaml.safe_dump(other))
    bag = bags["folder"] / "thu"
    code, _, err = _main([bag, "--scenario", path, "--no-refine"], capsys)
    assert code == 2
    assert "error: --scenario: got" in err and "this one's solver differ" in err and "--build-model" in err
    saved = store.save_in_cache(dataclasses.replace(default_model(), scenario_key=scenario_key(other)))
    assert saved.parent == tmp_path / "cache"
    code, out, err = _main([bag, "--scenario", path, "--no-refine"], capsys)
    assert code == 0, err
    assert f"finder model for {other['name']}" in err and str(saved) in err
    est = json.loads(out)
    assert est["rssi_present"] is True and abs(est["first_stage"]["position_m"] - DEFECT_X_M) < 0.7
