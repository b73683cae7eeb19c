"""ttbi_io.cdr: hand-written CDR encoders, byte-for-byte equal to mcap_ros2's dynamic encoder, and
its decoders, which read back what rosbags (an independent CDR implementation) writes.

Every encoder is compared, on many randomized messages, with the encoder mcap_ros2 generates from
the same ``ros2msg`` schema text Rosbag2Writer uses (find_message_definition + serialize_dynamic);
one message of each type is decoded with rosbags and checked field by field; and the encoded
bytes go through a real Rosbag2Writer (write_serialized) and are read back with mcap_ros2.
"""

from __future__ import annotations

import math
import struct
import warnings
import zlib

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._cdr import CdrWriter
from mcap_ros2._dynamic import serialize_dynamic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ttbi_io import cdr
from ttbi_io.bag import Rosbag2Writer, _check_message, _parse_schema_fields, \
    find_message_definition

CLOCK = "rosgraph_msgs/msg/Clock"
IMU = "sensor_msgs/msg/Imu"
POINT = "geometry_msgs/msg/PointStamped"
IFORCE = "ttbi_interfaces/msg/InterfaceForce"
WHEELS = "ttbi_interfaces/msg/WheelRailForces"
TYPES = (CLOCK, IMU, POINT, IFORCE, WHEELS)
N_RANDOM = 500  # randomized messages per message type

_DEFINITIONS = {t: find_message_definition(t) for t in TYPES}
_DYNAMIC = {t: serialize_dynamic(t, _DEFINITIONS[t])[t] for t in TYPES}
_TABLES = {t: _parse_schema_fields(t, _DEFINITIONS[t]) for t in TYPES}


def dynamic(msg_type: str, message: dict) -> bytes:
    """What Rosbag2Writer.write() encodes: the dict checked/converted, then the dynamic encoder."""
    short = msg_type.replace("/msg/", "/")
    return _DYNAMIC[msg_type](_check_message(message, short, _TABLES[msg_type], "test"))


@pytest.fixture(scope="module")
def typestore():
    store = get_typestore(Stores.EMPTY)
    for t in TYPES:
        store.register(get_types_from_msg(_DEFINITIONS[t], t))
    return store


# --- random values ---

_SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e300, -1e300, 5e-324, -2.5e-310, 1.7976931348623157e308,
            math.inf, -math.inf, math.nan, 123456789.125, -9.81]
_ALPHABET = "abcdefghijklmnopqrstuvwxyz0123456789_/ABC-."


def rand_float(rng) -> float:
    r = rng.random()
    if r < 0.15:
        return _SPECIAL[rng.integers(len(_SPECIAL))]
    if r < 0.3:
        return float(rng.normal() * 10.0 ** rng.integers(-300, 300))
    return float(rng.normal() * 10.0 ** rng.integers(-3, 7))


def rand_string(rng) -> str:
    n = int(rng.integers(0, 24))  # 0 and odd/even lengths: every alignment case
    s = "".join(_ALPHABET[i] for i in rng.integers(0, len(_ALPHABET), n))
    if rng.random() < 0.1:
        s += "é∆ü"  # multi-byte UTF-8: the length counts bytes, not characters
    return s


def rand_stamp(rng) -> tuple[int, int]:
    r = rng.random()
    if r < 0.1:
        return (int(rng.choice([0, -1, -2**31, 2**31 - 1])),
                int(rng.choice([0, 999_999_999, 2**32 - 1])))
    if r < 0.2:
        return int(rng.integers(-2**31, 0)), int(rng.integers(0, 2**32))
    return int(rng.integers(0, 2**31)), int(rng.integers(0, 1_000_000_000))


def rand_array(rng, n: int | None = None):
    """A float sequence of random length in a random container (list, tuple, numpy)."""
    if n is None:
        n = int(rng.choice([0, 0, 1, 2, 3, 5, 8, 17]))
    values = [rand_float(rng) for _ in range(n)]
    kind = rng.integers(6)
    if kind == 0:
        return values
    if kind == 1:
        return tuple(values)
    if kind == 2:
        return np.array(values, dtype=np.float64)
    if kind == 3:  # non-contiguous view
        return np.repeat(np.array(values, dtype=np.float64), 2)[::2]
    if kind == 4:  # float32 is widened to float64 (exactly what tolist() + float() does)
        with np.errstate(over="ignore"):
            return np.array(values, dtype=np.float32)
    return rng.integers(-10**9, 10**9, size=n)  # an int64 array: converted to float64


def as_list(values) -> list:
    return values.tolist() if isinstance(values, np.ndarray) else list(values)


def f64(values) -> np.ndarray:
    return np.asarray(as_list(values), dtype=np.float64)


def header(sec: int, nanosec: int, frame_id: str) -> dict:
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


# --- message builders: (fast bytes, the equivalent dict) ---

def clock_case(rng):
    sec, nsec = rand_stamp(rng)
    return cdr.encode_clock(sec, nsec), {"clock": {"sec": sec, "nanosec": nsec}}


def imu_z_case(rng):
    sec, nsec = rand_stamp(rng)
    frame, acc = rand_string(rng), rand_float(rng)
    if rng.random() < 0.3:
        acc = np.float64(acc)  # numpy scalars, as the simulator passes them
    not_provided = [-1.0] + [0.0] * 8
    return cdr.encode_imu_z(sec, nsec, frame, acc), {
        "header": header(sec, nsec, frame),
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        "orientation_covariance": not_provided,
        "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
        "angular_velocity_covariance": not_provided,
        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": float(acc)},
        "linear_acceleration_covariance": [0.0] * 9,
    }


def imu_args(rng):
    sec, nsec = rand_stamp(rng)
    return (sec, nsec, rand_string(rng), rand_array(rng, 4), rand_array(rng, 9),
            rand_array(rng, 3), rand_array(rng, 9), rand_array(rng, 3), rand_array(rng, 9))


def imu_dict(sec, nsec, frame, q, q_cov, w, w_cov, a, a_cov) -> dict:
    q, w, a = as_list(q), as_list(w), as_list(a)
    return {
        "header": header(sec, nsec, frame),
        "orientation": dict(zip("xyzw", q)),
        "orientation_covariance": q_cov,
        "angular_velocity": dict(zip("xyz", w)),
        "angular_velocity_covariance": w_cov,
        "linear_acceleration": dict(zip("xyz", a)),
        "linear_acceleration_covariance": a_cov,
    }


def imu_case(rng):
    args = imu_args(rng)
    return cdr.encode_imu(*args), imu_dict(*args)


def point_case(rng):
    sec, nsec = rand_stamp(rng)
    frame = rand_string(rng)
    x, y, z = rand_float(rng), rand_float(rng), rand_float(rng)
    return cdr.encode_point_stamped(sec, nsec, frame, x, y, z), {
        "header": header(sec, nsec, frame), "point": {"x": x, "y": y, "z": z}}


def iforce_case(rng):
    sec, nsec = rand_stamp(rng)
    frame, total = rand_string(rng), rand_float(rng)
    pos, frc = rand_array(rng), rand_array(rng)
    if rng.random() < 0.2:  # long arrays, as a deck with many ballast links gives
        pos = rng.normal(size=int(rng.integers(50, 400)))
        frc = rng.normal(size=int(rng.integers(0, 3)) and pos.size) * 1e5
    return cdr.encode_interface_force(sec, nsec, frame, total, pos, frc), {
        "header": header(sec, nsec, frame), "total_force_n": total,
        "positions_m": pos, "forces_n": frc}


def wheels_args(rng, n_wheels: int | None = None):
    sec, nsec = rand_stamp(rng)
    n = int(rng.choice([0, 1, 2, 3, 12])) if n_wheels is None else n_wheels
    ids = [rand_string(rng) for _ in range(n)]
    if n > 2 and rng.random() < 0.5:  # repeated ids at other offsets (the string cache)
        ids[-1] = ids[0]
    points = [int(rng.choice([0, 0, 1, 2, 3, 4, 7, 255])) for _ in range(n)]
    cpos = [rand_array(rng, min(k, 9)) for k in points]
    cfrc = [rand_array(rng, len(p) if rng.random() < 0.7 else int(rng.integers(0, 4)))
            for p in cpos]
    touch = [bool(rng.random() < 0.7) for _ in range(n)]
    x = [rand_float(rng) for _ in range(n)]
    f = [rand_float(rng) for _ in range(n)]
    if rng.random() < 0.5:  # numpy per-wheel arrays, as the simulator passes them
        x, f, points, touch = np.array(x), np.array(f), np.array(points), np.array(touch)
    return sec, nsec, rand_string(rng), ids, x, f, points, cpos, cfrc, touch


def wheels_dict(sec, nsec, frame, ids, x, f, points, cpos, cfrc, touch) -> dict:
    return {"header": header(sec, nsec, frame), "wheels": [
        {"wheel_id": ids[i], "position_m": x[i], "force_n": f[i],
         "contact_points": int(points[i]), "contact_positions_m": cpos[i],
         "contact_forces_n": cfrc[i], "in_contact": bool(touch[i])}
        for i in range(len(ids))]}


def wheels_case(rng):
    args = wheels_args(rng)
    return cdr.encode_wheel_rail_forces(*args), wheels_dict(*args)


CASES = {
    "clock": (CLOCK, clock_case),
    "imu_z": (IMU, imu_z_case),
    "imu": (IMU, imu_case),
    "point_stamped": (POINT, point_case),
    "interface_force": (IFORCE, iforce_case),
    "wheel_rail_forces": (WHEELS, wheels_case),
}


# --- byte-for-byte equality with the dynamic encoder ---

@pytest.mark.parametrize("name", list(CASES))
def test_randomized_messages_equal_dynamic_encoder(name, typestore):
    msg_type, make = CASES[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    for i in range(N_RANDOM):
        fast, message = make(rng)
        assert isinstance(fast, bytes)
        expected = dynamic(msg_type, message)
        assert fast == expected, f"{name} message {i}: {message!r}"
        assert fast[:4] == b"\x00\x01\x00\x00"
        # rosbags (an independent implementation) re-encodes its decoding of it identically
        assert bytes(typestore.serialize_cdr(typestore.deserialize_cdr(fast, msg_type),
                                             msg_type)) == fast, f"{name} message {i}"


def test_alignment_cases_by_string_length():
    """Every frame-id / wheel-id length mod 8 with empty and non-empty arrays, exhaustively."""
    for n in range(0, 17):
        frame = "f" * n
        assert cdr.encode_imu_z(1, 2, frame, 3.5) == dynamic(IMU, imu_z_case_fixed(frame))
        assert cdr.encode_point_stamped(1, 2, frame, 1.0, 2.0, 3.0) == dynamic(
            POINT, {"header": header(1, 2, frame), "point": {"x": 1.0, "y": 2.0, "z": 3.0}})
        for pos in ([], [1.5], [1.5, 2.5]):
            for frc in ([], [3.5], [3.5, 4.5, 5.5]):
                assert cdr.encode_interface_force(1, 2, frame, 9.0, pos, frc) == dynamic(
                    IFORCE, {"header": header(1, 2, frame), "total_force_n": 9.0,
                             "positions_m": pos, "forces_n": frc})
        for m in range(0, 9):
            for k1, k2 in ((0, 0), (0, 1), (1, 0), (2, 2)):
                args = (7, 8, frame, ["w" * m, "v" * (m + 3), "u"], [1.0, 2.0, 3.0],
                        [4.0, 5.0, 6.0], [k1, k2, 0], [[0.5] * k1, [0.25] * k2, []],
                        [[1.5] * k2, [], [2.5] * k1], [True, False, k1 > 0])
                assert cdr.encode_wheel_rail_forces(*args) == dynamic(WHEELS, wheels_dict(*args))


def imu_z_case_fixed(frame: str) -> dict:
    not_provided = [-1.0] + [0.0] * 8
    return {"header": header(1, 2, frame),
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            "orientation_covariance": not_provided, "angular_velocity_covariance": not_provided,
            "linear_acceleration": {"z": 3.5}, "linear_acceleration_covariance": [0.0] * 9}


def test_imu_z_is_imu_with_defaults():
    nan_cov = [-1.0] + [0.0] * 8
    for acc in (0.0, -0.0, 9.81, -1e300, math.inf, math.nan):
        assert cdr.encode_imu_z(5, 6, "car0/body", acc) == cdr.encode_imu(
            5, 6, "car0/body", (0, 0, 0, 1), nan_cov, (0, 0, 0), nan_cov, (0, 0, acc),
            [0.0] * 9)


def test_empty_float64_sequence_has_no_alignment_padding():
    """The dynamic encoder pads a float64[] before its first element: an empty one is its
    count alone (the next field follows at once)."""
    data = cdr.encode_wheel_rail_forces(0, 0, "", ["a"], [0.0], [0.0], [0], [[]], [[]], [True])
    # header: 8 stamp + 5 string('') -> 13, pad 3 -> 16, count -> 20; wheel_id 'a' 6 -> 26,
    # pad 6 -> 32; 2 float64 -> 48; uint8 -> 49, pad 3 -> 52; count -> 56; count -> 60; bool
    assert len(data) == 4 + 61
    assert data[-9:] == b"\x00" * 8 + b"\x01"


@pytest.mark.parametrize("offset_mod8", range(8))
def test_float64_sequence_helper(offset_mod8):
    for values in ([], [1.0], [1.0, -2.0, 3.5]):
        out = _BytesOut()
        writer = CdrWriter(out)
        writer.write_bytes(b"\x00" * offset_mod8)
        writer.write_uint32(len(values))
        writer.write_float64_array(values)
        data, end = cdr.encode_float64_sequence(np.array(values), offset_mod8)
        assert data == out.getvalue()[4 + offset_mod8:]
        assert end == (offset_mod8 + len(data)) % 8
    assert cdr.encode_string("odd") == b"\x04\x00\x00\x00odd\x00"
    assert cdr.encode_string("") == b"\x01\x00\x00\x00\x00"


class _BytesOut:
    def __init__(self):
        self.chunks = []

    def write(self, b):
        self.chunks.append(bytes(b))

    def getvalue(self):
        return b"".join(self.chunks)


# --- errors: what the dynamic encoder refuses is refused ---

@pytest.mark.parametrize("sec, nanosec", [(2**31, 0), (-2**31 - 1, 0), (0, -1), (0, 2**32)])
def test_stamp_out_of_range(sec, nanosec):
    with pytest.raises(struct.error):
        dynamic(CLOCK, {"clock": {"sec": sec, "nanosec": nanosec}})
    for call in (lambda: cdr.encode_clock(sec, nanosec),
                 lambda: cdr.encode_imu_z(sec, nanosec, "f", 0.0),
                 lambda: cdr.encode_point_stamped(sec, nanosec, "f", 0, 0, 0),
                 lambda: cdr.encode_interface_force(sec, nanosec, "f", 0, [], []),
                 lambda: cdr.encode_wheel_rail_forces(sec, nanosec, "f", [], [], [], [], [], [],
                                                      [])):
        with pytest.raises(struct.error):
            call()


def test_contact_points_is_uint8():
    args = (0, 0, "t", ["w"], [0.0], [0.0], [256], [[]], [[]], [False])
    with pytest.raises(struct.error):
        dynamic(WHEELS, wheels_dict(*args))
    with pytest.raises(struct.error):
        cdr.encode_wheel_rail_forces(*args)
    with pytest.raises(struct.error):
        cdr.encode_wheel_rail_forces(0, 0, "t", ["w"], [0.0], [0.0], [-1], [[]], [[]], [False])


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="orientation_covariance"):
        cdr.encode_imu(0, 0, "f", (0, 0, 0, 1), [0.0] * 8, (0, 0, 0), [0.0] * 9, (0, 0, 0),
                       [0.0] * 9)
    with pytest.raises(ValueError, match="orientation"):
        cdr.encode_imu(0, 0, "f", (0, 0, 1), [0.0] * 9, (0, 0, 0), [0.0] * 9, (0, 0, 0),
                       [0.0] * 9)
    with pytest.raises(ValueError):  # per-wheel sequences of different lengths
        cdr.encode_wheel_rail_forces(0, 0, "t", ["a", "b"], [0.0], [0.0, 0.0], [0, 0],
                                     [[], []], [[], []], [False, False])
    with pytest.raises(ValueError, match="1-D"):
        cdr.encode_interface_force(0, 0, "f", 0.0, np.zeros((2, 2)), [])


# --- decoding with rosbags ---

def test_rosbags_decodes_every_message(typestore):
    c = typestore.deserialize_cdr(cdr.encode_clock(-3, 999_999_999), CLOCK)
    assert (c.clock.sec, c.clock.nanosec) == (-3, 999_999_999)

    m = typestore.deserialize_cdr(cdr.encode_imu_z(12, 345, "bridge/x1", -0.75), IMU)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == \
        (12, 345, "bridge/x1")
    assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == (0, 0, 0, 1)
    assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == (0, 0, 0)
    assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == \
        (0.0, 0.0, -0.75)
    assert m.orientation_covariance.tolist() == [-1.0] + [0.0] * 8
    assert m.angular_velocity_covariance.tolist() == [-1.0] + [0.0] * 8
    assert m.linear_acceleration_covariance.tolist() == [0.0] * 9

    rng = np.random.default_rng(3)
    args = imu_args(rng)
    m = typestore.deserialize_cdr(cdr.encode_imu(*args), IMU)
    assert m.header.frame_id == args[2]
    q = [m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w]
    np.testing.assert_array_equal(q, f64(args[3]))
    np.testing.assert_array_equal(m.orientation_covariance, f64(args[4]))
    np.testing.assert_array_equal([m.angular_velocity.x, m.angular_velocity.y,
                                   m.angular_velocity.z], f64(args[5]))
    np.testing.assert_array_equal(m.angular_velocity_covariance, f64(args[6]))
    np.testing.assert_array_equal([m.linear_acceleration.x, m.linear_acceleration.y,
                                   m.linear_acceleration.z], f64(args[7]))
    np.testing.assert_array_equal(m.linear_acceleration_covariance, f64(args[8]))

    p = typestore.deserialize_cdr(cdr.encode_point_stamped(1, 2, "abc", 12.5, -0.0, -1e-3),
                                  POINT)
    assert p.header.frame_id == "abc"
    assert (p.point.x, p.point.y, p.point.z) == (12.5, 0.0, -1e-3)
    assert math.copysign(1.0, p.point.y) == -1.0

    pos, frc = np.linspace(0.0, 30.0, 7), -np.arange(7.0) * 1e5
    i = typestore.deserialize_cdr(cdr.encode_interface_force(4, 5, "bridge", 2.5e6, pos, frc),
                                  IFORCE)
    assert (i.header.stamp.sec, i.header.stamp.nanosec, i.header.frame_id) == (4, 5, "bridge")
    assert i.total_force_n == 2.5e6
    np.testing.assert_array_equal(i.positions_m, pos)
    np.testing.assert_array_equal(i.forces_n, frc)
    i = typestore.deserialize_cdr(cdr.encode_interface_force(4, 5, "b", 1.0, [], [2.0]), IFORCE)
    assert i.positions_m.size == 0 and i.forces_n.tolist() == [2.0]

    args = wheels_args(np.random.default_rng(11), n_wheels=12)
    w = typestore.deserialize_cdr(cdr.encode_wheel_rail_forces(*args), WHEELS)
    sec, nsec, frame, ids, x, f, points, cpos, cfrc, touch = args
    assert (w.header.stamp.sec, w.header.stamp.nanosec, w.header.frame_id) == (sec, nsec, frame)
    assert len(w.wheels) == 12
    for k, wheel in enumerate(w.wheels):
        assert wheel.wheel_id == ids[k]
        np.testing.assert_array_equal([wheel.position_m, wheel.force_n], [x[k], f[k]])
        assert wheel.contact_points == points[k]
        np.testing.assert_array_equal(wheel.contact_positions_m, f64(cpos[k]))
        np.testing.assert_array_equal(wheel.contact_forces_n, f64(cfrc[k]))
        assert wheel.in_contact is bool(touch[k])


# --- decoders: what our encoders and rosbags (little and big endian) write, read back ---

def _stamp_s(message: dict) -> float:
    stamp = (message.get("header") or {}).get("stamp") or message.get("clock")
    return stamp["sec"] + stamp["nanosec"] * 1e-9


def _expected(name: str, message: dict):
    """What the decoder of a CASES entry gives for ``message`` (the dict the case built)."""
    t = _stamp_s(message)
    if name == "clock":
        return t
    if name in ("imu", "imu_z"):
        a = message["linear_acceleration"]
        return (t, a["x"], a["y"], a["z"])
    if name == "point_stamped":
        p = message["point"]
        return (t, p["x"], p["y"], p["z"])
    if name == "interface_force":
        return (t, message["total_force_n"], f64(message["positions_m"]), f64(message["forces_n"]))
    wheels = message["wheels"]
    return (t, [w["wheel_id"] for w in wheels], [float(w["position_m"]) for w in wheels],
            [float(w["force_n"]) for w in wheels], [w["in_contact"] for w in wheels])


_DECODERS = {"clock": cdr.decode_clock, "imu": cdr.decode_imu_linear_acceleration,
             "imu_z": cdr.decode_imu_linear_acceleration, "point_stamped": cdr.decode_point,
             "interface_force": cdr.decode_interface_force, "wheel_rail_forces": cdr.decode_wheel_rail_forces}


def _assert_decoded(got, expected, where: str) -> None:
    if isinstance(expected, float):
        np.testing.assert_array_equal(got, expected, err_msg=where)
        return
    assert len(got) == len(expected), where
    for g, e in zip(got, expected):
        if isinstance(e, list) and e and isinstance(e[0], str):
            assert g == e, where
        else:
            np.testing.assert_array_equal(np.asarray(g, dtype=object if isinstance(e, list) and e and
                                                     isinstance(e[0], bool) else float), e, err_msg=where)


@pytest.mark.parametrize("name", list(CASES))
def test_decoders_read_back_what_the_encoders_and_rosbags_write(name, typestore):
    """Every message type the project writes: our decoder on our encoder's bytes, and on the
    bytes rosbags (an independent CDR implementation) writes for the same message, little and big
    endian; the header stamp and frame id through the generic header readers too."""
    msg_type, make = CASES[name]
    rng = np.random.default_rng(zlib.crc32(b"decode " + name.encode()))
    decode = _DECODERS[name]
    for i in range(N_RANDOM // 5):
        fast, message = make(rng)
        expected = _expected(name, message)
        parsed = typestore.deserialize_cdr(fast, msg_type)
        for endian, data in (("ours", fast),
                             ("rosbags LE", bytes(typestore.serialize_cdr(parsed, msg_type))),
                             ("rosbags BE", bytes(typestore.serialize_cdr(parsed, msg_type, little_endian=False)))):
            where = f"{name} message {i} ({endian})"
            _assert_decoded(decode(data), expected, where)
            if name != "clock":
                assert cdr.decode_frame_id(data) == message["header"]["frame_id"], where
                np.testing.assert_array_equal(cdr.decode_stamp(data), expected[0], err_msg=where)
            stamp = parsed.clock if name == "clock" else parsed.header.stamp
            sec, nsec = stamp.sec, stamp.nanosec
            assert cdr.stamp_ns(data) == (sec * 1_000_000_000 + nsec if sec >= 0 and nsec < 10**9 else None), where
        if name in ("imu", "imu_z"):
            assert cdr.decode_imu_z(fast) == (expected[0], expected[3]) or math.isnan(expected[3])
        if name == "point_stamped":
            t, x, z = cdr.decode_point_stamped(fast)
            np.testing.assert_array_equal([t, x, z], [expected[0], expected[1], expected[3]])


def test_fixed_layout_check_accepts_every_encoded_imu_point_and_clock_and_refuses_cut_ones():
    rng = np.random.default_rng(5)
    for name in ("clock", "imu_z", "imu", "point_stamped"):
        msg_type, make = CASES[name]
        for _ in range(50):
            data, _ = make(rng)
            assert cdr.fixed_layout_ok(msg_type, data), name
            assert not cdr.fixed_layout_ok(msg_type, data[:-1]), name
            assert not cdr.fixed_layout_ok(msg_type, data + b"\x00"), name
    assert not cdr.fixed_layout_ok(IFORCE, cdr.encode_interface_force(0, 0, "b", 1.0, [], []))


@pytest.mark.parametrize("cut", [0, 3, 11, 15, 20, 60])
def test_decoders_refuse_cut_bytes_with_cdr_error(cut):
    messages = {cdr.decode_imu_z: cdr.encode_imu_z(1, 2, "bridge/a", 0.5),
                cdr.decode_point: cdr.encode_point_stamped(1, 2, "bridge", 1.0, 2.0, 3.0),
                cdr.decode_interface_force: cdr.encode_interface_force(1, 2, "bridge", 3.0, [1.0, 2.0], [4.0, 5.0]),
                cdr.decode_wheel_rail_forces: cdr.encode_wheel_rail_forces(
                    1, 2, "track", ["w0", "w1"], [0.0, 1.0], [5.0, 6.0], [1, 1], [[0.0], [1.0]], [[5.0], [6.0]],
                    [True, True])}
    for decode, data in messages.items():
        if cut < len(data):
            with pytest.raises(cdr.CdrError):
                decode(data[:cut])
    with pytest.raises(cdr.CdrError):
        cdr.decode_wheel_rail_forces(cdr.encode_wheel_rail_forces(0, 0, "t", ["\u00e9"], [0.0], [0.0], [0], [[]], [[]],
                                                                  [False]).replace("\u00e9".encode(), b"\xff\xfe"),
                                     errors="strict")


# --- a real bag: write_serialized, read back with mcap_ros2 ---

def _read_back(folder):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # mcap_ros2.reader warns on import
        from mcap_ros2.reader import read_ros2_messages
    return list(read_ros2_messages(folder / f"{folder.name}_0.mcap", log_time_order=False))


def test_round_trip_through_rosbag2_writer(tmp_path):
    topics = {"/clock": CLOCK, "/accel": IMU, "/disp": POINT, "/iface": IFORCE,
              "/wheels": WHEELS}
    rng = np.random.default_rng(2024)
    t0 = 1_000_000_000
    written = []  # (topic, log_time, fast bytes, dict)
    for k in range(20):
        t = t0 + k * 2_500_000
        sec, nsec = divmod(t, 1_000_000_000)
        pos = rng.normal(size=5)
        args = wheels_args(rng, n_wheels=4)
        args = (sec, nsec) + args[2:]
        written += [
            ("/clock", t, cdr.encode_clock(sec, nsec),
             {"clock": {"sec": sec, "nanosec": nsec}}),
            ("/accel", t, cdr.encode_imu_z(sec, nsec, "bridge/mid", -0.01 * k),
             imu_z_case_fixed("bridge/mid") | {
                 "header": header(sec, nsec, "bridge/mid"),
                 "linear_acceleration": {"x": 0.0, "y": 0.0, "z": -0.01 * k}}),
            ("/disp", t, cdr.encode_point_stamped(sec, nsec, "bridge", 12.5, 0.0, -1e-4 * k),
             {"header": header(sec, nsec, "bridge"),
              "point": {"x": 12.5, "y": 0.0, "z": -1e-4 * k}}),
            ("/iface", t, cdr.encode_interface_force(sec, nsec, "bridge", 1e5 * k, pos, -pos),
             {"header": header(sec, nsec, "bridge"), "total_force_n": 1e5 * k,
              "positions_m": pos, "forces_n": -pos}),
            ("/wheels", t, cdr.encode_wheel_rail_forces(*args), wheels_dict(*args)),
        ]
    fast_dir, dyn_dir = tmp_path / "fast", tmp_path / "dyn"
    with Rosbag2Writer(fast_dir) as fast_bag, Rosbag2Writer(dyn_dir) as dyn_bag:
        for topic, msg_type in topics.items():
            fast_bag.add_topic(topic, msg_type)
            dyn_bag.add_topic(topic, msg_type)
        for topic, t, data, message in written:
            fast_bag.write_serialized(topic, data, t)
            dyn_bag.write(topic, message, t)

    fast_msgs, dyn_msgs = _read_back(fast_dir), _read_back(dyn_dir)
    assert len(fast_msgs) == len(dyn_msgs) == len(written)
    for (topic, t, data, message), fm, dm in zip(written, fast_msgs, dyn_msgs):
        assert fm.channel.topic == dm.channel.topic == topic
        assert fm.log_time_ns == t
        assert fm.schema.name == topics[topic]
        # the same decoded message as the write() path (classes differ per reader: repr)
        assert repr(fm.ros_msg) == repr(dm.ros_msg)
    # spot checks of decoded values
    by_topic = {}
    for (topic, _, _, message), fm in zip(written, fast_msgs):
        by_topic.setdefault(topic, []).append((message, fm.ros_msg))
    message, msg = by_topic["/accel"][7]
    assert msg.linear_acceleration.z == -0.07 and msg.orientation.w == 1.0
    assert msg.orientation_covariance[0] == -1.0 and msg.header.frame_id == "bridge/mid"
    message, msg = by_topic["/iface"][3]
    np.testing.assert_array_equal(msg.positions_m, message["positions_m"])
    np.testing.assert_array_equal(msg.forces_n, message["forces_n"])
    message, msg = by_topic["/wheels"][5]
    assert [w.wheel_id for w in msg.wheels] == [w["wheel_id"] for w in message["wheels"]]
    for w, m in zip(msg.wheels, message["wheels"]):
        np.testing.assert_array_equal(w.contact_positions_m, f64(m["contact_positions_m"]))
        assert w.in_contact == m["in_contact"] and w.contact_points == m["contact_points"]
    # the two bags hold identical message payloads
    with open(fast_dir / "fast_0.mcap", "rb") as a, open(dyn_dir / "dyn_0.mcap", "rb") as b:
        pa = [m.data for _, _, m in make_reader(a).iter_messages(log_time_order=False)]
        pb = [m.data for _, _, m in make_reader(b).iter_messages(log_time_order=False)]
    assert pa == pb == [w[2] for w in written]
