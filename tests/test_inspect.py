"""The RSSI inspection (ttbi_inspect): found and located from the deck accelerometers of twin runs.

The bags are made from real in-process runs of the simulator (the calibrated bridge of the RSSI
bridge paper with one car, tracks cut to what the train needs), with the track-bridge node's
sensor noise added to the accelerations the way the node adds it (twin_runs.add_node_noise:
numpy default_rng(noise_seed), one normal draw per sample and station) at 0.02 m/s^2 RMS, the
middle of the evaluation's range. The runs are made once for the module.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ttbi_io.bag import Rosbag2Writer
from ttbi_io.constants import CLOCK_TOPIC, CLOCK_TYPE
from ttbi_io.sample_messages import clock_message
from ttbi_inspect import detect, twin_runs
from ttbi_inspect import inspect as inspect_cli

from workspace import child_env

NOISE_MPS2 = 0.02
DEFECT = {"position_m": 5.0, "length_m": 0.060, "amplitude_m": -1.0e-3}   # 1.0 mm deep cavity


@pytest.fixture(scope="module")
def passes(tmp_path_factory):
    """Scenario file, and bags of the pass with the defect and of the defect-free pass."""
    root = tmp_path_factory.mktemp("inspect")
    base = twin_runs.variant(twin_runs.base_scenario(), cars=1, speed_kmh=140.0, rssi=[])
    scenario = root / "one_car_140.yaml"
    import yaml
    scenario.write_text(yaml.safe_dump(base))
    out = {"scenario": scenario, "root": root}
    for tag, rssi, seed in (("defect", [DEFECT], 11), ("smooth", [], 12)):
        rec = twin_runs.run_accel(twin_runs.variant(base, rssi=rssi))
        rec.acc_mps2 = twin_runs.add_node_noise(rec.acc_mps2, NOISE_MPS2, seed)
        out[tag] = twin_runs.write_accel_bag(root / tag, rec)
        out[tag + "_record"] = rec
    return out


def _inspect(args):
    """The command as a user runs it, in a process of its own."""
    return subprocess.run([sys.executable, "-m", "ttbi_inspect.inspect", *map(str, args)], env=child_env(),
                          capture_output=True, text=True, timeout=900)


def _inspect_here(args, capsys):
    """The same command's main() in this process (no interpreter start-up): (exit status, stdout, stderr)."""
    capsys.readouterr()
    code = inspect_cli.main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.physics
def test_defect_detected_and_located(passes, tmp_path):
    out_json = tmp_path / "estimate.json"
    assert inspect_cli.main([str(passes["defect"]), "--scenario", str(passes["scenario"]),
                             "--json", str(out_json)]) == 0
    est = json.loads(out_json.read_text())
    assert est["rssi_present"] is True
    assert est["score"] > est["threshold"]
    assert abs(est["first_stage"]["position_m"] - 5.0) < 0.5
    assert abs(est["position_m"] - 5.0) < 0.3
    assert est["kind"] == "cavity"
    assert 0.0 < est["depth_m"] < 3.0e-3          # the depth of a 110 mm template: see docs/inspect.md
    assert est["depth_sigma_m"] > 0 and est["position_sigma_m"] > 0
    assert len(est["stations"]) == 7 and est["sample_rate_Hz"] == pytest.approx(1000.0)


@pytest.mark.physics
def test_defect_free_pass_not_flagged(passes):
    speed, axles = twin_runs.axle_layout(twin_runs.base_scenario(str(passes["scenario"])))
    rec = passes["smooth_record"]
    det = detect.detect(rec.t_s, rec.acc_mps2, speed, axles, 16.0)
    assert not det.present and det.score < detect.THRESHOLD
    res = _inspect([passes["smooth"], "--scenario", passes["scenario"]])
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["rssi_present"] is False


@pytest.mark.physics
def test_first_stage_without_scenario_on_fewer_stations_at_500_Hz(passes, tmp_path, capsys):
    """Three stations (2, 4, 6 m), every second sample (500 Hz), train given on the command line."""
    rec = passes["defect_record"]
    bag = twin_runs.write_accel_bag(tmp_path / "three", rec, stations=["span_2_8", "span_3_8", "span_4_8"],
                                    every=2, with_positions=False)
    speed, axles = twin_runs.axle_layout(twin_runs.base_scenario(str(passes["scenario"])))
    code, out, err = _inspect_here([bag, "--speed-kmh", speed * 3.6, "--axles=" + ",".join(f"{a:.4f}" for a in axles),
                                    "--span-m", 16], capsys)
    assert code == 0, err
    est = json.loads(out)
    assert est["rssi_present"] is True and abs(est["position_m"] - 5.0) < 0.5
    assert est["sample_rate_Hz"] == pytest.approx(500.0) and est["depth_m"] is None


@pytest.mark.physics
def test_bag_without_accelerometers(passes, tmp_path, capsys):
    with Rosbag2Writer(tmp_path / "clock_only") as bag:
        bag.add_topic(CLOCK_TOPIC, CLOCK_TYPE)
        for k in range(10):
            topic, data = clock_message(k * 1e-3)
            bag.write_serialized(topic, data, k * 1_000_000)
    code, _, err = _inspect_here([tmp_path / "clock_only", "--scenario", passes["scenario"]], capsys)
    assert code == 2
    assert err.startswith("error: bag: got") and "/ttbi/bridge/accel/<station>" in err


@pytest.mark.physics
def test_one_station_only(passes, tmp_path, capsys):
    bag = twin_runs.write_accel_bag(tmp_path / "one", passes["defect_record"], stations=["span_2_8"])
    code, _, err = _inspect_here([bag, "--scenario", passes["scenario"]], capsys)
    assert code == 2
    assert "error: bag./ttbi/bridge/accel/*: got ['span_2_8']; at least 2 accelerometer stations" in err


@pytest.mark.physics
def test_sample_rate_too_low(passes, tmp_path):
    """Refused by the command in a process of its own: exit status 2, the message on stderr."""
    bag = twin_runs.write_accel_bag(tmp_path / "slow", passes["defect_record"], every=4)   # 250 Hz
    res = _inspect([bag, "--scenario", passes["scenario"]])
    assert res.returncode == 2
    assert "error: bag.sample_rate_Hz: got 250.0; at least 500 Hz" in res.stderr


@pytest.mark.physics
def test_comb_of_white_noise_is_chi_square():
    """For unit white noise the comb is chi-square with (window samples x stations) degrees of
    freedom: mean dof, variance 2 dof (what the score's scale assumes), within 5 % / 25 %."""
    rng = np.random.default_rng(3)
    fs, n_st = 1000.0, 5
    axles = np.array([-2.0, -4.5, -19.3, -21.8])
    c = np.array([detect.coherent_comb(rng.normal(0.0, 1.0, (1000, n_st)), 0.0, fs, 38.9, axles,
                                       np.array([5.0]))[0] for _ in range(400)])
    dof = int(round(detect.RING_S * fs)) * n_st
    assert np.mean(c) == pytest.approx(dof, rel=0.05)
    assert np.var(c) == pytest.approx(2 * dof, rel=0.25)


@pytest.mark.physics
def test_noise_as_the_node_draws_it():
    acc = np.zeros((3, 4))
    rng = np.random.default_rng(5)
    expected = np.array([rng.normal(0.0, 0.01, 4) for _ in range(3)])
    assert np.array_equal(twin_runs.add_node_noise(acc, 0.01, 5), expected)


def _wait_for_line(procs, name, text, proc, deadline_s=600.0):
    """The first line of a process's log that contains ``text`` (waits on the log, generous deadline)."""
    import time
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        for line in procs.log(name).splitlines():
            if text in line:
                return line
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    raise AssertionError(f"no '{text}' from {name}:\n{procs.log(name)}")


@pytest.mark.ros
def test_live_node_estimates_a_replayed_pass(passes, procs):
    """The node on a replay of the noisy defect pass publishes one estimate after the train."""
    from ros_processes import DomainIds, ros_env
    env = ros_env(DomainIds(first=61, blocks=2).fresh())
    node = procs.start("node", [sys.executable, "-m", "ttbi_inspect.inspect_node", "--ros-args",
                                "-p", f"scenario:={passes['scenario']}", "-p", "refine:=false",
                                "-p", "idle_s:=3.0"], env)
    player = procs.start("player", [sys.executable, "-m", "ttbi_record.player", str(passes["defect"]),
                                    "--topics", "/ttbi/bridge/accel/*", "--clock", "none", "--wait-for-subscribers", "1",
                                    "--wait-timeout", "300"], env)
    assert player.wait(timeout=600) == 0, procs.log("player")
    line = _wait_for_line(procs, "node", "estimate: ", node)
    est = json.loads(line.split("estimate: ", 1)[1])
    assert est["pass"] == 1 and est["rssi_present"] is True
    assert abs(est["position_m"] - 5.0) < 0.5 and len(est["stations"]) == 7
