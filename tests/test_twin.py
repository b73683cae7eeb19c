"""The ROS 2 digital twin: three nodes in three processes over DDS.

Every test runs its nodes with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of
its own (reserved on this host through ros-domain-coordinator: tests/ros_processes.py), stops
only the processes it started, by PID, and asserts numbers against the in-process runner on the
same scenario. Nothing waits a fixed time or asserts a wall-clock duration: the tests wait for
events (a line in a log, a process exit, the expected number of messages) with generous
deadlines, so that they hold on a busy machine.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ttbi_common.scenario import load_scenario_file
from ttbi_contact.runner.in_process import run_simulation
from ttbi_contact.runner.simulation import build_simulation, resolve_scenario
from ttbi_twin.cpu_pinning import DEFAULT_PINNING, cpu_sets
from ttbi_twin.twin import node_command

from ros_processes import DomainIds, child_pid, ros_env, wait_until

pytestmark = [pytest.mark.ros]

_DOMAINS = DomainIds(100, 20)
fresh_domain = _DOMAINS.fresh

RUN_TIMEOUT_S = 900      # a twin run of a test scenario: about 10 s on an idle machine
UP_TIMEOUT_S = 300       # a process up and ready (imports, model, kernels run once)

# What a started process prints when it is up: a node when its services are offered, the
# coordinator when it waits for its peers.
UP_LINES = {"vehicle": "ready:", "track_bridge": "ready:", "coordinator": "waiting for the"}


def scenario_path(name: str) -> Path:
    return resolve_scenario(name).resolve()


def wait_for_line(procs, name: str, text: str, timeout_s: float = UP_TIMEOUT_S) -> str:
    """Wait until the log of process ``name`` holds ``text``; the log then. Fails at once if the
    process ends without printing it."""
    deadline = time.monotonic() + timeout_s
    proc = procs.procs[name]
    while time.monotonic() < deadline:
        log = procs.log(name)
        if text in log:
            return log
        if proc.poll() is not None:
            raise AssertionError(f"{name} exited ({proc.returncode}) without printing {text!r}:\n{log}")
        time.sleep(0.1)
    raise AssertionError(f"{name} did not print {text!r} within {timeout_s:g} s:\n{procs.log(name)}")


def start_twin(procs, scenario: Path, domain: int, out: Path, order=("vehicle", "track_bridge", "coordinator"),
               one_by_one=False, coordinator_params=None, prefix="", env=None, node_env=None, node_params=None):
    """Start the three processes in ``order``; with ``one_by_one`` each only once the one before
    is up (UP_LINES). ``node_env`` and ``node_params`` are the environment and ROS parameters of
    the vehicle and track-bridge nodes (default: ``env``, default ros_env(domain); none)."""
    env = env or ros_env(domain)
    started = {}
    for kind in order:
        params = {"output": out, **(coordinator_params or {})} if kind == "coordinator" else node_params
        own_env = env if kind == "coordinator" else (node_env or env)
        started[kind] = procs.start(prefix + kind, node_command(kind, scenario, params), own_env)
        if one_by_one:
            wait_for_line(procs, prefix + kind, UP_LINES[kind])
    return started


def in_process(name_or_path):
    return run_simulation(build_simulation(load_scenario_file(resolve_scenario(str(name_or_path)))))


def assert_parity(out: Path, reference, rel=1e-9):
    twin = np.load(out / "histories.npz")
    for key in ("wheel_force_N", "bridge_acc_mps2", "bridge_disp_m", "interface_force_N", "body_acc_mps2",
                "sample_t_s", "step_t_s"):
        a, b = twin[key], reference.histories[key]
        assert a.shape == b.shape, key
        scale = max(np.max(np.abs(b)), 1e-30) if b.size else 1.0
        assert np.max(np.abs(a - b)) <= rel * scale, key


# --- 1. parity with the in-process runner -----------------------------------------------------------

def test_twin_matches_in_process_runner_for_the_sprung_mass_benchmark(procs, tmp_path):
    out = tmp_path / "out"
    nodes = start_twin(procs, scenario_path("sprung_mass_biggs"), fresh_domain(), out)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["twin"]
    assert_parity(out, in_process("sprung_mass_biggs"))


def _threads(pid: int) -> list:
    return [int(tid) for tid in os.listdir(f"/proc/{pid}/task")]


def test_the_launcher_pins_each_process_by_default_and_the_numbers_stay_the_same(procs, tmp_path):
    domain = fresh_domain()
    out = tmp_path / "out"
    assert DEFAULT_PINNING == "split"
    twin = procs.start("twin", [sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--output", str(out),
                                "--domain-id", str(domain), "--pace", "0.1", "--no-record",
                                "--peer-timeout", str(UP_TIMEOUT_S)],
                       ros_env(domain))
    expected = {kind: cores or os.sched_getaffinity(0) for kind, cores in cpu_sets("split").items()}
    modules = {"coordinator": "ttbi_twin.coordinator_node", "vehicle": "ttbi_vehicle.vehicle_node",
               "track_bridge": "ttbi_bridge.track_bridge_node"}
    for kind, module in modules.items():        # --pace 0.1: the run takes about 9 s, time to look
        pid = wait_until(lambda: child_pid(twin.pid, module), UP_TIMEOUT_S, f"the {kind} process")
        # its DDS threads, once rclpy has started them: pinned with the process
        threads = wait_until(lambda: _threads(pid) if len(_threads(pid)) > 1 else None, UP_TIMEOUT_S,
                             f"the {kind} process's DDS threads")
        assert all(os.sched_getaffinity(tid) == expected[kind] for tid in threads), kind
    assert twin.wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("twin")
    assert json.loads((out / "summary.json").read_text())["complete"]
    assert_parity(out, in_process("sprung_mass_biggs"))


def test_the_launcher_into_a_folder_with_an_earlier_run_exits_2_unless_overwrite(tmp_path):
    """run_scenario's rule for the twin too (ttbi_common.output_lock.prepare_output_folder): a folder
    that holds an earlier run is refused with exit 2 and kept as it is, before any process starts;
    --overwrite replaces it."""
    out = tmp_path / "out"
    (out / "bag").mkdir(parents=True)
    (out / "summary.json").write_text('{"from": "an earlier run"}\n')
    (out / "bag" / "metadata.yaml").write_text("earlier: bag\n")
    domain = fresh_domain()
    command = [sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--output", str(out),
               "--domain-id", str(domain), "--no-record", "--peer-timeout", str(UP_TIMEOUT_S)]
    p = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, env=ros_env(domain))
    assert p.returncode == 2, p.stdout + p.stderr
    assert f"--output: got '{out.resolve()}'" in p.stderr and "pass --overwrite" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr
    assert (out / "summary.json").read_text() == '{"from": "an earlier run"}\n'
    assert (out / "bag" / "metadata.yaml").read_text() == "earlier: bag\n"
    assert not (tmp_path / "out-logs").exists()                  # nothing was started
    p = subprocess.run(command + ["--overwrite"], capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                       env=ros_env(domain))
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["scenario"] == "sprung_mass_biggs"
    assert not (out / "bag").exists()                            # the earlier run's bag went with it


@pytest.mark.slow
def test_twin_matches_in_process_runner_for_the_default_scenario(procs, tmp_path):
    out = tmp_path / "out"
    nodes = start_twin(procs, scenario_path(None), fresh_domain(), out)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    reference = in_process(scenario_path(None))
    assert_parity(out, reference)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["max_wheel_rail_force_N"] == pytest.approx(reference.summary["max_wheel_rail_force_N"], rel=1e-9)


def test_twin_matches_in_process_runner_for_a_train_longer_than_the_modelled_track(procs, tmp_path):
    """16 cars on the default bridge with the rule's track (ttbi_bridge.track_waves): the
    track-bridge node models the bridge and 28.5 m of track each side, and the coordinator
    carries the cars beyond it on the foundation and through the entry zone
    (ttbi_bridge.track_foundation, rail_interface). 0.4 s at 1 ms steps, smooth rail: the
    leading car reaches the bridge while the rest are on the foundation or entering."""
    sc = load_scenario_file(resolve_scenario("paper_base_140kmh_smooth"))
    sc["vehicle"]["number_of_cars"] = 16
    del sc["track"]["approach_length_m"], sc["track"]["exit_length_m"]
    sc["solver"]["coarse_step_s"] = 1e-3
    sc["run"] = {"duration_s": 0.4}
    path = tmp_path / "long_train.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = tmp_path / "out"
    nodes = start_twin(procs, path, fresh_domain(), out)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    assert "ready: 788 DOFs" in procs.log("track_bridge")    # the node's size: the bridge's and its approaches'
    reference = in_process(path)
    assert reference.summary["complete"] and reference.summary["steps"] == 400
    assert_parity(out, reference)


def test_twin_matches_in_process_runner_bit_for_bit_for_a_braking_train(procs, tmp_path):
    """The default train braking at 2.5 m/s^2 (vehicle.acceleration_mps2) for 0.25 s, the
    first bogie over the RSSI: the nodes share the acceleration through the scenario they start
    with (no step message carries it), and the twin's histories are the in-process run's bit for
    bit, its summary's speeds too."""
    sc = load_scenario_file(resolve_scenario(None))
    sc["vehicle"]["acceleration_mps2"] = -2.5
    sc["run"] = {"duration_s": 0.25}
    path = tmp_path / "braking.yaml"
    path.write_text(yaml.safe_dump(sc))
    out = tmp_path / "out"
    nodes = start_twin(procs, path, fresh_domain(), out)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    reference = in_process(path)
    assert reference.summary["complete"] and reference.summary["fine_steps"] > 0
    twin = np.load(out / "histories.npz")
    for key, value in reference.histories.items():
        assert np.array_equal(twin[key], value), key
    summary = json.loads((out / "summary.json").read_text())
    for key in ("vehicle_speed_mps", "vehicle_acceleration_mps2", "vehicle_speed_end_mps", "max_wheel_rail_force_N"):
        assert summary[key] == reference.summary[key], key
    assert summary["vehicle_acceleration_mps2"] == -2.5


# --- 2. sensor topics at an outside subscriber ---------------------------------------------------------

SUBSCRIBER = r"""
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy
from sensor_msgs.msg import Imu
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from ttbi_interfaces.msg import WheelRailForces
rclpy.init()
node = rclpy.create_node("outside_listener")
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
got = {}
def keep(topic, pick):
    got[topic] = []
    return lambda m: got[topic].append(pick(m))
stamp = lambda h: h.stamp.sec + 1e-9 * h.stamp.nanosec
node.create_subscription(Imu, "/ttbi/bridge/accel/midspan", keep("acc", lambda m: (stamp(m.header), m.linear_acceleration.z, m.header.frame_id, m.orientation_covariance[0])), qos)
node.create_subscription(PointStamped, "/ttbi/bridge/displacement/midspan", keep("disp", lambda m: (stamp(m.header), m.point.z, m.point.x)), qos)
node.create_subscription(Imu, "/ttbi/vehicle/mass/body_accel", keep("body", lambda m: (stamp(m.header), m.linear_acceleration.z)), qos)
node.create_subscription(Clock, "/clock", keep("clock", lambda m: m.clock.sec + 1e-9 * m.clock.nanosec), qos)
node.create_subscription(WheelRailForces, "/ttbi/contact/wheel_rail_force", keep("force", lambda m: (stamp(m.header), m.wheels[0].force_n)), qos)
print("listening", flush=True)
# Until every topic has its expected number of messages (argv[3]), or the deadline (argv[1], s).
expected = json.loads(sys.argv[3])
deadline = time.monotonic() + float(sys.argv[1])
while time.monotonic() < deadline and any(len(got[k]) < n for k, n in expected.items()):
    rclpy.spin_once(node, timeout_sec=0.1)
with open(sys.argv[2], "w") as f:
    json.dump(got, f)
"""


def start_listener(procs, tmp_path, domain: int, ref: dict) -> Path:
    """Start the outside subscriber, expecting every sample and step of the reference run; wait
    until it has subscribed. Returns the file it writes what it received to."""
    listener_file = tmp_path / "listener.py"
    listener_file.write_text(SUBSCRIBER)
    received = tmp_path / "received.json"
    samples = ref["sample_t_s"].size
    # the wheel-rail forces at every sample too (the coordinator's default wheel_forces:=sample)
    expected = {"acc": samples, "disp": samples, "body": samples, "clock": samples, "force": samples}
    procs.start("listener", [sys.executable, str(listener_file), str(RUN_TIMEOUT_S), str(received),
                             json.dumps(expected)], ros_env(domain))
    wait_for_line(procs, "listener", "listening")
    return received


def test_sensor_topics_reach_an_outside_subscriber_stamped_in_simulation_time(procs, tmp_path):
    domain = fresh_domain()
    ref = in_process("sprung_mass_biggs").histories
    received = start_listener(procs, tmp_path, domain, ref)
    out = tmp_path / "out"
    nodes = start_twin(procs, scenario_path("sprung_mass_biggs"), domain, out)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    assert procs.procs["listener"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("listener")
    got = json.loads(received.read_text())
    acc = np.array([a[1] for a in got["acc"]])
    t_acc = np.array([a[0] for a in got["acc"]])
    assert len(acc) == ref["sample_t_s"].size == 901           # every sample, 0 .. 0.9 s
    assert np.allclose(np.diff(t_acc), 1e-3, atol=1e-9)         # 1 kHz in simulation time
    assert np.allclose(t_acc, ref["sample_t_s"], atol=1e-9)
    assert np.allclose(acc, ref["bridge_acc_mps2"][:, 0], rtol=0, atol=1e-12)   # m/s^2
    assert got["acc"][0][2] == "bridge/midspan" and got["acc"][0][3] == -1.0
    disp = np.array([d[1] for d in got["disp"]])
    assert np.allclose(disp, ref["bridge_disp_m"][:, 0], rtol=0, atol=1e-15)     # m
    assert all(d[2] == 12.5 for d in got["disp"])                               # station x, m
    assert np.allclose([b[1] for b in got["body"]], ref["body_acc_mps2"][:, 0], rtol=0, atol=1e-12)
    assert np.allclose(got["clock"], ref["sample_t_s"], atol=1e-9)
    # one force message per sample: the static start at t = 0, then the step that ended at each sample
    forces = np.array([f[1] for f in got["force"]])
    assert forces.size == ref["sample_t_s"].size == ref["wheel_force_N"].shape[0] + 1
    assert np.allclose([f[0] for f in got["force"]], ref["sample_t_s"], atol=1e-9)
    assert np.allclose(ref["step_t_s"], ref["sample_t_s"][1:], atol=1e-12)     # here every step ends at a sample
    assert np.allclose(forces[1:], ref["wheel_force_N"][:, 0], rtol=1e-12)


def test_sensor_noise_is_seeded_and_only_on_the_published_values(procs, tmp_path):
    domain = fresh_domain()
    ref = in_process("sprung_mass_biggs").histories
    received = start_listener(procs, tmp_path, domain, ref)
    out = tmp_path / "out"
    twin = procs.start("twin", [sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--output", str(out),
                                "--domain-id", str(domain), "--accel-noise", "0.01", "--noise-seed", "7",
                                "--peer-timeout", str(UP_TIMEOUT_S)],
                       ros_env(domain))
    assert twin.wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("twin")
    assert procs.procs["listener"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("listener")
    got = json.loads(received.read_text())
    truth = np.load(out / "histories.npz")["bridge_acc_mps2"][:, 0]
    noise = np.array([a[1] for a in got["acc"]]) - truth
    assert noise.size == 901
    assert abs(np.std(noise) / 0.01 - 1.0) < 0.1          # 901 samples: the std is known to about 2.4 %
    assert abs(np.mean(noise)) < 0.1 * 0.01
    # the coordinator keeps the noise-free values: they equal the in-process run
    assert np.allclose(truth, ref["bridge_acc_mps2"][:, 0], rtol=0, atol=1e-12)
    # seeded: exactly the draws of numpy's default_rng(7), one per station (midspan, quarter) and sample
    rng = np.random.default_rng(7)
    expected = np.array([rng.normal(0.0, 0.01, 2)[0] for _ in range(901)])
    assert np.allclose(noise, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_nodes_shut_down_cleanly_on_sigint_and_sigterm(procs, sig):
    env = ros_env(fresh_domain())
    node = procs.start("vehicle", node_command("vehicle", scenario_path("sprung_mass_biggs")), env)
    wait_for_line(procs, "vehicle", UP_LINES["vehicle"])
    node.send_signal(sig)
    assert node.wait(timeout=120) == 0


# --- 3. a node killed mid-run ------------------------------------------------------------------------

@pytest.mark.parametrize("victim,name", [("track_bridge", "track-bridge"), ("vehicle", "vehicle")])
def test_a_node_killed_mid_run_stops_the_coordinator_naming_it(procs, tmp_path, victim, name):
    out = tmp_path / "out"
    nodes = start_twin(procs, scenario_path(None), fresh_domain(), out)
    wait_for_line(procs, "coordinator", "peers ready")
    wait_for_line(procs, "coordinator", "mean iterations")    # a progress line: the STM loop is under way
    assert nodes["coordinator"].poll() is None
    nodes[victim].kill()
    code = nodes["coordinator"].wait(timeout=UP_TIMEOUT_S)
    assert code == 1
    assert f"the {name} node did not answer /ttbi/{victim}/step within 5 s" in procs.log("coordinator")


# --- 4. start order and a missing peer ---------------------------------------------------------------

def test_nodes_started_in_reverse_order_run_the_same(procs, tmp_path):
    out = tmp_path / "out"
    nodes = start_twin(procs, scenario_path("sprung_mass_biggs"), fresh_domain(), out,
                       order=("coordinator", "track_bridge", "vehicle"), one_by_one=True)
    assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log("coordinator")
    assert_parity(out, in_process("sprung_mass_biggs"))


def test_a_peer_that_never_appears_gives_a_clear_timeout_error(procs, tmp_path):
    nodes = start_twin(procs, scenario_path("sprung_mass_biggs"), fresh_domain(), tmp_path / "out",
                       order=("track_bridge", "coordinator"), coordinator_params={"peer_timeout_s": 4.0})
    assert nodes["coordinator"].wait(timeout=UP_TIMEOUT_S) == 2
    assert "the vehicle node did not appear within 4 s" in procs.log("coordinator")


def test_a_node_with_another_scenario_is_refused(procs, tmp_path):
    other = load_scenario_file(scenario_path("sprung_mass_biggs"))
    other["vehicle"]["speed_kmh"] = 90.0
    other_path = tmp_path / "other.yaml"
    other_path.write_text(yaml.safe_dump(other))
    domain = fresh_domain()
    env = ros_env(domain)
    procs.start("vehicle", node_command("vehicle", other_path), env)
    procs.start("track_bridge", node_command("track_bridge", scenario_path("sprung_mass_biggs")), env)
    coordinator = procs.start("coordinator", node_command("coordinator", scenario_path("sprung_mass_biggs"),
                                                          {"peer_timeout_s": UP_TIMEOUT_S}), env)
    assert coordinator.wait(timeout=2 * UP_TIMEOUT_S) == 2
    assert "refused the run" in procs.log("coordinator")
    assert "same scenario file" in procs.log("coordinator")


# --- 5. two twins on two domains ------------------------------------------------------------------------

def test_two_twins_on_two_domain_ids_do_not_interfere(procs, tmp_path):
    fast = load_scenario_file(scenario_path("sprung_mass_biggs"))
    fast["vehicle"]["speed_kmh"] = 120.0
    fast_path = tmp_path / "fast.yaml"
    fast_path.write_text(yaml.safe_dump(fast))
    runs = []
    for scenario in (scenario_path("sprung_mass_biggs"), fast_path):
        out = tmp_path / scenario.stem
        runs.append((start_twin(procs, scenario, fresh_domain(), out, prefix=scenario.stem), out, scenario))
    for nodes, out, scenario in runs:
        assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log(scenario.stem + "coordinator")
        assert_parity(out, in_process(scenario))
