"""Parametric studies (ttbi_studies): sweep files, Dask execution, resume, failures, the paper report.

Real parts throughout: a Dask scheduler and two workers started here as separate processes on
127.0.0.1, LocalClusters of worker processes, a sweep process killed with SIGKILL. The cases
are a short variant of the paper's base model (one car, 30 m of track before and after the
bridge, 0.45 s simulated), about a second each.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from ttbi_studies import sweep as sweep_cli
from ttbi_studies.execute import run_case
from ttbi_studies.paths import PathError, parse_path, set_path
from ttbi_studies.spec import load_sweep, range_values
from ttbi_studies.store import read_table

from workspace import child_env

REPO_ROOT = Path(__file__).resolve().parents[1]
SHORT = {"vehicle.number_of_cars": 1, "track.approach_length_m": 30.0, "track.exit_length_m": 30.0,
         "run.duration_s": 0.45}


# Dask's own waits (connecting to a scheduler or worker: 30 s by default) made generous, here and
# in the processes the tests start: on a busy machine a LocalCluster's processes can take longer.
DASK_TIMEOUTS = {"distributed.comm.timeouts.connect": "300s", "distributed.comm.timeouts.tcp": "300s"}


def _env() -> dict:
    dask_env = {"DASK_" + key.upper().replace(".", "__").replace("-", "_"): value for key, value in DASK_TIMEOUTS.items()}
    return child_env(PYTHONUNBUFFERED="1", **dask_env)


@pytest.fixture(autouse=True)
def _generous_dask_timeouts():
    import dask
    import distributed  # noqa: F401  (its defaults first: a key set before them hides the others)
    with dask.config.set(DASK_TIMEOUTS):
        yield


def _write_sweep(folder: Path, name: str, **content) -> Path:
    doc = {"name": name, "base": "paper_base_140kmh_rssi_quarter", "set": dict(SHORT), "output": f"{name}-out"}
    doc.update(content)
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _without_wall(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s"}


def _records(out: Path) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))}


# ---------------------------------------------------------------------------------------------
# sweep file: paths and ranges
# ---------------------------------------------------------------------------------------------

def test_paths_and_ranges():
    assert parse_path("irregularities.rssi[0].position_m") == ["irregularities", "rssi", 0, "position_m"]
    base = {"a": {"b": [{"c": 1}]}}
    out = set_path(base, "a.b[0].c", 2)
    assert out["a"]["b"][0]["c"] == 2 and base["a"]["b"][0]["c"] == 1          # base untouched
    assert set_path(base, "x.y", 3)["x"] == {"y": 3}
    with pytest.raises(PathError, match=r"a\.b has 1 item"):
        set_path(base, "a.b[1].c", 2)
    with pytest.raises(PathError, match="malformed"):
        parse_path("a..b")
    # Ranges include stop; a value meant to be 0 is exactly 0 (the smooth point of Figure 14).
    amps = range_values({"start": -0.0008, "stop": 0.0008, "step": 0.0001}, "f")
    assert len(amps) == 17 and amps[8] == 0.0 and str(amps[8]) == "0.0" and amps[3] == -0.0005
    assert range_values({"start": 40, "stop": 200, "step": 10}, "f") == list(range(40, 201, 10))


def test_rssi_at_all_nine_eighth_points_validates():
    """RSSI at 0, 2, ..., 16 m (both bridge ends included) x two speeds: 18 valid, distinct cases."""
    sw = load_sweep({"base": "paper_base_140kmh_rssi_quarter",
                     "parameters": {"vehicle.speed_kmh": [40, 200],
                                    "irregularities.rssi[0].position_m": {"start": 0, "stop": 16, "step": 2}}})
    assert len(sw.cases) == 18
    assert [c.parameters["irregularities.rssi[0].position_m"] for c in sw.cases[:9]] == list(range(0, 17, 2))
    assert len({c.case_id for c in sw.cases}) == 18


# ---------------------------------------------------------------------------------------------
# 1. real scheduler + two workers == one by one in-process
# ---------------------------------------------------------------------------------------------

@pytest.fixture
def dask_cluster(tmp_path):
    """A Dask scheduler and two single-threaded workers, separate processes on 127.0.0.1."""
    scheduler_file = tmp_path / "scheduler.json"
    env = _env()
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(scheduler_file)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 300
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert scheduler_file.is_file(), "the Dask scheduler did not start"
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                 "--host", "127.0.0.1", "--no-dashboard"],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client
        with Client(address, timeout="300s") as client:
            client.wait_for_workers(2, timeout=600)
            workers = set(client.scheduler_info()["workers"])
        yield address, workers
    finally:
        # the workers first, while the scheduler is there to take their goodbye (terminated
        # together, the workers waited for a scheduler that had gone: 120 s per run), then it
        for group in (procs[1:], procs[:1]):
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=120)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


def test_sweep_on_scheduler_with_two_workers_equals_serial_runs(tmp_path, dask_cluster, capsys):
    address, workers = dask_cluster
    path = _write_sweep(tmp_path, "pair", parameters={
        "vehicle.speed_kmh": [120.0, 160.0], "irregularities.rssi[0].position_m": [4.0, 8.0]})
    assert sweep_cli.main([str(path), "--scheduler", address, "--quiet"]) == 0
    out = tmp_path / "pair-out"
    records = _records(out)
    assert len(records) == 4

    sweep = load_sweep(path)
    table = {row["case_id"]: row for row in read_table(out / "results.csv")}
    for case in sweep.cases:
        rec = records[case.case_id]
        assert rec["status"] == "done" and rec["error"] is None
        assert rec["worker"] in workers                      # ran on one of the two worker processes
        assert rec["parameters"] == case.parameters
        assert rec["summary"]["scenario_sha256"] == case.scenario_sha256 == rec["scenario_sha256"]
        reference = run_case(case.scenario)                  # the same case, one by one, in this process
        assert reference["status"] == "done"
        assert _without_wall(rec["summary"]) == _without_wall(reference["summary"])   # bit for bit
        row = table[case.case_id]
        assert row["status"] == "done"
        assert row["max_wheel_rail_force_N"] == reference["summary"]["max_wheel_rail_force_N"]
        assert row["max_bridge_acc_mps2"] == max(reference["summary"]["max_bridge_acc_mps2"].values())
    # The RSSI makes a difference that the sweep sees: the four cases differ.
    forces = {records[c.case_id]["summary"]["max_wheel_rail_force_N"] for c in sweep.cases}
    assert len(forces) == 4 and min(forces) > 1.5 * records[sweep.cases[0].case_id]["summary"]["static_wheel_load_N"]


# ---------------------------------------------------------------------------------------------
# 2. resume after a kill
# ---------------------------------------------------------------------------------------------

def test_killed_sweep_resumes_with_only_unfinished_cases(tmp_path, capsys):
    path = _write_sweep(tmp_path, "resume", parameters={"vehicle.speed_kmh": [100.0, 120.0, 140.0, 160.0, 180.0]})
    out = tmp_path / "resume-out"
    proc = subprocess.Popen([sys.executable, "-m", "ttbi_studies.sweep", str(path), "--workers", "1", "--quiet"],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            if len(list((out / "cases").glob("*.json"))) >= 2:
                break
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)                   # the sweep and its worker processes
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    before = {p.name: p.read_bytes() for p in (out / "cases").glob("*.json")}
    finished = len(before)
    assert 2 <= finished < 5
    for text in before.values():                              # whole, valid records
        assert json.loads(text)["status"] == "done"
    # results.csv is rewritten after each record: a kill between the two leaves the table one
    # case behind the records, never ahead of them (the rerun below brings it up to date)
    statuses = [row["status"] for row in read_table(out / "results.csv")]
    assert finished - 1 <= statuses.count("done") <= finished
    assert statuses.count("done") + statuses.count("pending") == 5

    capsys.readouterr()
    assert sweep_cli.main([str(path), "--workers", "1", "--quiet"]) == 0
    summary_line = capsys.readouterr().out
    assert f"{5 - finished} done, 0 failed, {finished} skipped of 5" in summary_line
    after = {p.name: p.read_bytes() for p in (out / "cases").glob("*.json")}
    assert len(after) == 5
    for name, text in before.items():
        assert after[name] == text                            # finished cases were not run again
    assert [row["status"] for row in read_table(out / "results.csv")] == ["done"] * 5
    # a third run has nothing to do
    capsys.readouterr()
    assert sweep_cli.main([str(path), "--serial", "--quiet"]) == 0
    assert "0 done, 0 failed, 5 skipped of 5" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------
# 3. a failing case fails alone
# ---------------------------------------------------------------------------------------------

def test_failing_case_is_recorded_and_does_not_stop_the_others(tmp_path, capsys):
    path = _write_sweep(tmp_path, "onebad", cases=[
        {"label": "ok_120", "vehicle.speed_kmh": 120.0},
        {"label": "no_convergence", "vehicle.speed_kmh": 140.0, "solver.max_iterations": 1},
        {"label": "ok_160", "vehicle.speed_kmh": 160.0},
    ])
    assert sweep_cli.main([str(path), "--workers", "2", "--quiet"]) == 1      # 1: some case failed
    out = tmp_path / "onebad-out"
    recs = {r["label"]: r for r in _records(out).values()}
    assert recs["ok_120"]["status"] == recs["ok_160"]["status"] == "done"
    bad = recs["no_convergence"]
    assert bad["status"] == "failed" and bad["error_kind"] == "case"
    assert "did not converge in 1 iterations" in bad["error"]
    assert bad["summary"]["complete"] is False
    rows = {r["label"]: r for r in read_table(out / "results.csv")}
    assert rows["no_convergence"]["status"] == "failed" and "did not converge" in rows["no_convergence"]["error"]
    assert rows["ok_160"]["max_wheel_rail_force_N"] == recs["ok_160"]["summary"]["max_wheel_rail_force_N"]
    # A rerun keeps the failure (it is the case's own); --retry-failed runs it again.
    capsys.readouterr()
    assert sweep_cli.main([str(path), "--serial", "--quiet"]) == 1
    assert "0 done, 0 failed, 3 skipped of 3" in capsys.readouterr().out
    assert sweep_cli.main([str(path), "--serial", "--quiet", "--retry-failed"]) == 1
    assert "0 done, 1 failed, 2 skipped of 3" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------
# 4. bad sweep files are refused before anything runs
# ---------------------------------------------------------------------------------------------

BAD_SWEEPS = [
    ("unknown_key", {"parameters": {"vehicle.sped_kmh": [100, 120]}},
     r"parameters\['vehicle\.sped_kmh'\]: .*unknown parameter path.*allowed keys are"),
    ("unknown_section", {"parameters": {"vehical.speed_kmh": [100]}},
     r"parameters\['vehical\.speed_kmh'\]: .*unknown parameter path"),
    ("unknown_index", {"parameters": {"irregularities.rssi[2].position_m": [4.0]}},
     r"parameters\['irregularities\.rssi\[2\]\.position_m'\]: .*unknown parameter path.*has 1 item"),
    ("into_a_number", {"parameters": {"vehicle.speed_kmh.value": [4.0]}},
     r"unknown parameter path.*not a mapping"),
    ("empty_range", {"parameters": {"vehicle.speed_kmh": {"start": 200, "stop": 40, "step": 10}}},
     r"parameters\['vehicle\.speed_kmh'\]: .*empty range"),
    ("zero_step", {"parameters": {"vehicle.speed_kmh": {"start": 40, "stop": 200, "step": 0}}},
     r"parameters\['vehicle\.speed_kmh'\]\.step: got 0; must be > 0"),
    ("empty_list", {"parameters": {"vehicle.speed_kmh": []}}, r"empty list of values"),
    ("negative_speed", {"parameters": {"vehicle.speed_kmh": [100, -5]}},
     r"parameters\['vehicle\.speed_kmh'\]: got -5; refused by the scenario check in case 1 .*must be > 0"),
    ("rssi_off_track", {"parameters": {"irregularities.rssi[0].position_m": [4.0, 60.0]}},
     r"got 60.0; refused by the scenario check.*must lie inside the track"),
    ("rssi_under_a_wheel", {"parameters": {"irregularities.rssi[0].position_m": [4.0, -2.0]}},
     r"got -2.0; refused by the scenario check.*no wheel may stand on an RSSI"),
    ("bad_set_value", {"set": {**SHORT, "solver.tolerance": 1.0}, "parameters": {"vehicle.speed_kmh": [100]}},
     r"set\['solver\.tolerance'\]: got 1.0; refused by the scenario check.*must be <= 0.01"),
    ("bad_case_row", {"cases": [{"vehicle.speed_kmh": 100}, {"vehicle.wheel_radius_m": 0}]},
     r"cases\[1\]\['vehicle\.wheel_radius_m'\]: got 0; refused.*must be > 0"),
    ("no_cases", {"parameters": {}}, r"the sweep has no cases"),
    ("unknown_sweep_key", {"parameter": {"vehicle.speed_kmh": [100]}}, r"parameter: .*unknown key in a sweep file"),
    ("bad_base", {"base": "no_such_scenario", "parameters": {"vehicle.speed_kmh": [100]}},
     r"base: got 'no_such_scenario'; expected a YAML file or one of the bundled scenarios"),
    ("bad_outputs", {"parameters": {"vehicle.speed_kmh": [100]}, "outputs": "everything"},
     r"outputs: got 'everything'; expected one of \['summary', 'histories', 'sampled', 'bag'\]"),
    ("histories_and_sampled", {"parameters": {"vehicle.speed_kmh": [100]}, "outputs": ["histories", "sampled"]},
     r"outputs: got \['histories', 'sampled'\]; 'histories' or 'sampled', not both"),
]


@pytest.mark.parametrize("name,content,message", BAD_SWEEPS, ids=[b[0] for b in BAD_SWEEPS])
def test_bad_sweep_file_is_refused_before_anything_runs(tmp_path, capsys, name, content, message):
    path = _write_sweep(tmp_path, name, **content)
    assert sweep_cli.main([str(path), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not (tmp_path / f"{name}-out").exists()            # nothing ran, nothing was written


def test_sweep_script_refuses_a_bad_file(tmp_path):
    path = _write_sweep(tmp_path, "script_bad", parameters={"vehicle.speed_kmh": {"start": 1, "stop": 0, "step": 1}})
    proc = subprocess.run(["bash", str(REPO_ROOT / "scripts" / "sweep.sh"), str(path)], capture_output=True,
                          text=True, timeout=600, env=_env())
    assert proc.returncode == 2
    assert "parameters['vehicle.speed_kmh']" in proc.stderr and "empty range" in proc.stderr


# ---------------------------------------------------------------------------------------------
# reproduce_paper --quick
# ---------------------------------------------------------------------------------------------

def _csv_rows(path: Path) -> list:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.physics
@pytest.mark.slow
def test_reproduce_paper_quick(tmp_path, capsys):
    """Every figure and report section of the reproduction, on the quick subset of both bridge families."""
    import numpy as np
    from scipy.signal import butter, sosfiltfilt
    from ttbi_contact.assessment.force_filter import max_lowpass_force_N
    from ttbi_studies import reproduce_paper
    from ttbi_studies.paper_findings import FINDINGS, findings_table

    out = tmp_path / "paper"
    assert reproduce_paper.main(["--output", str(out), "--quick", "--workers", "2", "--quiet"]) == 0
    families = reproduce_paper.available_families()
    assert [f.key for f in families] == ["light", "calibrated"]
    names = reproduce_paper.figure_names(families)
    assert len(names) == 4 + 2 * 9
    for fname in names.values():
        png = out / "figures" / fname
        assert png.is_file() and png.stat().st_size > 10_000, fname
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    res = json.loads((out / "results.json").read_text())
    assert res["quick"] is True and not res["missing_cases"]
    assert set(res["figures"]) == set(names)
    for fid, paper, _ in FINDINGS:                        # the findings table: every finding, both bridges
        for fam in ("light", "calibrated"):
            assert f"| {fid} | {paper} | {fam} |" in report

    for fam, prefix in (("light", ""), ("calibrated", "calibrated_")):
        r = res["families"][fam]
        # Figure 9: the force increase is the one of the two cases in the fig09 table
        rows = {row["label"]: row for row in _csv_rows(out / "studies" / f"paper_{prefix}fig09" / "results.csv")}
        f_rssi, f_smooth = (float(rows[k]["max_wheel_rail_force_N"]) for k in ("rssi_quarter", "smooth"))
        increase = f_rssi / f_smooth - 1
        assert r["fig09_force_increase"] == pytest.approx(increase, rel=1e-12)
        assert (f"| {fam} | {100 * increase:+.0f} % ({f_rssi / 1e3:.1f} vs {f_smooth / 1e3:.1f} kN) | "
                f"{'**yes**' if abs(increase / 0.6 - 1) <= 0.2 else ''}") in report
        assert f"| {fam} | (a) | {100 * increase:+.0f} % |" in report
        # Figure 14: smooth, -0.8 mm and +0.8 mm forces from the fig14 table
        rows14 = _csv_rows(out / "studies" / f"paper_{prefix}fig14" / "results.csv")
        by = {row["label"] if row["label"] == "smooth" else float(row["irregularities.rssi[0].amplitude_m"]): row
              for row in rows14}
        forces = [float(by[k]["max_wheel_rail_force_N"]) for k in ("smooth", -0.0008, 0.0008)]
        assert f"| {fam} | {' / '.join(f'{x / 1e3:.0f}' for x in forces)} kN |" in report
        # the frequencies quoted are the loaded ones the runs report
        rec = json.loads((out / "studies" / f"paper_{prefix}fig09" / "cases" /
                          f"{rows['smooth']['case_id']}.json").read_text())
        assert r["frequencies_source"] == "loaded"
        assert r["frequencies_Hz"] == rec["summary"]["loaded_bridge_frequencies_Hz"]
        # the band split's raw peak is the run's own largest midspan acceleration
        bands = r["fig09_smooth_bands"]["span_4_8"]
        assert bands["raw_peak_mps2"] == pytest.approx(rec["summary"]["max_bridge_acc_mps2"]["span_4_8"], rel=1e-12)
        assert bands["en1990_peak_mps2"] <= bands["raw_peak_mps2"] * 1.05

    # variant (d): (a)'s histories through the contact model's own low-pass at 500 Hz
    rssi_rec = json.loads((out / "studies" / "paper_fig09" / "cases" /
                           f"{_csv_rows(out / 'studies' / 'paper_fig09' / 'results.csv')[0]['case_id']}.json").read_text())
    h = np.load(out / "studies" / "paper_fig09" / rssi_rec["files"]["histories"])
    assert res["ablation"]["light"]["d500"]["fig09_force_rssi_N"] == pytest.approx(
        max_lowpass_force_N(h["step_t_s"], h["wheel_force_N"], 500.0), rel=1e-12)
    assert set(res["ablation"]["calibrated"]) == {"a", "b", "c", "d500", "d1000"}
    # Figure 8: the validation cases against the independent modal reference
    for case in ("sprung_mass_biggs", "sprung_mass_sinusoidal"):
        assert res["fig08"][case]["max_disp_diff_rel"] < 0.02
    # Figure 6 (geometry): the deepest point of the R = 0.45 m wheel
    assert 0.5e-3 < res["fig06_depth_m"]["0.45"] < 1.0e-3
    assert res["calibration"]["chosen"] is not None

    # The explanations (ttbi_studies.paper_explanations), on the quick subset
    rows = {(row["id"], row["family"]): row for row in findings_table(res)}
    for fam, prefix in (("light", ""), ("calibrated", "calibrated_")):
        r = res["families"][fam]
        for fid in ("F10", "F11a", "F11b", "F12a", "F12b"):          # each reason comes from a run
            assert rows[(fid, fam)]["why"] != "open", (fid, fam)
        # mode 2: the own study runs at 2.5 m x the loaded f2 its smooth run reports; the other at the paper's 20 Hz
        assert r["mode2"]["speed_kmh"] == pytest.approx(3.6 * 2.5 * r["mode2"]["frequencies_Hz"][1], abs=0.05)
        assert r["mode2_paper_f2"]["frequencies_Hz"][1] == pytest.approx(20.0, abs=0.01)
        assert r["mode2_paper_f2"]["frequencies_Hz"][0] == pytest.approx(r["mode2"]["frequencies_Hz"][0], rel=1e-3)
        assert r["mode2_paper_f2"]["speed_kmh"] == pytest.approx(180.0, abs=0.1)
        # F11c: one grid case's band-limited load change, from the stored arrays with scipy here
        grid = {(float(row["irregularities.rssi[0].position_m"]), float(row["vehicle.speed_kmh"])): row
                for row in _csv_rows(out / "studies" / f"paper_{prefix}grid" / "results.csv")}
        smooth = {float(row["vehicle.speed_kmh"]): row
                  for row in _csv_rows(out / "studies" / f"paper_{prefix}grid_smooth" / "results.csv")}
        g = r["f11c_grid"]
        p, v = g["places_m"][0], g["speeds_kmh"][-1]
        h1 = np.load(out / "studies" / f"paper_{prefix}grid" / "cases" / grid[(p, v)]["case_id"] / "histories.npz")
        h0 = np.load(out / "studies" / f"paper_{prefix}grid_smooth" / "cases" / smooth[v]["case_id"] / "histories.npz")
        assert "wheel_force_N" not in h1.files                        # outputs: sampled
        step = float(h1["train_load_step_s"])
        n = min(h1["train_load_N"].size, h0["train_load_N"].size)
        change = h1["train_load_N"][:n].astype(float) - h0["train_load_N"][:n]
        band = sosfiltfilt(butter(4, r["f11c_force_band_Hz"], fs=1.0 / step, output="sos"), change)
        assert g["lowpass_N"][0][-1] == pytest.approx(np.max(np.abs(band)), rel=1e-9)
        assert g["raw_N"][0][-1] == pytest.approx(float(grid[(p, v)]["max_wheel_rail_force_N"])
                                                  - float(smooth[v]["max_wheel_rail_force_N"]), rel=1e-12)
        assert set(r["f11c_by_length"]) == {"0.06", "0.3"}
        # F12: the deck total's increase is the one the grid table gives; the ablation has its three models
        assert r["f12_definitions"]["train"]["increase"] == pytest.approx(r["fig12_train_increase_max"], rel=1e-12)
        assert set(r["f12_ablation"]) == {"base", "shear_at_bridge_ends", "stiff_deck"}
        assert r["f12_ablation"]["stiff_deck"]["second_moment_m4"] == 300.0
        assert r["f12_ablation"]["shear_at_bridge_ends"]["shear_at_bridge_ends"] == (fam == "calibrated")
    for section in ("## The RSSI's force change and the deck (F11c)", "## Mode 2 at the 2.5 m / T2 resonance (F11a/b)",
                    "## Interface-force definitions and the F12 ablation"):
        assert section in report

    # A rerun finds everything finished: nothing runs, the report is rewritten with the same numbers.
    capsys.readouterr()
    assert reproduce_paper.main(["--output", str(out), "--quick", "--quiet"]) == 0
    ran = sum(len(_csv_rows(p)) for p in (out / "studies").glob("*/results.csv"))
    assert f"0 case(s) run, {ran} skipped, 0 failed" in capsys.readouterr().out
    res2 = json.loads((out / "results.json").read_text())
    assert res2["families"] == res["families"]
