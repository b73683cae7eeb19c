"""ttbi_io.bag: rosbag2 (MCAP, CDR) bags that independent readers read back exactly."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ttbi_io import bag as bagmod
from ttbi_io.bag import (
    DEFINITION_SEPARATOR,
    MessageDefinitionNotFoundError,
    Rosbag2Writer,
    find_message_definition,
    time_from_ns,
)

REPO_ROOT = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_123_456_789  # a start time with every nanosecond digit in use
DT = 2_500_000  # 400 Hz

TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/ttbi/bridge/accel/midspan": "sensor_msgs/msg/Imu",
    "/ttbi/bridge/displacement/midspan": "geometry_msgs/msg/PointStamped",
    "/ttbi/contact/wheel_rail_force": "ttbi_interfaces/msg/WheelRailForces",
}
N_CLOCK, N_IMU, N_POINT, N_WHEEL = 7, 5, 4, 3


def _imu(i: int) -> dict:
    return {
        "header": {"stamp": time_from_ns(T0 + i * DT), "frame_id": "deck_midspan"},
        "orientation_covariance": [-1.0] + [0.0] * 8,
        "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": -0.125 * (i + 1)},
        "linear_acceleration_covariance": np.full(9, 0.25),  # numpy arrays are accepted
    }


def _point(i: int) -> dict:
    return {
        "header": {"stamp": time_from_ns(T0 + i * DT), "frame_id": "deck_midspan"},
        "point": {"x": 12.5, "y": 0.0, "z": np.float64(-1.5e-3 * (i + 1))},
    }


def _wheels(i: int) -> dict:
    return {
        "header": {"stamp": time_from_ns(T0 + i * DT), "frame_id": "track"},
        "wheels": [
            {
                "wheel_id": "car0/axle0",
                "position_m": 10.0 + i,
                "force_n": 85_000.5,
                "contact_points": 2,
                "contact_positions_m": [10.0 + i - 0.001, 10.0 + i + 0.001],
                "contact_forces_n": [40_000.25, 45_000.25],
                "in_contact": True,
            },
            {
                "wheel_id": "car0/axle1",
                "position_m": 7.5 + i,
                "force_n": 0.0,
                "contact_points": 0,
                "contact_positions_m": [],
                "contact_forces_n": np.array([]),
                "in_contact": False,
            },
        ],
    }


def _write_sample_bag(folder: Path, compression="zstd") -> dict[str, int]:
    with Rosbag2Writer(folder, compression=compression, chunk_size_bytes=4096) as writer:
        for topic, msg_type in TOPICS.items():
            writer.add_topic(topic, msg_type)
        for i in range(N_CLOCK):
            writer.write("/clock", {"clock": time_from_ns(T0 + i * DT)}, T0 + i * DT)
        for i in range(N_IMU):
            writer.write("/ttbi/bridge/accel/midspan", _imu(i), T0 + i * DT)
        for i in range(N_POINT):
            writer.write("/ttbi/bridge/displacement/midspan", _point(i), T0 + i * DT,
                         publish_time_ns=T0 + i * DT + 1)
        for i in range(N_WHEEL):
            writer.write("/ttbi/contact/wheel_rail_force", _wheels(i), T0 + i * DT)
        counts = writer.message_counts()
    return counts


@pytest.fixture(scope="module")
def sample_bag(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bags") / "sample"
    counts = _write_sample_bag(folder)
    assert counts == {
        "/clock": N_CLOCK,
        "/ttbi/bridge/accel/midspan": N_IMU,
        "/ttbi/bridge/displacement/midspan": N_POINT,
        "/ttbi/contact/wheel_rail_force": N_WHEEL,
    }
    return folder


def test_layout_and_metadata(sample_bag: Path):
    assert sorted(p.name for p in sample_bag.iterdir()) == ["metadata.yaml", "sample_0.mcap"]
    info = yaml.safe_load((sample_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    total = N_CLOCK + N_IMU + N_POINT + N_WHEEL
    last = T0 + (N_CLOCK - 1) * DT
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == total
    assert info["starting_time"] == {"nanoseconds_since_epoch": T0}
    assert info["duration"] == {"nanoseconds": last - T0}
    assert info["relative_file_paths"] == ["sample_0.mcap"]
    assert info["files"] == [{
        "path": "sample_0.mcap",
        "starting_time": {"nanoseconds_since_epoch": T0},
        "duration": {"nanoseconds": last - T0},
        "message_count": total,
    }]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["ros_distro"] == "jazzy"
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {name: t["topic_metadata"]["type"] for name, t in topics.items()} == TOPICS
    assert topics["/clock"]["message_count"] == N_CLOCK
    assert topics["/ttbi/contact/wheel_rail_force"]["message_count"] == N_WHEEL
    for t in topics.values():
        meta = t["topic_metadata"]
        assert meta["serialization_format"] == "cdr"
        qos = meta["offered_qos_profiles"]
        assert isinstance(qos, list) and qos[0]["reliability"] == "reliable"
        assert qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        assert meta["type_description_hash"].startswith("RIHS01_")
    imu_json = Path(sys.prefix) / "share" / "sensor_msgs" / "msg" / "Imu.json"
    if imu_json.is_file():  # the hash rosidl generated for the type
        hashes = {h["type_name"]: h["hash_string"]
                  for h in json.loads(imu_json.read_text())["type_hashes"]}
        imu_meta = topics["/ttbi/bridge/accel/midspan"]["topic_metadata"]
        assert imu_meta["type_description_hash"] == hashes["sensor_msgs/msg/Imu"]


def _rosbags_messages(folder: Path):
    """{topic: [(log_time, msgtype, decoded)]} read with rosbags and the bag's own schemas."""
    store = get_typestore(Stores.EMPTY)
    out: dict[str, list] = {}
    with Reader(folder) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        meta = {
            "count": reader.message_count,
            "start": reader.start_time,
            "end": reader.end_time,
            "types": {c.topic: c.msgtype for c in reader.connections},
            "counts": {c.topic: c.msgcount for c in reader.connections},
        }
        for conn, timestamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (timestamp, conn.msgtype, store.deserialize_cdr(raw, conn.msgtype)))
    return meta, out


def test_rosbags_reads_exact_values(sample_bag: Path):
    meta, msgs = _rosbags_messages(sample_bag)
    assert meta["types"] == TOPICS
    assert meta["counts"] == {
        "/clock": N_CLOCK,
        "/ttbi/bridge/accel/midspan": N_IMU,
        "/ttbi/bridge/displacement/midspan": N_POINT,
        "/ttbi/contact/wheel_rail_force": N_WHEEL,
    }
    assert meta["count"] == N_CLOCK + N_IMU + N_POINT + N_WHEEL
    assert meta["start"] == T0

    clock = msgs["/clock"]
    assert [t for t, _, _ in clock] == [T0 + i * DT for i in range(N_CLOCK)]
    for i, (_, _, m) in enumerate(clock):
        assert (m.clock.sec, m.clock.nanosec) == divmod(T0 + i * DT, 1_000_000_000)

    for i, (t, msgtype, m) in enumerate(msgs["/ttbi/bridge/accel/midspan"]):
        assert t == T0 + i * DT and msgtype == "sensor_msgs/msg/Imu"
        assert m.header.frame_id == "deck_midspan"
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == divmod(T0 + i * DT, 10**9)
        assert m.linear_acceleration.z == -0.125 * (i + 1)
        assert list(m.orientation_covariance) == [-1.0] + [0.0] * 8
        assert list(m.linear_acceleration_covariance) == [0.25] * 9
        # fields left out take the .msg defaults: Quaternion w defaults to 1
        assert (m.orientation.x, m.orientation.w) == (0.0, 1.0)

    for i, (_, _, m) in enumerate(msgs["/ttbi/bridge/displacement/midspan"]):
        assert (m.point.x, m.point.y, m.point.z) == (12.5, 0.0, -1.5e-3 * (i + 1))

    for i, (_, msgtype, m) in enumerate(msgs["/ttbi/contact/wheel_rail_force"]):
        assert msgtype == "ttbi_interfaces/msg/WheelRailForces"
        assert m.header.frame_id == "track"
        w0, w1 = m.wheels
        assert w0.wheel_id == "car0/axle0" and w0.position_m == 10.0 + i
        assert w0.force_n == 85_000.5 and w0.contact_points == 2 and w0.in_contact is True
        assert list(w0.contact_positions_m) == [10.0 + i - 0.001, 10.0 + i + 0.001]
        assert list(w0.contact_forces_n) == [40_000.25, 45_000.25]
        assert w1.wheel_id == "car0/axle1" and w1.force_n == 0.0 and w1.contact_points == 0
        assert len(w1.contact_positions_m) == 0 and len(w1.contact_forces_n) == 0
        assert w1.in_contact is False


def test_mcap_ros2_reads_schemas_channels_and_values(sample_bag: Path):
    with open(sample_bag / "sample_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.chunk_indexes and all(c.compression == "zstd"
                                             for c in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(TOPICS.values())
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        for name, schema in schemas.items():
            assert schema.data.decode() == find_message_definition(name)
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == set(TOPICS)
        for topic, ch in channels.items():
            assert ch.message_encoding == "cdr"
            assert summary.schemas[ch.schema_id].name == TOPICS[topic]
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["durability"] == "volatile"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        assert summary.statistics.message_count == N_CLOCK + N_IMU + N_POINT + N_WHEEL
        rosbag2_meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(rosbag2_meta) == 1
        embedded = yaml.safe_load(rosbag2_meta[0].metadata["serialized_metadata"])
        assert embedded["version"] == 9 and embedded["message_count"] == N_CLOCK + N_IMU + N_POINT + N_WHEEL

        seen: dict[str, list] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            seen.setdefault(channel.topic, []).append((message, decoded))
    assert {t: len(v) for t, v in seen.items()} == {
        "/clock": N_CLOCK,
        "/ttbi/bridge/accel/midspan": N_IMU,
        "/ttbi/bridge/displacement/midspan": N_POINT,
        "/ttbi/contact/wheel_rail_force": N_WHEEL,
    }
    for i, (message, decoded) in enumerate(seen["/ttbi/bridge/displacement/midspan"]):
        assert message.log_time == T0 + i * DT and message.publish_time == T0 + i * DT + 1
        assert message.sequence == i
        assert decoded.point.z == -1.5e-3 * (i + 1)
    for i, (_, decoded) in enumerate(seen["/ttbi/bridge/accel/midspan"]):
        assert decoded.linear_acceleration.z == -0.125 * (i + 1)
        assert decoded.orientation_covariance[0] == -1.0
    for i, (_, decoded) in enumerate(seen["/ttbi/contact/wheel_rail_force"]):
        assert [w.wheel_id for w in decoded.wheels] == ["car0/axle0", "car0/axle1"]
        assert decoded.wheels[0].contact_forces_n == [40_000.25, 45_000.25]
        assert decoded.wheels[0].position_m == 10.0 + i
        assert [w.in_contact for w in decoded.wheels] == [True, False]
        assert [w.contact_points for w in decoded.wheels] == [2, 0]


@pytest.mark.parametrize("compression, expected", [("lz4", "lz4"), (None, "")])
def test_other_compressions(tmp_path: Path, compression, expected):
    folder = tmp_path / f"bag_{compression}"
    _write_sample_bag(folder, compression=compression)
    with open(folder / f"{folder.name}_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.chunk_indexes
    assert {c.compression for c in summary.chunk_indexes} == {expected}
    meta, msgs = _rosbags_messages(folder)
    assert meta["count"] == N_CLOCK + N_IMU + N_POINT + N_WHEEL
    assert msgs["/ttbi/contact/wheel_rail_force"][2][2].wheels[0].position_m == 12.0


def test_refuses_non_empty_folder(tmp_path: Path):
    folder = tmp_path / "taken"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="not empty"):
        Rosbag2Writer(folder)
    with pytest.raises(FileExistsError, match="not part of a bag"):
        Rosbag2Writer(folder, overwrite=True)
    assert (folder / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]


def test_overwrite_replaces_an_earlier_bag(tmp_path: Path):
    folder = tmp_path / "again"
    _write_sample_bag(folder)
    with pytest.raises(FileExistsError):
        Rosbag2Writer(folder)
    with Rosbag2Writer(folder, overwrite=True) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        writer.write("/clock", {"clock": {"sec": 3, "nanosec": 4}}, 3_000_000_004)
    meta, msgs = _rosbags_messages(folder)
    assert meta["types"] == {"/clock": "rosgraph_msgs/msg/Clock"} and meta["count"] == 1
    assert msgs["/clock"][0][2].clock.nanosec == 4


def test_empty_existing_folder_is_fine(tmp_path: Path):
    folder = tmp_path / "empty"
    folder.mkdir()
    Rosbag2Writer(folder).close()
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0 and info["topics_with_message_count"] == []


def test_metadata_exists_before_close(tmp_path: Path):
    folder = tmp_path / "killed"
    writer = Rosbag2Writer(folder)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0 and info["relative_file_paths"] == ["killed_0.mcap"]
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", {"clock": {"sec": 1}}, 1_000_000_000)
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [t["topic_metadata"]["name"] for t in info["topics_with_message_count"]] == ["/clock"]
    assert info["message_count"] == 0  # final numbers only at close
    writer.close()
    writer.close()  # idempotent
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 1
    assert not list(folder.glob("*.tmp"))


def test_write_serialized_round_trip(tmp_path: Path):
    folder = tmp_path / "raw"
    with Rosbag2Writer(folder) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        # CDR little-endian header + int32 sec + uint32 nanosec
        raw = bytes([0, 1, 0, 0]) + (5).to_bytes(4, "little") + (6).to_bytes(4, "little")
        writer.write_serialized("/clock", raw, 5_000_000_006)
    _, msgs = _rosbags_messages(folder)
    m = msgs["/clock"][0][2]
    assert (m.clock.sec, m.clock.nanosec) == (5, 6)


def test_write_serialized_many_equals_single_writes(tmp_path: Path):
    """One sample's messages written at once give the records of one write each."""
    def clock(sec, nsec):
        return bytes([0, 1, 0, 0]) + sec.to_bytes(4, "little") + nsec.to_bytes(4, "little")

    for name, many in (("single", False), ("many", True)):
        with Rosbag2Writer(tmp_path / name) as writer:
            writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            writer.add_topic("/clock2", "rosgraph_msgs/msg/Clock")
            for k in range(3):
                batch = [("/clock", clock(k, 1)), ("/clock2", clock(k, 2)), ("/clock", clock(k, 3))]
                if many:
                    writer.write_serialized_many(batch, 1_000 * k)
                else:
                    for topic, data in batch:
                        writer.write_serialized(topic, data, 1_000 * k)
            if many:
                with pytest.raises(bagmod.BagError, match="add_topic"):
                    writer.write_serialized_many([("/nosuch", clock(0, 0))], 5_000)
    read = {}
    for name in ("single", "many"):
        with open(next((tmp_path / name).glob("*.mcap")), "rb") as f:
            read[name] = [(ch.topic, m.log_time, m.publish_time, m.sequence, m.data)
                          for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]
        info = yaml.safe_load((tmp_path / name / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert info["message_count"] == 9
        assert info["duration"]["nanoseconds"] == 2_000
    assert len(read["many"]) == 9
    assert read["many"] == read["single"]


def test_errors_are_clear(tmp_path: Path):
    with pytest.raises(MessageDefinitionNotFoundError, match="nosuch_msgs/msg/Thing"):
        find_message_definition("nosuch_msgs/msg/Thing")
    with pytest.raises(ValueError, match="not a ROS 2 message type"):
        find_message_definition("Imu")
    with pytest.raises(ValueError, match="compression"):
        Rosbag2Writer(tmp_path / "x", compression="gzip")
    with Rosbag2Writer(tmp_path / "errors") as writer:
        with pytest.raises(MessageDefinitionNotFoundError, match="nosuch_msgs/msg/Thing"):
            writer.add_topic("/thing", "nosuch_msgs/msg/Thing")
        with pytest.raises(bagmod.BagError, match="add_topic"):
            writer.write("/clock", {}, 0)
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        writer.add_topic("/clock", "rosgraph_msgs/Clock")  # same type, other spelling: no-op
        with pytest.raises(bagmod.BagError, match="was added with type"):
            writer.add_topic("/clock", "std_msgs/msg/Header")
        with pytest.raises(KeyError, match="no field 'clok'"):
            writer.write("/clock", {"clok": {"sec": 1}}, 0)
        with pytest.raises(ValueError, match="integer nanoseconds|out of range"):
            writer.write("/clock", {}, -1)
        assert writer.message_counts() == {"/clock": 0}
    with pytest.raises(bagmod.BagError, match="closed"):
        writer.write("/clock", {}, 0)


def test_schema_text_is_ros2msg_with_dependencies():
    text = find_message_definition("sensor_msgs/msg/Imu")
    own = (Path(sys.prefix) / "share" / "sensor_msgs" / "msg" / "Imu.msg")
    if own.is_file():
        assert text.startswith(own.read_text())
    sections = text.split("\n" + DEFINITION_SEPARATOR + "\n")
    deps = [s.splitlines()[0] for s in sections[1:]]
    assert deps == ["MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3",
                    "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert len(DEFINITION_SEPARATOR) == 80 and set(DEFINITION_SEPARATOR) == {"="}


def test_in_repo_interfaces_found_without_any_environment(monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    text = find_message_definition("ttbi_interfaces/msg/WheelRailForces")
    src_msg = REPO_ROOT / "ros2_ws" / "src" / "ttbi_interfaces" / "msg"
    assert text.startswith((src_msg / "WheelRailForces.msg").read_text())
    assert "\nMSG: ttbi_interfaces/WheelRailForce\n" in text
    assert "\nMSG: std_msgs/Header\n" in text
    interface = find_message_definition("ttbi_interfaces/InterfaceForce")
    assert "float64 total_force_n" in interface
    # the RIHS01 hash computed from the source equals the one rosidl generated, if built
    built = (REPO_ROOT / "ros2_ws" / "install" / "ttbi_interfaces" / "share" / "ttbi_interfaces"
             / "msg" / "WheelRailForces.json")
    if built.is_file():
        hashes = {h["type_name"]: h["hash_string"]
                  for h in json.loads(built.read_text())["type_hashes"]}
        assert bagmod.find_type_hash("ttbi_interfaces/msg/WheelRailForces") == \
            hashes["ttbi_interfaces/msg/WheelRailForces"]


def test_cdr_bytes_equal_rclpy_serialization(tmp_path: Path):
    """What the in-process writer encodes, rclpy decodes to the message a publisher would send.

    The bytes themselves are not compared: rclpy's buffer leaves alignment padding (and a few
    trailing bytes) uninitialised, where the dynamic encoder writes zeros and stops."""
    serialization = pytest.importorskip("rclpy.serialization")
    sensor_msgs = pytest.importorskip("sensor_msgs.msg")
    ttbi_msgs = pytest.importorskip("ttbi_interfaces.msg")
    from builtin_interfaces.msg import Time

    imu = sensor_msgs.Imu()
    imu.header.stamp = Time(sec=1_700_000_000, nanosec=123_456_789)
    imu.header.frame_id = "deck_midspan"
    imu.orientation_covariance[0] = -1.0
    imu.linear_acceleration.z = -0.375
    imu.linear_acceleration_covariance = [0.25] * 9

    forces = ttbi_msgs.WheelRailForces()
    forces.header.stamp = Time(sec=1_700_000_000, nanosec=123_456_789)
    forces.header.frame_id = "track"
    forces.wheels = [
        ttbi_msgs.WheelRailForce(wheel_id="car0/axle0", position_m=10.0, force_n=85_000.5,
                                 contact_points=2, contact_positions_m=[9.999, 10.001],
                                 contact_forces_n=[40_000.25, 45_000.25], in_contact=True),
        ttbi_msgs.WheelRailForce(wheel_id="car0/axle1", position_m=7.5),
    ]

    folder = tmp_path / "same_bytes"
    with Rosbag2Writer(folder) as writer:
        writer.add_topic("/imu", "sensor_msgs/msg/Imu")
        writer.add_topic("/forces", "ttbi_interfaces/msg/WheelRailForces")
        writer.write("/imu", _imu(2), 1)
        writer.write("/forces", {
            "header": {"stamp": {"sec": 1_700_000_000, "nanosec": 123_456_789},
                       "frame_id": "track"},
            "wheels": [
                {"wheel_id": "car0/axle0", "position_m": 10.0, "force_n": 85_000.5,
                 "contact_points": 2, "contact_positions_m": [9.999, 10.001],
                 "contact_forces_n": [40_000.25, 45_000.25], "in_contact": True},
                {"wheel_id": "car0/axle1", "position_m": 7.5},
            ],
        }, 2)
    with open(folder / "same_bytes_0.mcap", "rb") as f:
        written = {ch.topic: msg.data for _, ch, msg in make_reader(f).iter_messages()}
    imu.header.stamp = Time(sec=(T0 + 2 * DT) // 10**9, nanosec=(T0 + 2 * DT) % 10**9)
    for topic, msg in (("/imu", imu), ("/forces", forces)):
        assert serialization.deserialize_message(written[topic], type(msg)) == msg
