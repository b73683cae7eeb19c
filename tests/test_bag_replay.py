"""The in-process bag against the twin's (README "Outputs"): the same offered QoS (reliable,
transient-local), log times that start at the wall-clock time of the run (header stamps in
simulation time), metadata.yaml custom_data that names the scenario, the bridge (its hash), the
run's wall-clock start (recorded_utc), its bridge frequencies and stations; its replay reaches a
subscriber with the dashboard's QoS; the player's timing.

Processes run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of the test's own
(ros-domain-coordinator, tests/ros_processes.py), stopped by PID; waits are on printed lines.
"""

import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from ttbi_bridge.track_bridge_scenario import bridge_sha256
from ttbi_common.scenario import load_scenario_file
from ttbi_io import cdr
from ttbi_io.bag import Rosbag2Writer
from ttbi_io.bag_metadata import parse_utc
from ttbi_io.bag_reader import open_bag
from ttbi_io.cdr import decode_point_stamped
from ttbi_record.player import plan_playback

from inprocess_bag import DURATION_S, REPO, SCENARIO, SUBSCRIBER, short_run
from ros_processes import DomainIds, ros_env

_DOMAINS = DomainIds(225, 2)
YEAR_2020_NS = 1_577_836_800 * 10**9


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return short_run(tmp_path_factory.mktemp("inprocess"))


def _info(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_inprocess_bag_offers_transient_local_and_starts_at_the_wall_clock(run):
    info = _info(run / "bag")
    for entry in info["topics_with_message_count"]:
        (qos,) = entry["topic_metadata"]["offered_qos_profiles"]
        assert (qos["reliability"], qos["durability"]) == ("reliable", "transient_local"), entry
    start = info["starting_time"]["nanoseconds_since_epoch"]
    assert start > YEAR_2020_NS
    summary = json.loads((run / "summary.json").read_text())
    # log time = start + simulation time; the header stamps stay in simulation time
    with AnyReader([run / "bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/ttbi/bridge/accel/span_2_8"]
        rows = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in rows])
    logs = np.array([t for t, _ in rows])
    assert stamps[0] == 0 and stamps[-1] == pytest.approx(DURATION_S * 1e9, abs=1e6)
    assert np.all(logs - stamps == logs[0] - stamps[0]) and logs[0] - stamps[0] >= start - 10**9
    assert info["duration"]["nanoseconds"] <= summary["simulated_time_s"] * 1e9 + 1


def test_bag_metadata_names_scenario_frequencies_and_stations(run):
    custom = _info(run / "bag")["custom_data"]
    summary = json.loads((run / "summary.json").read_text())
    assert custom["scenario"] == summary["scenario"] == "paper_base_140kmh_rssi_quarter"
    assert custom["scenario_sha256"] == summary["scenario_sha256"] and len(custom["scenario_sha256"]) == 64
    assert custom["bridge_sha256"] == bridge_sha256(load_scenario_file(SCENARIO)) and len(custom["bridge_sha256"]) == 64
    # recorded_utc: the run's wall-clock start (to the millisecond), the log time of its first sample
    start = _info(run / "bag")["starting_time"]["nanoseconds_since_epoch"]
    assert 0 <= start - round(parse_utc(custom["recorded_utc"]).timestamp() * 1e3) * 10**6 < 10**6
    for key in ("bridge_periods_s", "loaded_bridge_frequencies_Hz"):
        assert yaml.safe_load(custom[key]) == pytest.approx(summary[key], rel=1e-12), key
    stations = yaml.safe_load(custom["station_x_m"])
    # the same positions the displacement messages carry in point.x
    bag = open_bag(run / "bag")
    for name, x in stations.items():
        (m, *_) = bag.messages([f"/ttbi/bridge/displacement/{name}"])
        assert decode_point_stamped(m.data)[1] == pytest.approx(x, abs=1e-12), name
    assert len(stations) >= 2 and stations["span_2_8"] == pytest.approx(16.0 / 4, abs=1e-9)


@pytest.mark.ros
def test_replayed_inprocess_bag_reaches_a_subscriber_with_the_dashboards_qos(run, procs, tmp_path):
    domain = _DOMAINS.fresh()
    topics = {"/ttbi/bridge/accel/span_2_8": "sensor_msgs/msg/Imu",
              "/ttbi/vehicle/car1/body_accel": "sensor_msgs/msg/Imu",
              "/ttbi/bridge/interface_force": "ttbi_interfaces/msg/InterfaceForce",
              "/ttbi/contact/wheel_rail_force": "ttbi_interfaces/msg/WheelRailForces"}
    bag = open_bag(run / "bag")
    assert set(topics) <= set(bag.topics), sorted(bag.topics)
    want = int(DURATION_S * 1000)              # 1 kHz sensors: every sample but the first few
    sub = procs.start("subscriber", [sys.executable, "-c", SUBSCRIBER, str(want),
                                     *(f"{t}={ty}" for t, ty in topics.items())], ros_env(domain))
    _wait_line(procs, "subscriber", r"^ready")
    procs.start("player", [sys.executable, "-m", "ttbi_record.player", str(run / "bag"),
                           "--wait-for-subscribers", "1", "--wait-timeout", "300", "--clock", "none", "--topics", *topics],
                ros_env(domain))
    line = _wait_line(procs, "subscriber", r"^all .*")
    assert sub.wait(timeout=60) == 0
    counts = dict(kv.split("=") for kv in line.group(0).split()[1:])
    assert set(counts) == set(topics) and min(int(n) for n in counts.values()) >= want
    first = dict((m.group(1), int(m.group(2))) for m in re.finditer(r"^got (\S+) (\d+)$", procs.log("subscriber"),
                                                                    re.M))
    assert first["/ttbi/bridge/accel/span_2_8"] == 0                  # header stamps in simulation time


def _wait_line(procs, name, pattern, timeout_s=300.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = re.search(pattern, procs.log(name), re.M)
        if m:
            return m
        if procs.procs[name].poll() is not None and not re.search(pattern, procs.log(name), re.M):
            break
        time.sleep(0.1)
    raise AssertionError(f"{name}: no {pattern!r} in its log:\n{procs.log(name)}")


def test_player_replays_in_simulation_time_by_default_and_in_log_time_on_request(tmp_path):
    """A twin-like bag: stamps 1 ms apart, log times 50 ms apart (the twin slower than real time)."""
    src = tmp_path / "slow_twin"
    with Rosbag2Writer(src) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.add_topic("/ttbi/bridge/accel/midspan", "sensor_msgs/msg/Imu")
        w.add_topic("/ttbi/contact/wheel_rail_force", "ttbi_interfaces/msg/WheelRailForces")
        for k in range(100):
            stamp, log = k * 1_000_000, 1_800_000_000 * 10**9 + k * 50_000_000
            w.write_serialized("/clock", cdr.encode_clock(*divmod(stamp, 10**9)), log)
            w.write_serialized("/ttbi/bridge/accel/midspan", cdr.encode_imu_z(*divmod(stamp, 10**9), "b", 0.1 * k),
                               log + 1000)
    bag = open_bag(src)
    _, events, _ = plan_playback(bag)
    accel = [t for t, topic, _ in events if topic == "/ttbi/bridge/accel/midspan"]
    assert np.allclose(np.diff(accel), 1_000_000) and events[-1][0] == 99_000_000
    _, events, _ = plan_playback(bag, timing="log")
    accel = [t for t, topic, _ in events if topic == "/ttbi/bridge/accel/midspan"]
    assert np.allclose(np.diff(accel), 50_000_000)
    _, events, _ = plan_playback(bag, start_offset_s=0.05)
    assert events[0][0] == 0 and len([e for e in events if e[1] == "/clock"]) == 50


@pytest.mark.ros
def test_twin_bag_metadata_names_scenario_frequencies_and_stations(tmp_path):
    """The twin's bag (recorded over DDS) gets the same custom_data once its recorder stopped."""
    out = tmp_path / "twin"
    env = ros_env(_DOMAINS.fresh())
    p = subprocess.run([sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--output", str(out),
                        "--domain-id", env["ROS_DOMAIN_ID"], "--peer-timeout", "300"], env=env,
                       capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stdout + p.stderr
    custom = _info(out / "bag")["custom_data"]
    summary = json.loads((out / "summary.json").read_text())
    assert (custom["scenario"], custom["scenario_sha256"]) == (summary["scenario"], summary["scenario_sha256"])
    assert custom["bridge_sha256"] == bridge_sha256(load_scenario_file(
        REPO / "ros2_ws/src/ttbi_contact/ttbi_contact/scenarios/sprung_mass_biggs.yaml"))
    # recorded_utc: when the launcher started the run, before the recorder's first message
    recorded_ns = round(parse_utc(custom["recorded_utc"]).timestamp() * 1e3) * 10**6
    assert 0 <= _info(out / "bag")["starting_time"]["nanoseconds_since_epoch"] - recorded_ns < 1800 * 10**9
    for key in ("bridge_periods_s", "loaded_bridge_frequencies_Hz"):
        assert yaml.safe_load(custom[key]) == pytest.approx(summary[key], rel=1e-12), key
    assert yaml.safe_load(custom["station_x_m"]) == {"midspan": 12.5, "quarter": 6.25}
    with AnyReader([out / "bag"]) as reader:            # the bag still opens as a whole, every sample in it
        # /clock, 2 + 2 stations, body and the wheel-rail forces, all at every sample (the twin's default)
        assert reader.message_count == 7 * summary["samples"]


def test_twin_foxglove_port_is_an_option_that_needs_the_dashboard():
    p = subprocess.run([sys.executable, "-m", "ttbi_twin.twin", "sprung_mass_biggs", "--foxglove-port", "8766"],
                       env=ros_env(1), capture_output=True, text=True, timeout=600)
    assert p.returncode == 2 and "error: --foxglove-port: got 8766; needs --dashboard PORT" in p.stderr, p.stderr
