"""The RSSI inspection (ttbi_inspect): found and located from the deck accelerometers of twin runs.

The bags are made from real in-process runs of the simulator (the calibrated bridge of the RSSI
bridge paper with one car, tracks cut to what the train needs), with the track-bridge node's
sensor noise added to the accelerations the way the node adds it (twin_passes.add_node_noise:
numpy default_rng(noise_seed), one normal draw per sample and station) at 0.02 m/s^2 RMS, the
middle of the evaluation's range. The runs are made once for the module.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from ttbi_io.bag import Rosbag2Writer
from ttbi_io.constants import (CLOCK_TOPIC, CLOCK_TYPE, FUSED_ESTIMATE_TOPIC, FUSED_ESTIMATE_TYPE, RSSI_ESTIMATE_TOPIC,
                               RSSI_ESTIMATE_TYPE)
from ttbi_io.sample_messages import clock_message
from ttbi_inspect import inspect_bags as inspect_cli
from ttbi_inspect.estimator import detect, twin_runs
from ttbi_inspect.estimator.kinematics import layout_kinematics, scenario_kinematics
from ttbi_inspect.model.finder_model import default_model
from ttbi_inspect.offline import twin_passes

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
        out[tag + "_noise_free"] = rec.acc_mps2
        rec.acc_mps2 = twin_passes.add_node_noise(rec.acc_mps2, NOISE_MPS2, seed)
        out[tag] = twin_passes.write_accel_bag(root / tag, rec)
        out[tag + "_record"] = rec
    return out


def noisy_pass(passes, tag: str, seed: int):
    """The fixture's run ``tag`` with the node's noise drawn with ``seed`` (another pass of the
    same train over the same rail: only the sensor noise differs)."""
    return dataclasses.replace(passes[tag + "_record"],
                               acc_mps2=twin_passes.add_node_noise(passes[tag + "_noise_free"], NOISE_MPS2, seed))


def _inspect(args):
    """The command as a user runs it, in a process of its own."""
    return subprocess.run([sys.executable, "-m", "ttbi_inspect.inspect_bags", *map(str, args)], env=child_env(),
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
    assert est["depth_range_m"][0] <= est["depth_m"] <= est["depth_range_m"][1]
    assert est["length_range_m"][0] <= 0.060 <= est["length_range_m"][1]
    assert est["depth_range_m"][0] <= 1.0e-3 <= est["depth_range_m"][1]
    assert est["depth_sigma_m"] > 0 and est["position_sigma_m"] > 0
    assert len(est["stations"]) == 7 and est["sample_rate_Hz"] == pytest.approx(1000.0)


@pytest.mark.physics
def test_defect_free_pass_not_flagged(passes):
    train = scenario_kinematics(twin_runs.base_scenario(str(passes["scenario"])))
    rec = passes["smooth_record"]
    det = detect.detect(rec.t_s, 1000.0, rec.acc_mps2, train, 16.0, default_model())
    assert not det.present and det.score < default_model().threshold
    res = _inspect([passes["smooth"], "--scenario", passes["scenario"]])
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["rssi_present"] is False


@pytest.mark.physics
def test_first_stage_without_scenario_on_fewer_stations_at_500_Hz(passes, tmp_path, capsys):
    """Three stations (2, 4, 6 m), every second sample (500 Hz), train given on the command line."""
    rec = passes["defect_record"]
    bag = twin_passes.write_accel_bag(tmp_path / "three", rec, stations=["span_2_8", "span_3_8", "span_4_8"],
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
    bag = twin_passes.write_accel_bag(tmp_path / "one", passes["defect_record"], stations=["span_2_8"])
    code, _, err = _inspect_here([bag, "--scenario", passes["scenario"]], capsys)
    assert code == 2
    assert "error: bag./ttbi/bridge/accel/*: got ['span_2_8']; at least 2 accelerometer stations" in err


@pytest.mark.physics
def test_sample_rate_too_low(passes, tmp_path):
    """Refused by the command in a process of its own: exit status 2, the message on stderr."""
    bag = twin_passes.write_accel_bag(tmp_path / "slow", passes["defect_record"], every=4)   # 250 Hz
    res = _inspect([bag, "--scenario", passes["scenario"]])
    assert res.returncode == 2
    assert "error: bag.sample_rate_Hz: got 250.0; at least 500 Hz" in res.stderr


@pytest.mark.physics
def test_length_identified_short_and_long_cavity(passes, tmp_path):
    """A 50 mm and a 160 mm cavity, both 1.0 mm deep, at 9.0 m (not the response table's 5.0 m),
    140 km/h, 0.01 m/s^2 noise (a 40 mm x 0.8 mm one, which the wheel follows only 0.44 mm deep,
    scored 4.8 at 0.02 m/s^2, below the threshold): the identified lengths are ordered and each true length lies in its
    stated 95 % range; so does the depth."""
    base = twin_runs.base_scenario(str(passes["scenario"]))
    est = {}
    for length, seed in ((0.050, 21), (0.160, 22)):
        rec = twin_runs.run_accel(twin_runs.variant(base, rssi=[{"position_m": 9.0, "length_m": length,
                                                                  "amplitude_m": -1.0e-3}]))
        rec.acc_mps2 = twin_passes.add_node_noise(rec.acc_mps2, 0.01, seed)
        bag = twin_passes.write_accel_bag(tmp_path / f"l{length}", rec)
        out = tmp_path / f"l{length}.json"
        assert inspect_cli.main([str(bag), "--scenario", str(passes["scenario"]), "--json", str(out)]) == 0
        est[length] = json.loads(out.read_text())
    short, long_ = est[0.050], est[0.160]
    for length, e in est.items():
        assert e["rssi_present"] and e["kind"] == "cavity" and abs(e["position_m"] - 9.0) < 0.1, e
        lo, hi = e["length_range_m"]
        assert lo <= e["length_m"] <= hi and lo <= length <= hi, e
        assert e["depth_range_m"][0] <= 1.0e-3 <= e["depth_range_m"][1], e
    assert short["length_m"] < long_["length_m"]


@pytest.mark.physics
def test_fast_shift_fit_matches_the_full_scan():
    """The second stage's shift fit (whole-sample FFT correlation, then a fine search) finds the
    same shift, scale and residual as the scan of the whole window in 0.1 ms steps, and gives the
    same residual at every whole-sample shift."""
    from ttbi_inspect.estimator import locate
    rng = np.random.default_rng(7)
    t = np.arange(2400) / 1000.0
    pulse = np.exp(-((t - 1.2) / 0.01) ** 2) * np.sin(2 * np.pi * 60 * t)
    d = np.column_stack([pulse * (j + 1) for j in range(5)])
    for true_tau in (0.00734, -0.0213):
        y = 0.7 * locate._shifted(d, 1000.0, true_tau) + rng.normal(0.0, 0.05, d.shape)
        fast, scan = locate.fit_shift_scale(y, d, 1000.0, 0.036), locate.fit_shift_scale_scan(y, d, 1000.0, 0.036)
        i, k = int(np.argmin(fast[2])), int(np.argmin(scan[2]))
        assert fast[0][i] == pytest.approx(scan[0][k], abs=1e-9) and abs(fast[0][i] - true_tau) < 2e-4
        assert fast[1][i] == pytest.approx(scan[1][k], rel=1e-9) and fast[2][i] == pytest.approx(scan[2][k], rel=1e-9)
        whole = np.isclose(fast[0] * 1000.0, np.round(fast[0] * 1000.0))
        on_scan = np.interp(fast[0][whole], scan[0], scan[2])
        assert np.allclose(fast[2][whole], on_scan, rtol=1e-9, atol=1e-9)


@pytest.mark.physics
def test_each_twin_run_of_a_pass_is_made_once():
    """finder.once_per_scenario: the same scenario asked for twice is run once and its record
    handed out again; another scenario is run."""
    from ttbi_inspect.estimator.finder import once_per_scenario
    made = []

    def run(scenario):
        made.append(scenario["vehicle"]["speed_kmh"])
        return object()

    run_once = once_per_scenario(run)
    a = run_once({"vehicle": {"speed_kmh": 100.0}, "track": {"rssi": []}})
    b = run_once({"track": {"rssi": []}, "vehicle": {"speed_kmh": 100.0}})
    c = run_once({"vehicle": {"speed_kmh": 100.1}, "track": {"rssi": []}})
    assert a is b and c is not a and made == [100.0, 100.1]


@pytest.mark.physics
def test_a_longer_twin_run_serves_a_shorter_one_with_its_first_seconds():
    """finder.once_per_scenario: a run asked for 2.0 s after the same run of 2.6 s is the longer
    run's first 2.0 s, not a new run; the twin's own 2.0 s run (its exit track cut 20 m shorter)
    has the same sample times and accelerations within 1e-9 of their peak (measured 3e-10)."""
    from ttbi_inspect.estimator.finder import once_per_scenario
    from ttbi_inspect.offline import cases
    made = []

    def run(scenario):
        made.append(scenario["run"]["duration_s"])
        return twin_runs.run_accel(scenario)

    nominal = cases.nominal_scenario(cases.DEFAULT_DECK, 1)
    longer, shorter = (twin_runs.variant(nominal, speed_kmh=120.0, start_m=-12.0, duration_s=d, sample_rate_Hz=2000.0)
                       for d in (2.6, 2.0))
    assert longer["track"]["exit_length_m"] > shorter["track"]["exit_length_m"]
    run_once = once_per_scenario(run)
    run_once(longer)
    served = run_once(shorter)
    assert made == [2.6]
    own = twin_runs.run_accel(shorter)
    assert np.array_equal(served.t_s, own.t_s)
    peak = float(np.max(np.abs(own.acc_mps2)))
    assert np.max(np.abs(served.acc_mps2 - own.acc_mps2)) < 1e-9 * peak
    assert run_once(longer).t_s.size > served.t_s.size and made == [2.6]


def test_comb_of_white_noise_is_chi_square():
    """For unit white noise the comb is chi-square with (window samples x stations) degrees of
    freedom: mean dof, variance 2 dof (what the score's scale assumes), within 5 % / 25 %."""
    rng = np.random.default_rng(3)
    fs, n_st = 1000.0, 5
    axles = np.array([-2.0, -4.5, -19.3, -21.8])
    ring_s = default_model().ring_s
    strikes = layout_kinematics(38.9, axles).axle_times_s([5.0])
    c = np.array([detect.coherent_comb(rng.normal(0.0, 1.0, (1000, n_st)), 0.0, fs, strikes, ring_s)[0]
                  for _ in range(400)])
    dof = int(round(ring_s * fs)) * n_st
    assert np.mean(c) == pytest.approx(dof, rel=0.05)
    assert np.var(c) == pytest.approx(2 * dof, rel=0.25)


def test_comb_of_strikes_partly_outside_the_record_is_its_definition():
    """C(x) = sum over the window's samples and stations of N (mean over the N axles whose sample
    is inside the record)^2, written out sample by sample, for strikes before the record, after it,
    across either end and never (NaN): equal to 1e-12."""
    rng = np.random.default_rng(11)
    fs, n, n_st, w = 1000.0, 200, 3, 30
    bp = rng.normal(0.0, 1.0, (n, n_st))
    strikes = np.array([[0.010, 0.050, 0.120, 0.150],      # all inside
                        [-0.100, -0.015, 0.080, 0.185],    # one before, one across the start, one across the end
                        [np.nan, 0.060, 0.199, 0.400],     # never, inside, at the last sample, after
                        [-1.0, -0.5, 0.5, 1.0]])           # none inside
    c = detect.coherent_comb(bp, 0.0, fs, strikes, w / fs)
    for x, row in enumerate(strikes):
        expected = 0.0
        for i in range(w):
            samples = [int(round(t * fs)) + i for t in row if np.isfinite(t)]
            inside = [bp[m] for m in samples if 0 <= m < n]
            if inside:
                expected += len(inside) * float(np.sum(np.mean(inside, axis=0) ** 2))
        assert c[x] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert c[3] == 0.0


def test_compiled_comb_equals_the_numpy_sum_over_the_axles():
    """The compiled comb (comb_kernel) against the numpy expression it replaced, on a three-car
    train's 12 axles, 7 stations and 2000 candidate positions, some strikes before or after the
    record and some never: equal to 1e-13 relative (numpy sums pairwise, the kernel in order;
    measured 1.2e-15)."""
    rng = np.random.default_rng(23)
    fs, n, n_st, w = 1000.0, 5000, 7, 30
    bp = rng.normal(0.0, 1.0, (n, n_st))
    strikes = rng.uniform(-0.5, 5.5, (2000, 12))
    strikes[rng.random(strikes.shape) < 0.05] = np.nan
    k = np.clip(np.rint(np.nan_to_num(strikes, nan=-1e9) * fs), -w, n).astype(np.int64) + w
    padded = np.concatenate([np.zeros((w, n_st)), bp, np.zeros((w, n_st))])
    total, count = np.zeros((k.shape[0], w, n_st)), np.zeros((k.shape[0], w))
    for axle in range(k.shape[1]):
        idx = k[:, axle, None] + np.arange(w)[None, :]
        total += padded[idx]
        count += (idx >= w) & (idx < n + w)
    expected = np.sum(total ** 2 / np.maximum(count, 1.0)[..., None], axis=(1, 2))
    np.testing.assert_allclose(detect.coherent_comb(bp, 0.0, fs, strikes, w / fs), expected, rtol=1e-13, atol=0.0)


@pytest.mark.physics
def test_noise_as_the_node_draws_it():
    acc = np.zeros((3, 4))
    rng = np.random.default_rng(5)
    expected = np.array([rng.normal(0.0, 0.01, 4) for _ in range(3)])
    assert np.array_equal(twin_passes.add_node_noise(acc, 0.01, 5), expected)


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


LISTENER = """
import array, json, math, sys
import rclpy
from ttbi_io.msg_definitions import message_class
rclpy.init()
node = rclpy.create_node("inspect_listener")
got = {}
def plain(v):
    if isinstance(v, (array.array, list, tuple)) or hasattr(v, "tolist"):
        return [plain(x) for x in (v.tolist() if hasattr(v, "tolist") else v)]
    return None if isinstance(v, float) and math.isnan(v) else v
def keeper(topic, fields):
    def keep(m):
        row = {f: plain(getattr(m, f)) for f in fields}
        row.update(sec=m.header.stamp.sec, nanosec=m.header.stamp.nanosec, frame_id=m.header.frame_id)
        got.setdefault(topic, []).append(row)
        with open(sys.argv[1], "w") as f:
            json.dump(got, f)
        print("received", topic, len(got[topic]), flush=True)
    return keep
for pair in sys.argv[2:]:                      # TYPE=TOPIC
    type_name, topic = pair.split("=", 1)
    cls = message_class(type_name)
    fields = [f for f in cls.get_fields_and_field_types() if f != "header"]
    node.create_subscription(cls, topic, keeper(topic, fields), 10)
print("listening", flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def _listen(procs, tmp_path, env, *pairs):
    """A listener process subscribed to each (type, topic); returns the JSON file it writes
    ({topic: [message fields, NaN as null]} after every message) once it listens."""
    (tmp_path / "listener.py").write_text(LISTENER)
    received = tmp_path / "received.json"
    procs.start("listener", [sys.executable, str(tmp_path / "listener.py"), str(received),
                             *[f"{t}={topic}" for t, topic in pairs]], env)
    _wait_for_line(procs, "listener", "listening", procs.procs["listener"])
    return received


def _replay(procs, name, bag, env, topics="/ttbi/bridge/accel/*"):
    player = procs.start(name, [sys.executable, "-m", "ttbi_record.player", str(bag), "--topics", topics,
                                "--clock", "none", "--wait-for-subscribers", "1", "--wait-timeout", "300"], env)
    assert player.wait(timeout=600) == 0, procs.log(name)


@pytest.mark.ros
def test_live_node_estimates_a_replayed_pass(passes, procs, tmp_path):
    """The node on a replay of the noisy defect pass publishes one RssiEstimate after the train
    (stamped with the simulation time of the pass's last sample), then one with the refusal's
    reason for a replayed pass of one station only."""
    from ros_processes import DomainIds, ros_env
    env = ros_env(DomainIds(first=61, blocks=2).fresh())
    received = _listen(procs, tmp_path, env, (RSSI_ESTIMATE_TYPE, RSSI_ESTIMATE_TOPIC))
    node = procs.start("node", [sys.executable, "-m", "ttbi_inspect.inspect_node", "--ros-args",
                                "-p", f"scenario:={passes['scenario']}", "-p", "refine:=false",
                                "-p", "idle_s:=3.0"], env)
    before_utc = time.time()
    _replay(procs, "player", passes["defect"], env)
    line = _wait_for_line(procs, "node", "estimate: ", node)
    est = json.loads(line.split("estimate: ", 1)[1])
    assert est["pass"] == 1 and est["rssi_present"] is True
    assert abs(est["position_m"] - 5.0) < 0.5 and len(est["stations"]) == 7
    _wait_for_line(procs, "listener", f"received {RSSI_ESTIMATE_TOPIC} 1", procs.procs["listener"])
    msg = json.loads(received.read_text())[RSSI_ESTIMATE_TOPIC][0]
    last = float(passes["defect_record"].t_s[-1])
    assert (msg["sec"], msg["nanosec"]) == divmod(int(round(last * 1e9)), 1_000_000_000)
    assert msg["frame_id"] == "bridge" and msg["pass_number"] == 1 and msg["error"] == ""
    assert msg["rssi_present"] is True and msg["score"] == pytest.approx(est["score"], abs=5e-4)   # JSON: 3 decimals
    assert msg["position_m"] == pytest.approx(est["position_m"]) and abs(msg["position_m"] - 5.0) < 0.5
    assert msg["position_sigma_m"] > 0 and msg["threshold"] == default_model().threshold
    assert msg["speed_mps"] == pytest.approx(140.0 / 3.6, rel=0.003)      # estimated from the signals
    assert msg["depth_m"] is None and msg["length_m"] is None and msg["kind"] == ""   # first stage only
    assert before_utc < msg["pass_end_utc_s"] < time.time()          # when the node got the pass's last sample
    one = twin_passes.write_accel_bag(tmp_path / "one", passes["defect_record"], stations=["span_2_8"])
    _replay(procs, "player_one", one, env)
    _wait_for_line(procs, "listener", f"received {RSSI_ESTIMATE_TOPIC} 2", procs.procs["listener"])
    msg = json.loads(received.read_text())[RSSI_ESTIMATE_TOPIC][1]
    assert msg["pass_number"] == 2 and "at least 2 accelerometer stations" in msg["error"]
    assert msg["rssi_present"] is False and msg["position_m"] is None and msg["score"] is None


FUSED_SEEDS = (21, 22, 23)
"""Noise seeds of the three passes the live node fuses (other than the fixture's 11 and 12)."""


@pytest.mark.ros
def test_live_node_fuses_its_history_of_replayed_passes(passes, procs, tmp_path):
    """Three replayed passes of the 1.0 mm x 60 mm cavity at 5.0 m (the same run, the node's noise
    drawn with three seeds): after each the node publishes the pass's RssiEstimate and then the
    FusedRssiEstimate of the passes so far; after the third, three passes fused with the
    position within 0.05 m of the truth, each pass's depth at the fused position with its time
    (the pass's own pass_end_utc_s) and speed, and the trend over the three. Ctrl-C then stops
    the node with exit status 0."""
    from ros_processes import DomainIds, ros_env
    env = ros_env(DomainIds(first=61, blocks=2).fresh())
    received = _listen(procs, tmp_path, env, (RSSI_ESTIMATE_TYPE, RSSI_ESTIMATE_TOPIC),
                       (FUSED_ESTIMATE_TYPE, FUSED_ESTIMATE_TOPIC))
    node = procs.start("node", [sys.executable, "-m", "ttbi_inspect.inspect_node", "--ros-args",
                                "-p", f"scenario:={passes['scenario']}", "-p", "idle_s:=2.0"], env)
    before_utc = time.time()
    for k, seed in enumerate(FUSED_SEEDS, start=1):
        bag = twin_passes.write_accel_bag(tmp_path / f"pass_{k}", noisy_pass(passes, "defect", seed))
        _replay(procs, f"player_{k}", bag, env)
    _wait_for_line(procs, "listener", f"received {FUSED_ESTIMATE_TOPIC} 3", procs.procs["listener"])
    after_utc = time.time()
    got = json.loads(received.read_text())
    estimates, fused = got[RSSI_ESTIMATE_TOPIC], got[FUSED_ESTIMATE_TOPIC]
    assert [m["pass_number"] for m in estimates] == [1, 2, 3] and all(m["error"] == "" for m in estimates)
    ends = [m["pass_end_utc_s"] for m in estimates]
    assert before_utc < ends[0] < ends[1] < ends[2] < after_utc
    # one fused message after each pass, over the passes so far
    assert [(m["passes_in_history"], m["passes_fused"], m["pass_numbers"]) for m in fused] == \
        [(1, 1, [1]), (2, 2, [1, 2]), (3, 3, [1, 2, 3])]
    assert [m["trend_passes"] for m in fused] == [0, 0, 3] and fused[1]["trend_rate_m_per_s"] is None
    last = fused[2]
    assert last["error"] == "" and last["frame_id"] == "bridge"
    assert (last["sec"], last["nanosec"]) == divmod(int(round(ends[2] * 1e9)), 1_000_000_000)
    assert last["rssi_present"] is True and last["score"] > last["threshold"] == default_model().threshold
    assert abs(last["position_m"] - 5.0) < 0.05 and 0.0 < last["position_sigma_m"] < 0.05
    assert abs(last["first_stage_position_m"] - 5.0) < 0.3 and last["kind"] == "cavity"
    assert last["depth_min_m"] <= last["depth_m"] <= last["depth_max_m"] and last["depth_sigma_m"] > 0.0
    assert last["length_min_m"] <= last["length_m"] <= last["length_max_m"]
    # the history: each pass's time is its own estimate's, its speed the estimated one, its depth
    # at the fused position within its own 95 % range
    assert last["pass_end_utc_s"] == ends
    assert last["pass_speed_mps"] == pytest.approx([m["speed_mps"] for m in estimates], rel=1e-12)
    assert last["pass_speed_mps"] == pytest.approx([140.0 / 3.6] * 3, rel=0.003)
    for k in range(3):
        assert abs(last["pass_position_m"][k] - 5.0) < 0.1 and last["pass_position_sigma_m"][k] > 0.0
        assert last["pass_depth_min_m"][k] <= last["pass_depth_m"][k] <= last["pass_depth_max_m"][k]
        assert last["pass_depth_sigma_m"][k] > 0.0
    # the trend over the three: one defect that does not change, so no growth at the 1 % level
    # (in process with these seeds, p = 0.016-0.15 for the second pass anywhere between 5 % and
    # 95 % of the way from the first to the third: never below the level)
    assert last["trend_alpha"] == 0.01 and 0.0 <= last["trend_p_value"] <= 1.0
    assert last["trend_rate_sigma_m_per_s"] > 0.0 and last["growing"] is False
    assert last["trend_mean_utc_s"] == pytest.approx(np.mean(ends), abs=1e-6)
    assert last["depth_min_m"] <= last["trend_depth_at_mean_m"] <= last["depth_max_m"]
    logged = json.loads(_wait_for_line(procs, "node", '"passes_fused": 3', node).split("fused: ", 1)[1])
    assert logged["fused_passes"] == ["1", "2", "3"] and logged["twin_runs"] >= 3
    assert logged["position_m"] == pytest.approx(last["position_m"], rel=1e-12)
    # a fourth pass, and Ctrl-C while it is being inspected: the node stops before its next twin
    # run, publishes nothing of that pass after it said so, and exits with status 0
    _replay(procs, "player_4", twin_passes.write_accel_bag(tmp_path / "pass_4", noisy_pass(passes, "defect", 24)), env)
    _wait_for_line(procs, "node", "pass 4 ended at ", node)
    assert procs.stop("node") == 0
    log = procs.log("node")
    assert "Traceback" not in log
    if "stopping: pass 4 not finished" not in log:               # it was done before the signal came
        assert '"passes_fused": 4' in log


@pytest.mark.ros
def test_live_node_refuses_bad_parameters(tmp_path):
    """A history size below 1 and a pass count that is not a number: an error naming the
    parameter, exit status 2, before the node subscribes to anything."""
    from ros_processes import DomainIds, ros_env
    env = ros_env(DomainIds(first=61, blocks=2).fresh())
    for arg, text in (("history_size:=0", "error: history_size: got 0; a whole number of passes, at least 1"),
                      ("fuse_max_passes:=many", "error: Trying to set parameter 'fuse_max_passes' to 'many' of type "
                                                "'STRING', expecting type 'INTEGER'")):
        proc = subprocess.run([sys.executable, "-m", "ttbi_inspect.inspect_node", "--ros-args", "-p", arg], env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and text in proc.stderr, (arg, proc.returncode, proc.stderr)
        assert "subscribed" not in proc.stdout + proc.stderr


def test_history_keeps_history_size_and_fuses_the_most_recent_passes(passes):
    """PassHistory on the first stages of four real passes (two with the cavity, two defect-free):
    the oldest goes beyond history_size = 3, the fusion takes the most recent fuse_max_passes =
    2, its comb is their combs' sum over sqrt(2), and its message carries what was fused; a
    history size or pass count below 1 is refused naming the parameter."""
    from ttbi_common.scenario import ScenarioError
    from ttbi_inspect.estimator.finder import estimate_pass
    from ttbi_inspect.estimator.fusion import PassRecord
    from ttbi_inspect.estimator.measurement import Measurement
    from ttbi_inspect.inspect_node import fused_message
    from ttbi_inspect.pass_history import PassHistory
    base = twin_runs.base_scenario(str(passes["scenario"]))
    model = default_model()
    history = PassHistory(model, history_size=3, fuse_max_passes=2, refine=False)
    estimates = []
    for k, (tag, seed) in enumerate((("defect", 31), ("smooth", 32), ("defect", 33), ("smooth", 34)), start=1):
        rec = noisy_pass(passes, tag, seed)
        meas = Measurement(rec.t_s, rec.acc_mps2, [{"name": n, "position_m": float(x)}
                                                  for n, x in zip(rec.stations, rec.station_x_m)])
        est = estimate_pass(model, meas, scenario_kinematics(base), 16.0)      # first stage, the scenario's train
        estimates.append(est)
        history.add(PassRecord(str(k), 1.0e9 + 60.0 * k, meas, base, est))
    assert len(history) == 3 and [r.label for r in history.records] == ["2", "3", "4"]
    fusion = history.fuse()
    assert fusion.error == "" and fusion.twin_runs == 0 and fusion.trend is None
    assert [r.label for r in fusion.records] == ["3", "4"] and fusion.passes_in_history == 3
    z = (estimates[2].detection.comb + estimates[3].detection.comb) / np.sqrt(2.0)
    assert np.allclose(fusion.fused.comb, z, rtol=1e-12, atol=0.0)
    assert fusion.fused.score == pytest.approx(float(z.max()), rel=1e-12)
    msg = fused_message(fusion)
    assert (msg.passes_in_history, msg.passes_fused, list(msg.pass_numbers)) == (3, 2, [3, 4])
    assert list(msg.pass_end_utc_s) == [1.0e9 + 180.0, 1.0e9 + 240.0]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_000_000_240, 0)
    assert msg.first_stage_position_m == fusion.fused.first_stage_x_m and msg.score == fusion.fused.score
    assert np.isnan(msg.position_m) and np.isnan(msg.depth_m) and msg.kind == "" and msg.trend_passes == 0
    assert np.all(np.isnan(msg.pass_depth_m)) and len(msg.pass_depth_m) == 2 and np.isnan(msg.trend_rate_m_per_s)
    for name, value in (("history_size", 0), ("fuse_max_passes", 0), ("fuse_max_passes", 2.5)):
        with pytest.raises(ScenarioError, match=f"^{name}: got {value}; a whole number of passes, at least 1"):
            PassHistory(model, **{"history_size": 3, "fuse_max_passes": 2, name: value})


def test_estimate_message_of_a_refined_pass():
    """Every field of the message from the typed estimate of a refined pass, the range of lengths
    included; absent values NaN for a pass without an RSSI; a refused pass carries its reason."""
    from ttbi_inspect.estimator.detect import Detection
    from ttbi_inspect.estimator.locate import Refinement
    from ttbi_inspect.estimator.pass_estimate import PassEstimate
    from ttbi_inspect.estimator.size import SizePosterior
    from ttbi_inspect.inspect_node import estimate_message
    grid = np.linspace(0.5, 15.5, 751)
    detection = Detection(12.5, True, 6.0, 5.0, grid, np.zeros_like(grid), 0.02)
    refinement = Refinement(5.01, 0.004, 0.0015, "cavity", 1.6, [1.5, 1.7], [0.1, 0.2], 0.02, 1,
                            np.array([5.0, 5.01]), np.array([2.0, 1.0]))
    size = SizePosterior("cavity", 8e-4, 1e-4, (5e-4, 1.2e-3), 0.07, (0.05, 0.1), np.zeros(3), np.zeros(3),
                         np.zeros((3, 3)), np.zeros((3, 3)))
    train = layout_kinematics(40.0, [-2.0, -4.5, -19.3, -21.8])
    est = PassEstimate([], 1000.0, train, 16.0, True, detection, refinement, size, background_runs=1)
    msg = estimate_message(est, 3, 1.25, end_utc_s=1.8e9 + 0.5)
    assert msg.pass_end_utc_s == 1.8e9 + 0.5
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (1, 250_000_000, "bridge")
    assert (msg.pass_number, msg.error, msg.rssi_present, msg.kind) == (3, "", True, "cavity")
    assert (msg.position_m, msg.position_sigma_m, msg.depth_m, msg.depth_sigma_m) == (5.01, 0.004, 8e-4, 1e-4)
    assert (msg.length_m, msg.length_min_m, msg.length_max_m, msg.speed_mps) == (0.07, 0.05, 0.1, 40.0)
    assert (msg.score, msg.threshold) == (12.5, 6.0)
    assert est.to_json()["second_stage"]["twin_runs"] == 2 and est.to_json()["depth_range_m"] == [5e-4, 1.2e-3]
    free = PassEstimate([], 1000.0, train, 16.0, True, Detection(2.1, False, 6.0, 7.3, grid, np.zeros_like(grid), 0.02))
    none = estimate_message(free, 4, 0.0)
    assert not none.rssi_present and none.score == 2.1 and none.kind == ""
    assert np.isnan(none.position_m) and np.isnan(none.depth_m) and np.isnan(none.length_min_m)
    assert np.isnan(none.pass_end_utc_s)                   # a message not made by the node: no pass time
    refused = estimate_message(None, 5, 0.0, "bag./ttbi/bridge/accel/*: got ['span_2_8']; at least 2 stations")
    assert refused.error.startswith("bag./ttbi/bridge/accel/*") and np.isnan(refused.score) and not refused.rssi_present


@pytest.mark.physics
@pytest.mark.parametrize("deck, kmh, length_m, depth_m, within", [
    ("paper_base_140kmh_rssi_quarter", 76.8, 0.073, 0.133e-3, 1.5),
    ("paper_calibrated_140kmh_rssi_quarter", 68.7, 0.109, 0.105e-3, 0.5),
])
def test_a_shallow_long_cavity_is_not_sized_as_a_deep_short_one(deck, kmh, length_m, depth_m, within):
    """The three-car train over a shallow cavity (two held-out passes whose depth came out 4.4 and
    3.8 times too deep with the 30-90 and 90-225 Hz sub-bands alone, which a deep short cavity
    matches too): the twin's own response to it, measured as the second stage measures a pass (the
    scale on the template's response in each of the bundled model's sub-bands), read on the
    model's response table: the truth in its 95 % range, the depth within 50 % of it on the
    calibrated deck (measured 0.108 mm) and within 150 % on the light one (measured 0.29 mm: its
    table's model error is calibrated at 0.15 against the calibrated deck's 0.10, which leaves more
    of the ridge of equal response to deep short cavities)."""
    from ttbi_inspect.estimator import size
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases, response_table
    nominal = cases.nominal_scenario(deck, 3)
    model, _ = find_model(nominal)
    base = twin_runs.variant(nominal, speed_kmh=kmh, start_m=-2.0)

    def excess(rssi):
        return twin_runs.run_accel(twin_runs.variant(base, rssi=[rssi]))

    smooth = twin_runs.run_accel(base)
    x = 8.0
    defect = excess({"position_m": x, "length_m": length_m, "amplitude_m": -depth_m})
    template = excess({"position_m": x, "length_m": model.template_length_m, "amplitude_m": -model.template_depth_m})
    a = response_table.scales_on_template(model, smooth, template.acc_mps2)(defect.acc_mps2)
    sigma = 0.02 * np.asarray(a)  # a low-noise pass: the table's floor dominates
    post = size.estimate(model, a, sigma, "cavity", kmh)
    print(f"{deck} {kmh} km/h {1e3 * depth_m:.3f} mm x {1e3 * length_m:.0f} mm: scales {np.round(a, 3)}, depth "
          f"{1e3 * post.depth_m:.3f} mm {np.round(np.array(post.depth_range_m) * 1e3, 3)}, length {1e3 * post.length_m:.0f} mm")
    assert len(model.sub_bands_hz) == 3
    assert post.depth_m == pytest.approx(depth_m, rel=within)
    assert post.depth_range_m[0] <= depth_m <= post.depth_range_m[1]


@pytest.mark.physics
@pytest.mark.parametrize("kind, kmh, length_m, depth_m", [
    ("cavity", 100.0, 0.180, 0.20e-3),
    ("cavity", 123.0, 0.184, 0.64e-3),
    ("cavity", 145.0, 0.115, 0.46e-3),
    ("bulge", 150.0, 0.045, 0.33e-3),
])
def test_the_response_table_between_its_nodes_is_the_twins_response(kind, kmh, length_m, depth_m):
    """The bundled model's response table (the calibrated deck, one car) read between its nodes
    (size.predicted_scales: linear in log speed, log length and log depth) against the twin's own
    scales there (response_table.scales_of: the defect at the table's 5.0 m, all seven stations),
    inside grid cells where the highest sub-band's scale falls steeply with the length: within 8 %
    in the two lower sub-bands and 25 % in the third (measured: at most 5.5 % and 20.4 %, the 0.2 mm x
    180 mm cavity at 100 km/h, whose scale there is 0.15; on the grid of 60-90-130-200 km/h and
    80-130-200 mm before, the table read it 42 % low, and 16 % low at 123 km/h)."""
    from ttbi_inspect.estimator import size
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases, response_table
    nominal = cases.nominal_scenario(cases.DEFAULT_DECK, 1)
    model, _ = find_model(nominal)
    twin = np.array(response_table.scales_of(response_table.table_base_of(nominal), model, kmh, kind, [length_m],
                                             [depth_m])[0][0])
    table = size.predicted_scales(model, kind, kmh, np.array([depth_m]), np.array([length_m]))[0, 0]
    error = table / twin - 1.0
    print(f"{kind} {1e3 * depth_m:.2f} mm x {1e3 * length_m:.0f} mm at {kmh} km/h: twin {np.round(twin, 3)}, "
          f"table {np.round(table, 3)}, error {np.round(100 * error, 1)} %")
    assert len(model.sub_bands_hz) == 3
    assert np.all(np.abs(error[:2]) <= 0.08)
    assert abs(error[2]) <= 0.25


@pytest.mark.physics
def test_the_table_brought_to_a_pass_at_the_tables_own_conditions_is_the_table():
    """table_at_pass.band_factors on a pass made as the table's nodes were (the bundled model's
    scenario, its train's own start and a node's speed, all seven stations at 1 kHz, the template
    and a node's defect at the table's reference place): the twin's scales are the table's, so
    every factor is 1 (measured: to 2e-16; within 1e-6 allowed, for another processor's rounding
    of the twin's runs against the stored table's)."""
    from ttbi_inspect.estimator import locate, table_at_pass
    from ttbi_inspect.estimator.measurement import Measurement
    from ttbi_inspect.offline import cases, response_table
    model = default_model()
    kmh, length_m, depth_m = 130.0, 0.080, 0.7e-3
    base = twin_runs.variant(response_table.table_base_of(cases.nominal_scenario(cases.DEFAULT_DECK, 1)), speed_kmh=kmh)
    smooth = twin_runs.run_accel(base)
    meas = Measurement(smooth.t_s, smooth.acc_mps2, [{"name": n, "position_m": float(x)}
                                                     for n, x in zip(smooth.stations, smooth.station_x_m)])
    x = model.reference_x_m
    fitted = locate.Refinement(x, 0.01, 0.001, "cavity", 1.0, [1.0, 1.0, 1.0], [1e-3, 1e-3, 1e-3], 0.02, 1,
                               np.array([x]), np.array([0.0]), template_x_m=x, shift_s=0.0)
    factors = table_at_pass.band_factors(meas, base, scenario_kinematics(base), model, fitted, smooth.acc_mps2,
                                         depth_m, length_m)
    print(f"factors at the table's node {kmh} km/h, {1e3 * length_m:.0f} mm x {1e3 * depth_m:.1f} mm: {factors - 1.0} + 1")
    assert len(factors) == 3
    assert np.all(np.abs(factors - 1.0) <= 1e-6)


@pytest.mark.physics
@pytest.mark.parametrize("position_m, length_m, depth_m, kmh, stations", [
    (4.0, 0.170, 0.6e-3, 155.0, [1, 2, 3, 4, 5, 6, 7]),
    (3.0, 0.150, 0.5e-3, 150.0, [2, 4, 6]),
])
def test_a_cavity_near_a_support_is_sized_on_the_table_brought_to_its_pass(position_m, length_m, depth_m, kmh,
                                                                            stations):
    """A long cavity 3-4 m from a support of the light deck under one car (a real twin pass with a
    rail profile and 0.02 m/s^2 noise, the speed told): read on the response table as it is (made
    at 5.0 m with all seven stations) it came out about twice as deep, the truth outside its range
    (measured 1.22 mm for 0.6 mm, 0.92 mm for 0.5 mm: the highest sub-band's scale is 40-55 %
    above the table's at this place); read on the table brought to the pass by the twin's run of
    the defect found (table_at_pass.py), the truth is inside its 95 % range and the depth within
    20 % of it (measured 0.64 mm and 0.50 mm)."""
    from ttbi_inspect.estimator import size
    from ttbi_inspect.estimator.finder import estimate_pass
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases
    deck = "paper_base_140kmh_rssi_quarter"
    case = {"id": "near-support", "deck": deck, "cars": 1, "speed_kmh": kmh, "start_m": -3.0,
            "profile": {"psd": "fra_class_5", "seed": 11, "wavelength_range_m": [3.0, 50.0]}, "stations": stations,
            "noise_mps2": NOISE_MPS2, "noise_seed": 5, "bridge_off": None, "acceleration_mps2": 0.0, "prior": "exact",
            "rssi": {"position_m": position_m, "length_m": length_m, "amplitude_m": -depth_m}}
    nominal = cases.nominal_scenario(deck, 1)
    model, _ = find_model(nominal)
    est = estimate_pass(model, cases.measure(case, nominal), cases.prior_kinematics(case, nominal), 16.0, nominal)
    ref = est.refinement
    plain = size.estimate(model, ref.band_scales, ref.band_sigmas, ref.kind, est.train.strike_speed_mps(ref.x_m) * 3.6)
    print(f"{1e3 * depth_m:.2f} mm x {1e3 * length_m:.0f} mm at {position_m} m: table {1e3 * plain.depth_m:.3f} mm "
          f"{np.round(np.array(plain.depth_range_m) * 1e3, 3)}, at the pass {1e3 * est.size.depth_m:.3f} mm "
          f"{np.round(np.array(est.size.depth_range_m) * 1e3, 3)}, factors {est.table_factors}")
    assert est.kind == "cavity" and est.position_m == pytest.approx(position_m, abs=0.05)
    assert plain.depth_m > 1.5 * depth_m and not plain.depth_range_m[0] <= depth_m <= plain.depth_range_m[1]
    assert est.size.depth_m == pytest.approx(depth_m, rel=0.20)
    assert est.size.depth_range_m[0] <= depth_m <= est.size.depth_range_m[1]


@pytest.mark.physics
def test_a_cavity_the_wheels_fly_over_gives_nearly_the_same_response_at_twice_the_depth():
    """The limit of sizing a cavity from the deck (size.py, docs/inspect.md "Limits"): the three-car
    train at 167 km/h over a 70 mm cavity on the calibrated deck, 0.75 and 1.5 mm deep, in real twin
    runs on a smooth rail. The wheels lose contact over it (the leading wheel's force falls to 0 N
    within 0.1 m of it) and land on its far flank, so the deck's response, measured as the second stage
    measures a pass (the scale on the template's response in each sub-band of the bundled model), is
    less than 1.25 times larger at twice the depth (measured 1.11); a bulge of the same size, which
    the wheels climb, gives 1.4 times or more (measured 2.1-3.0). The model's table says
    the same, and the posterior of the deep cavity's scales leaves its depth unresolved (a 95 % range
    wider than a factor RESOLVED_RANGE_RATIO), the bulge's resolved and holding the truth."""
    from ttbi_contact.runner.in_process import run_simulation
    from ttbi_contact.runner.simulation import build_simulation
    from ttbi_inspect.estimator import size
    from ttbi_inspect.model.store import find_model
    from ttbi_inspect.offline import cases, response_table
    kmh, x, length = 167.0, 8.0, 0.070
    nominal = cases.nominal_scenario("paper_calibrated_140kmh_rssi_quarter", 3)
    model, _ = find_model(nominal)
    base = twin_runs.variant(nominal, speed_kmh=kmh, start_m=-2.0)

    def run(amplitude_m, rssi_length_m=length):
        sim = build_simulation(twin_runs.variant(base, rssi=[{"position_m": x, "length_m": rssi_length_m,
                                                              "amplitude_m": amplitude_m}]))
        h = run_simulation(sim, None, write_bag=False).histories
        return (np.asarray(h["bridge_acc_mps2"]), np.asarray(h["wheel_force_N"])[:, 0],
                np.asarray(h["wheel_x_m"])[:, 0])

    smooth = twin_runs.run_accel(base)
    on_the_template = response_table.scales_on_template(model, smooth,
                                                        run(-model.template_depth_m, model.template_length_m)[0])
    scales, min_force = {}, {}
    for kind, sign in (("cavity", -1.0), ("bulge", 1.0)):
        for depth_m in (0.75e-3, 1.5e-3):
            acc, force, wheel_x = run(sign * depth_m)
            scales[kind, depth_m] = on_the_template(acc)
            min_force[kind, depth_m] = float(force[np.abs(wheel_x - x) < 0.1].min())
    cavity = scales["cavity", 1.5e-3] / scales["cavity", 0.75e-3]
    bulge = scales["bulge", 1.5e-3] / scales["bulge", 0.75e-3]
    table = [size.predicted_scales(model, kind, kmh, np.array([1.5e-3]), np.array([length]))[0, 0]
             / size.predicted_scales(model, kind, kmh, np.array([0.75e-3]), np.array([length]))[0, 0]
             for kind in ("cavity", "bulge")]
    print(f"twice the depth: cavity x{np.round(cavity, 3)}, bulge x{np.round(bulge, 3)}; table cavity "
          f"x{np.round(table[0], 3)}, bulge x{np.round(table[1], 3)}; least wheel force {min_force}")
    assert len(model.sub_bands_hz) == 3
    assert min_force["cavity", 0.75e-3] == 0.0 and min_force["cavity", 1.5e-3] == 0.0
    assert np.all(cavity > 1.0) and np.all(cavity < 1.25)
    assert np.all(bulge > 1.4)
    assert np.all(table[0] < 1.25) and np.all(table[1] > 1.4)
    deep = size.estimate(model, scales["cavity", 1.5e-3], 0.02 * scales["cavity", 1.5e-3], "cavity", kmh)
    high = size.estimate(model, scales["bulge", 1.5e-3], 0.02 * scales["bulge", 1.5e-3], "bulge", kmh)
    print(f"cavity 1.5 mm: {1e3 * deep.depth_m:.2f} mm {np.round(np.array(deep.depth_range_m) * 1e3, 2)}; "
          f"bulge 1.5 mm: {1e3 * high.depth_m:.2f} mm {np.round(np.array(high.depth_range_m) * 1e3, 2)}")
    assert not deep.depth_resolved and deep.depth_range_m[0] <= 0.75e-3
    assert high.depth_resolved and high.depth_range_m[0] <= 1.5e-3 <= high.depth_range_m[1]


def test_sub_bands_are_read_as_low_high_pairs_and_bad_ones_named():
    from ttbi_common.scenario import ScenarioError
    from ttbi_inspect.offline.build_model import main, parse_sub_bands
    assert parse_sub_bands("30-90,90-225,225-450") == ((30.0, 90.0), (90.0, 225.0), (225.0, 450.0))
    for bad in ("30-90,225", "90-30", "a-b", ""):
        with pytest.raises(ScenarioError, match="--sub-bands"):
            parse_sub_bands(bad)
    assert main(["--resize", "model.json"]) == 2   # without --sub-bands and --output: refused, exit 2
