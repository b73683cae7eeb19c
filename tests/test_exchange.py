"""The twin's lockstep exchange recorded (scripts/run_twin.sh --record-exchange) and read back.

One real twin run (the launcher: three node processes, the recorder, a real MCAP bag) on the
default scenario cut to 0.25 s, shared by the tests of this module:

- rosbags, its typestore built from the .srv files alone, and rclpy's deserialize_message decode
  every recorded request and reply into the same named fields; the bytes are what the
  coordinator sent and received (its summary's SHA-256 digests of them), and the fields hold the
  run's numbers: the committed wheel forces and the sensor readings equal the in-process
  runner's histories bit for bit;
- ttbi_record.exchange reads the exchange back as typed messages, and
  ttbi_record.exchange_replay finds every event equal to the in-process run, and names the
  step and the field of a number changed on purpose;
- --record-exchange without the lockstep topics (executor transport, no bag) is refused.
"""

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ttbi_common.scenario import load_scenario_file
from ttbi_interfaces.srv import TrackBridgeStep, VehicleStep
from ttbi_record import exchange_replay
from ttbi_record.exchange import read_exchange

from ros_processes import DomainIds, ros_env
from test_twin import RUN_TIMEOUT_S, in_process, scenario_path
from workspace import REPO_ROOT

pytestmark = [pytest.mark.ros]

_DOMAINS = DomainIds(64, 2)
_SRV = {"vehicle": ("VehicleStep", VehicleStep), "track_bridge": ("TrackBridgeStep", TrackBridgeStep)}
_PING = 4


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(output folder, scenario path) of a twin run with its exchange recorded."""
    folder = tmp_path_factory.mktemp("exchange")
    scenario = load_scenario_file(scenario_path("paper_base_140kmh_rssi_quarter"))
    scenario["run"] = {**scenario.get("run", {}), "duration_s": 0.25}
    path = folder / "short_base.yaml"
    path.write_text(yaml.safe_dump(scenario))
    out = folder / "run"
    done = subprocess.run([sys.executable, "-m", "ttbi_twin.twin", str(path), "--output", str(out),
                           "--record-exchange", "--domain-id", str(_DOMAINS.fresh())],
                          env=ros_env(_DOMAINS.fresh()), capture_output=True, text=True,
                          timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stdout + done.stderr
    return out, path


def _typestore():
    """A rosbags typestore of the step services, from the .srv files only (each half of a .srv
    is a message definition; rosbags calls a type it parses pkg/srv/msg/Name, so it is renamed)."""
    store = get_typestore(Stores.EMPTY)
    for name, _ in _SRV.values():
        text = (REPO_ROOT / "ros2_ws/src/ttbi_interfaces/srv" / f"{name}.srv").read_text()
        request, response = text.split("\n---\n")
        for part, suffix in ((request, "Request"), (response, "Response")):
            type_name = f"ttbi_interfaces/srv/{name}_{suffix}"
            store.register({type_name: definition for definition in get_types_from_msg(part, type_name).values()})
    return store


def _fields(msg_class):
    return list(msg_class.get_fields_and_field_types())


def test_rosbags_and_rclpy_decode_the_exchange_as_the_coordinator_sent_and_received_it(recorded):
    out, path = recorded
    store = _typestore()
    summary = json.loads((out / "summary.json").read_text())
    raw = {node: {"request": {}, "reply": {}} for node in _SRV}      # node -> side -> request_number -> bytes
    decoded = {node: {"request": {}, "reply": {}} for node in _SRV}
    with Reader(out / "bag") as reader:
        connections = [c for c in reader.connections if c.topic.startswith("/ttbi_lockstep/")]
        assert sorted(c.topic for c in connections) == sorted(f"/ttbi_lockstep/{node}/{side}" for node in _SRV
                                                              for side in ("reply", "request"))
        for c in connections:
            # the type the bag names is the one rosidl built from the .srv (its RIHS01 hash)
            assert store.hash_rihs01(c.msgtype) == c.digest, c.topic
        for connection, _, data in reader.messages(connections=connections):
            _, node, side = connection.topic.strip("/").split("/")
            msg_class = getattr(_SRV[node][1], "Request" if side == "request" else "Response")
            by_rosbags = store.deserialize_cdr(data, connection.msgtype)
            by_rclpy = deserialize_message(data, msg_class)
            for field in _fields(msg_class):
                a, b = getattr(by_rosbags, field), getattr(by_rclpy, field)
                if isinstance(a, np.ndarray):
                    assert a.tobytes() == np.asarray(b, a.dtype).tobytes(), (connection.topic, field)
                else:
                    assert a == b, (connection.topic, field)
            number = by_rclpy.request_number
            if number in raw[node][side]:          # a request sent again, or its reply: the same bytes
                assert raw[node][side][number] == bytes(data)
                continue
            raw[node][side][number] = bytes(data)
            decoded[node][side][number] = by_rclpy
    for node in _SRV:
        requests, replies = raw[node]["request"], raw[node]["reply"]
        steps = [n for n in sorted(requests) if decoded[node]["request"][n].mode != _PING]
        assert set(replies) == set(requests)
        digest = summary["exchange"][node]
        assert digest["requests"] == len(steps) > 700
        assert hashlib.sha256(b"".join(requests[n] for n in steps)).hexdigest() == digest["requests_sha256"]
        assert hashlib.sha256(b"".join(replies[n] for n in steps)).hexdigest() == digest["replies_sha256"]
        decoded[node] = [(decoded[node]["request"][n], decoded[node]["reply"][n]) for n in steps]
    # The named fields hold the run's numbers: the commits and the samples of the in-process run.
    reference = in_process(path).histories
    vehicle = decoded["vehicle"]
    commits = {q.step - 1: np.asarray(q.commit_wheel_forces_n) for q, _ in vehicle if q.mode == 0 and q.commit_before}
    commits.update({q.step: np.asarray(q.wheel_forces_n) for q, _ in vehicle if q.mode == 1 and q.step > 0})
    assert sorted(commits) == list(range(1, len(reference["wheel_force_N"]) + 1))
    assert np.stack([commits[s] for s in sorted(commits)]).tobytes() == reference["wheel_force_N"].tobytes()
    body = np.stack([np.asarray(r.body_acc_mps2) for q, r in vehicle if q.publish_sample])
    assert body.tobytes() == reference["body_acc_mps2"].tobytes()
    track = decoded["track_bridge"]
    acc = np.stack([np.asarray(r.station_acc_mps2) for q, r in track if q.publish_sample])
    disp = np.stack([np.asarray(r.station_disp_m) for q, r in track if q.publish_sample])
    assert acc.tobytes() == reference["bridge_acc_mps2"].tobytes()
    assert disp.tobytes() == reference["bridge_disp_m"].tobytes()


def test_the_exchange_reads_back_typed_and_every_step_equals_the_in_process_run(recorded, capsys):
    out, path = recorded
    exchange = read_exchange(out / "bag")
    assert set(exchange) == {"vehicle", "track_bridge"}
    assert exchange["vehicle"].request_type == "ttbi_interfaces/srv/VehicleStep_Request"
    assert exchange["track_bridge"].reply_type == "ttbi_interfaces/srv/TrackBridgeStep_Response"
    first_predict = next(c for c in exchange["track_bridge"].calls if c.request.mode == 0)
    assert first_predict.request.step == 1 and first_predict.reply.ok
    assert first_predict.request.interface_dofs.dtype == np.uint32
    assert first_predict.reply.interface_disp_m.size == first_predict.request.interface_dofs.size > 0

    assert exchange_replay.main([str(out / "bag"), "--scenario", str(path)]) == 0
    said = capsys.readouterr().out
    assert said.count("every event equal") == 2, said

    # A number changed on purpose is found, at its step and field.
    lists, differences = exchange_replay.compare(out / "bag", load_scenario_file(path))
    assert differences == []
    recorded_events, ours = lists["track_bridge"]
    k = next(i for i, e in enumerate(recorded_events) if e.kind == "predict" and e.step == 300)
    loads = recorded_events[k].values["interface_loads_n"].copy()
    loads[2] += 1e-6 * abs(loads[2])
    recorded_events[k].values["interface_loads_n"] = loads
    difference = exchange_replay.first_difference("track_bridge", recorded_events, ours)
    assert difference.index == k and difference.field == "interface_loads_n"
    assert difference.text.startswith("predict of step 300: interface_loads_n: 1 of ")


def test_the_replay_knows_the_step_services_modes():
    for srv in (VehicleStep, TrackBridgeStep):
        assert (srv.Request.MODE_PREDICT, srv.Request.MODE_COMMIT, srv.Request.MODE_SET_STATIC) == (
            exchange_replay.MODE_PREDICT, exchange_replay.MODE_COMMIT, exchange_replay.MODE_SET_STATIC)
    assert VehicleStep.Request.MODE_STATIC_LOADS == TrackBridgeStep.Request.MODE_STATIC_RESPONSE == \
        exchange_replay.MODE_STATIC


@pytest.mark.parametrize("extra, why", [(["--transport", "executor"], "--transport executor"),
                                        (["--no-record"], "--no-record")])
def test_record_exchange_without_its_topics_is_refused(tmp_path, extra, why):
    done = subprocess.run([sys.executable, "-m", "ttbi_twin.twin", "--output", str(tmp_path / "out"),
                           "--record-exchange", *extra], env=ros_env(_DOMAINS.fresh()), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 2, done.stdout + done.stderr
    assert f"error: --record-exchange: got it with {why}" in done.stderr
    assert not (tmp_path / "out").exists()
