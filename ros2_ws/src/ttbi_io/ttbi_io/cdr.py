"""CDR encoders and decoders of the messages the twin writes, each layout written once (no ROS import).

Encoders: the generic dynamic encoder of ``mcap_ros2`` (what :meth:`ttbi_io.bag.Rosbag2Writer.write`
uses) walks the parsed message definition field by field for every message; for the ~60 000
messages of a run that costs more than the physics. The ``encode_*`` functions produce the very
same bytes directly with :mod:`struct` (and numpy for float arrays), to be handed to
:meth:`~ttbi_io.bag.Rosbag2Writer.write_serialized` or published as serialized messages::

    from ttbi_io import cdr

    bag.write_serialized("/clock", cdr.encode_clock(sec, nanosec), t_ns)
    bag.write_serialized(topic, cdr.encode_imu_z(sec, nanosec, "bridge/midspan", acc_z), t_ns)

Decoders: the ``decode_*`` functions read the fields the tools need straight from the bytes
(a sample costs one or two ``struct.unpack_from`` calls; the dashboard, the analysis and the
player use them); little- and big-endian data are read; malformed bytes raise :class:`CdrError`
(a ValueError), never anything else. :func:`fixed_layout_ok` says whether bytes are certainly a
whole message of a fixed-layout type.

Encoding: plain CDR (XCDR1), little endian: the 4-byte encapsulation header ``00 01 00 00``
(``00 00`` for big endian), then the fields in definition order, each primitive aligned to its
own size (float64 to 8, int32/uint32 to 4, uint8/bool to 1) counted from the end of the header;
a string is a uint32 length (bytes + 1), the UTF-8 bytes and a NUL; an unbounded sequence is a
uint32 count followed by its elements; a fixed-size array is its elements only.

The encoders' output is byte-for-byte what ``mcap_ros2``'s dynamic encoder (mcap-ros2-support
0.6) writes for the same message, including two of its habits: the alignment padding of a float64
sequence is written before its first element, so an EMPTY float64[] gets no padding after its
count; and ``builtin_interfaces/Time.sec`` is an int32 (so it may be negative, down to -2**31).
Values outside a field's range raise ``struct.error`` as the dynamic encoder does; a fixed-size
array of the wrong length raises ValueError (the dynamic encoder would pad or cut it silently,
Rosbag2Writer.write refuses it).

Float arrays may be lists, tuples or 1-D numpy arrays of any real dtype (converted to float64);
float64 numpy arrays are copied out with ``tobytes`` without a Python-level loop.

Run ``python -m ttbi_io.cdr_benchmark`` for a micro-benchmark against the dynamic encoder.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from .constants import CLOCK_TYPE, IMU_TYPE, POINT_TYPE

__all__ = [
    "CdrError",
    "ENCAPSULATION_HEADER",
    "decode_clock",
    "decode_frame_id",
    "decode_imu_linear_acceleration",
    "decode_imu_z",
    "decode_interface_force",
    "decode_point",
    "decode_point_stamped",
    "decode_stamp",
    "decode_wheel_rail_forces",
    "encode_clock",
    "encode_imu",
    "encode_imu_z",
    "encode_interface_force",
    "encode_point_stamped",
    "encode_wheel_rail_forces",
    "encode_float64_sequence",
    "encode_string",
    "fixed_layout_ok",
    "split_ns",
    "stamp_ns",
]

#: CDR_LE encapsulation header (representation id 0x0001, options 0).
ENCAPSULATION_HEADER = b"\x00\x01\x00\x00"

_F8 = np.dtype("<f8")
_ZEROS = b"\x00" * 8

_pack_stamp = struct.Struct("<iI").pack          # builtin_interfaces/Time (int32 sec, uint32)
_pack_d = struct.Struct("<d").pack
_pack_3d = struct.Struct("<3d").pack
_pack_u32 = struct.Struct("<I").pack
_pack_u32_pad4 = struct.Struct("<I4x").pack      # count of a non-empty float64[] at 8k + 0
_pack_d_u32 = struct.Struct("<dI").pack          # float64 then the count of a float64[]
_pack_wheel = struct.Struct("<ddB3xI").pack      # position_m, force_n, contact_points, count
_pack_imu = struct.Struct("<37d").pack           # everything of an Imu after its header
_pack_clock = struct.Struct("<4siI").pack


def _pad(n: int) -> bytes:
    return b"\x00" * n


def split_ns(t_s: float):
    """(sec, nanosec, total ns) of a simulation time t (s), rounded to the nanosecond: the
    builtin_interfaces/Time of a message stamp and the bag's log time."""
    ns = int(round(t_s * 1e9))
    sec, nsec = divmod(ns, 1_000_000_000)
    return sec, nsec, ns


# --------------------------------------------------------------------------------------------
# strings and float64 sequences
# --------------------------------------------------------------------------------------------

def encode_string(value: str) -> bytes:
    """CDR string: uint32 length (UTF-8 bytes + 1), the bytes, NUL (no alignment padding)."""
    data = str(value).encode("utf-8")
    return _pack_u32(len(data) + 1) + data + b"\x00"


# Header frame ids: frame_id -> its string encoding followed by the padding that brings the
# offset (header starts at 0: stamp 8 bytes, then the string) to a multiple of `align`.
_HEADER_FRAME_CACHE: dict[tuple[str, int], bytes] = {}
# Strings at arbitrary offsets: (value, offset % 8) -> leading padding to 4, the string,
# trailing padding to 8 (what precedes a float64), and the new offset % 8 (always 0).
_STRING_CACHE: dict[tuple[str, int], bytes] = {}
_CACHE_LIMIT = 4096  # the caches hold a run's few frame and wheel ids; never let them grow


def _header_frame(frame_id: str, align: int) -> bytes:
    key = (frame_id, align)
    hit = _HEADER_FRAME_CACHE.get(key)
    if hit is None:
        enc = encode_string(frame_id)
        hit = enc + _pad(-(8 + len(enc)) % align)
        if len(_HEADER_FRAME_CACHE) < _CACHE_LIMIT:
            _HEADER_FRAME_CACHE[key] = hit
    return hit


def _string_then_f8(value: str, offset_mod8: int) -> bytes:
    """Padding to 4, the string, padding to 8, starting at an offset of ``offset_mod8`` mod 8."""
    key = (value, offset_mod8)
    hit = _STRING_CACHE.get(key)
    if hit is None:
        lead = -offset_mod8 % 4
        enc = encode_string(value)
        hit = _pad(lead) + enc + _pad(-(offset_mod8 + lead + len(enc)) % 8)
        if len(_STRING_CACHE) < _CACHE_LIMIT:
            _STRING_CACHE[key] = hit
    return hit


_DOUBLES_STRUCTS: dict[int, Any] = {}


def _f8_bytes(values: Any) -> tuple[int, bytes]:
    """(count, little-endian float64 bytes) of a 1-D float sequence."""
    if type(values) is np.ndarray:
        if values.dtype is not _F8:
            values = values.astype(_F8)
        shape = values.shape
        if len(shape) != 1:
            raise ValueError(f"expected a 1-D float array, got shape {shape}")
        return shape[0], values.tobytes()
    if isinstance(values, (list, tuple)):
        n = len(values)
        if n == 0:
            return 0, b""
        packer = _DOUBLES_STRUCTS.get(n)
        if packer is None:
            packer = struct.Struct(f"<{n}d").pack
            if n <= 64:
                _DOUBLES_STRUCTS[n] = packer
        return n, packer(*values)
    arr = np.asarray(values, dtype=_F8)
    if arr.ndim != 1:
        raise ValueError(f"expected a 1-D float sequence, got shape {arr.shape}")
    return arr.shape[0], arr.tobytes()


def encode_float64_sequence(values: Any, offset_mod8: int) -> tuple[bytes, int]:
    """A ``float64[]`` (count, padding, elements) at an offset of ``offset_mod8`` (mod 8) after
    the encapsulation header; returns the bytes and the offset mod 8 after them.

    As the dynamic encoder does, an empty sequence is its count alone (no padding to 8).
    """
    lead = -offset_mod8 % 4
    n, data = _f8_bytes(values)
    off = (offset_mod8 + lead + 4) % 8
    if n == 0:
        return _pad(lead) + b"\x00\x00\x00\x00", off
    mid = -off % 8
    return _pad(lead) + _pack_u32(n) + _pad(mid) + data, 0


# --------------------------------------------------------------------------------------------
# messages
# --------------------------------------------------------------------------------------------

def encode_clock(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/msg/Clock."""
    return _pack_clock(ENCAPSULATION_HEADER, sec, nanosec)


_IMU_Z_HEAD = _pack_3d(0.0, 0.0, 0.0) + _pack_d(1.0) + _pack_d(-1.0) + _ZEROS * 8 \
    + _ZEROS * 3 + _pack_d(-1.0) + _ZEROS * 8 + _ZEROS * 2
_IMU_Z_TAIL = _ZEROS * 9


def encode_imu_z(sec: int, nanosec: int, frame_id: str, acc_z: float) -> bytes:
    """sensor_msgs/msg/Imu carrying only a vertical acceleration: orientation (0, 0, 0, 1) and
    angular velocity zero, both with covariance [-1, 0, ..., 0] ("not provided", REP 145),
    linear_acceleration (0, 0, acc_z) with an all-zero covariance."""
    return (ENCAPSULATION_HEADER + _pack_stamp(sec, nanosec) + _header_frame(frame_id, 8)
            + _IMU_Z_HEAD + _pack_d(acc_z) + _IMU_Z_TAIL)


def _fixed(values: Sequence[float], n: int, what: str) -> list:
    vals = values.tolist() if type(values) is np.ndarray else list(values)
    if len(vals) != n:
        raise ValueError(f"{what}: fixed-size array of {n} elements, got {len(vals)}")
    return vals


def encode_imu(
    sec: int,
    nanosec: int,
    frame_id: str,
    orientation: Sequence[float],
    orientation_cov: Sequence[float],
    angular_velocity: Sequence[float],
    angular_velocity_cov: Sequence[float],
    linear_acceleration: Sequence[float],
    linear_acceleration_cov: Sequence[float],
) -> bytes:
    """sensor_msgs/msg/Imu. ``orientation`` is (x, y, z, w); vectors are (x, y, z);
    covariances are 9 values, row major."""
    values = (_fixed(orientation, 4, "orientation")
              + _fixed(orientation_cov, 9, "orientation_covariance")
              + _fixed(angular_velocity, 3, "angular_velocity")
              + _fixed(angular_velocity_cov, 9, "angular_velocity_covariance")
              + _fixed(linear_acceleration, 3, "linear_acceleration")
              + _fixed(linear_acceleration_cov, 9, "linear_acceleration_covariance"))
    return (ENCAPSULATION_HEADER + _pack_stamp(sec, nanosec) + _header_frame(frame_id, 8)
            + _pack_imu(*values))


def encode_point_stamped(sec: int, nanosec: int, frame_id: str,
                         x: float, y: float, z: float) -> bytes:
    """geometry_msgs/msg/PointStamped."""
    return (ENCAPSULATION_HEADER + _pack_stamp(sec, nanosec) + _header_frame(frame_id, 8)
            + _pack_3d(x, y, z))


def encode_interface_force(sec: int, nanosec: int, frame_id: str, total_force_n: float,
                           positions_m: Any, forces_n: Any) -> bytes:
    """ttbi_interfaces/msg/InterfaceForce (float arrays: lists or 1-D numpy arrays)."""
    n_pos, pos = _f8_bytes(positions_m)
    n_frc, frc = _f8_bytes(forces_n)
    # total_force_n at 8k, positions count at 8k+8..8k+12 (padding 4 if elements follow)
    head = (ENCAPSULATION_HEADER + _pack_stamp(sec, nanosec) + _header_frame(frame_id, 8)
            + _pack_d_u32(total_force_n, n_pos))
    if n_pos:
        # elements end on a multiple of 8: forces count, then padding 4 if elements follow
        return head + b"\x00\x00\x00\x00" + pos + (
            _pack_u32_pad4(n_frc) + frc if n_frc else b"\x00\x00\x00\x00")
    # empty positions: forces count at 8k+12, its elements (if any) at 8k+16 without padding
    return head + _pack_u32(n_frc) + frc


_WHEEL_PACKERS: dict[tuple[int, int], Any] = {}


def _wheel_packer(n_positions: int, n_forces: int):
    """The pack of one WheelRailForce after its wheel id (which ends on a multiple of 8) for
    ``n_positions`` and ``n_forces`` contact values: position_m, force_n, contact_points,
    padding, the positions' count and values, the forces' count (padded to 8 before values)
    and values, in_contact: the bytes the general loop of encode_wheel_rail_forces writes."""
    forces = f"I4x{n_forces}d" if n_forces else "I"
    pack = struct.Struct(f"<ddB3xI{n_positions}d{forces}?").pack
    if n_positions <= 8 and n_forces <= 8:
        _WHEEL_PACKERS[(n_positions, n_forces)] = pack
    return pack


def encode_wheel_rail_forces(
    sec: int,
    nanosec: int,
    frame_id: str,
    wheel_ids: Sequence[str],
    positions_m: Sequence[float],
    forces_n: Sequence[float],
    contact_points: Sequence[int],
    contact_positions_m: Sequence[Any],
    contact_forces_n: Sequence[Any],
    in_contact: Sequence[bool],
) -> bytes:
    """ttbi_interfaces/msg/WheelRailForces: a header and one WheelRailForce per wheel.

    The per-wheel arguments are parallel sequences of equal length (ValueError otherwise);
    ``contact_positions_m[i]`` / ``contact_forces_n[i]`` are float arrays (lists or 1-D numpy).
    ``contact_points`` are ints in 0..255 (the field is a uint8).
    """
    if type(positions_m) is np.ndarray:
        positions_m = positions_m.tolist()
    if type(forces_n) is np.ndarray:
        forces_n = forces_n.tolist()
    if type(contact_points) is np.ndarray:
        contact_points = contact_points.tolist()
    if type(in_contact) is np.ndarray:
        in_contact = in_contact.tolist()
    header = _header_frame(frame_id, 4)
    parts = [ENCAPSULATION_HEADER, _pack_stamp(sec, nanosec), header,
             _pack_u32(len(wheel_ids))]
    append = parts.append
    cache = _STRING_CACHE
    f8_bytes = _f8_bytes
    ndarray, f8 = np.ndarray, _F8
    off = (len(header) + 12) & 7  # offset (mod 8) of the first wheel
    for wid, x, f, cp, cpos, cfrc, touch in zip(
            wheel_ids, positions_m, forces_n, contact_points, contact_positions_m,
            contact_forces_n, in_contact, strict=True):
        s = cache.get((wid, off))
        if s is None:
            s = _string_then_f8(wid, off)
        if type(cpos) is list and type(cfrc) is list:
            # the twin's case (sample_messages.wheel_force_message): the wheel in one pack
            n1, n2 = len(cpos), len(cfrc)
            pack = _WHEEL_PACKERS.get((n1, n2)) or _wheel_packer(n1, n2)
            append(s)
            append(pack(x, f, cp, n1, *cpos, n2, *cfrc, touch))
            off = 1 if n2 else 5
            continue
        # inlined fast path of _f8_bytes for 1-D float64 arrays (the usual case)
        if type(cpos) is ndarray and cpos.dtype is f8 and len(cpos.shape) == 1:
            n1, b1 = len(cpos), cpos.tobytes()
        else:
            n1, b1 = f8_bytes(cpos)
        if type(cfrc) is ndarray and cfrc.dtype is f8 and len(cfrc.shape) == 1:
            n2, b2 = len(cfrc), cfrc.tobytes()
        else:
            n2, b2 = f8_bytes(cfrc)
        append(s)  # now at 8k: two float64, uint8, 3 padding, count at 8k+20
        append(_pack_wheel(x, f, cp, n1))
        if n1:
            append(b1)  # first element at 8k+24: no padding; ends at a multiple of 8
        if n2:
            append(_pack_u32_pad4(n2))
            append(b2)
            off = 1   # bool after the elements
        else:
            append(b"\x00\x00\x00\x00")
            off = 5   # bool right after the count (no padding for an empty sequence)
        append(b"\x01" if touch else b"\x00")
    return b"".join(parts)


# --------------------------------------------------------------------------------------------
# decoders
# --------------------------------------------------------------------------------------------

class CdrError(ValueError):
    """The bytes are not a CDR message of the expected type."""


_LE = {"stamp": struct.Struct("<iI"), "u32": struct.Struct("<I"), "d": struct.Struct("<d"),
       "3d": struct.Struct("<3d"), "2d": struct.Struct("<2d"), "f8": np.dtype("<f8")}
_BE = {"stamp": struct.Struct(">iI"), "u32": struct.Struct(">I"), "d": struct.Struct(">d"),
       "3d": struct.Struct(">3d"), "2d": struct.Struct(">2d"), "f8": np.dtype(">f8")}
#: Offset of Imu.linear_acceleration after the (8-aligned) end of its header: orientation 4
#: float64, its covariance 9, angular_velocity 3, its covariance 9.
_IMU_ACC_OFFSET = 8 * (4 + 9 + 3 + 9)


def _structs(data: bytes) -> dict:
    if len(data) < 12 or data[0] != 0:
        raise CdrError("not a CDR message (too short or unknown encapsulation)")
    kind = data[1]
    if kind == 1:
        return _LE
    if kind == 0:
        return _BE
    raise CdrError(f"unsupported CDR encapsulation 0x{data[0]:02x}{data[1]:02x}")


def _header(data: bytes, s: dict) -> tuple[float, int]:
    """(stamp in s, offset after header.frame_id) of a message starting with std_msgs/Header;
    offsets count from the end of the encapsulation header."""
    try:
        sec, nsec = s["stamp"].unpack_from(data, 4)
        (length,) = s["u32"].unpack_from(data, 12)
    except struct.error as exc:
        raise CdrError(f"truncated header: {exc}") from None
    end = 16 + length
    if length == 0 or end > len(data):
        raise CdrError("bad frame_id string length")
    return sec + nsec * 1e-9, end - 4


def _align(off: int, n: int) -> int:
    return off + (-off % n)


def stamp_ns(data: bytes) -> int | None:
    """The builtin_interfaces/Time a CDR message starts with (Header.stamp, Clock.clock), in ns;
    None if the bytes cannot hold one or it is negative or not normalised."""
    if len(data) < 12 or data[1] not in (0, 1):
        return None
    sec, nsec = (_LE if data[1] == 1 else _BE)["stamp"].unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec if sec >= 0 and nsec < 1_000_000_000 else None


def decode_frame_id(data: bytes) -> str:
    """header.frame_id of any message that starts with a std_msgs/Header."""
    _, end = _header(data, _structs(data))
    return data[16:end + 3].decode("utf-8", "replace")


def decode_stamp(data: bytes) -> float:
    """header.stamp (s) of any message that starts with a std_msgs/Header."""
    return _header(data, _structs(data))[0]


def decode_clock(data: bytes) -> float:
    """rosgraph_msgs/msg/Clock: the clock (s)."""
    if len(data) < 12:
        raise CdrError("truncated Clock")
    sec, nsec = _structs(data)["stamp"].unpack_from(data, 4)
    return sec + nsec * 1e-9


def decode_imu_linear_acceleration(data: bytes) -> tuple[float, float, float, float]:
    """sensor_msgs/msg/Imu: (stamp s, linear_acceleration x, y, z m/s^2)."""
    s = _structs(data)
    t, off = _header(data, s)
    pos = 4 + _align(off, 8) + _IMU_ACC_OFFSET
    if pos + 24 > len(data):
        raise CdrError("truncated Imu")
    return (t, *s["3d"].unpack_from(data, pos))


def decode_imu_z(data: bytes) -> tuple[float, float]:
    """sensor_msgs/msg/Imu: (stamp s, linear_acceleration.z m/s^2)."""
    s = _structs(data)
    t, off = _header(data, s)
    pos = 4 + _align(off, 8) + _IMU_ACC_OFFSET + 16
    if pos + 8 > len(data):
        raise CdrError("truncated Imu")
    return t, s["d"].unpack_from(data, pos)[0]


def decode_point(data: bytes) -> tuple[float, float, float, float]:
    """geometry_msgs/msg/PointStamped: (stamp s, point.x, point.y, point.z m)."""
    s = _structs(data)
    t, off = _header(data, s)
    pos = 4 + _align(off, 8)
    if pos + 24 > len(data):
        raise CdrError("truncated PointStamped")
    return (t, *s["3d"].unpack_from(data, pos))


def decode_point_stamped(data: bytes) -> tuple[float, float, float]:
    """geometry_msgs/msg/PointStamped: (stamp s, point.x m, point.z m)."""
    t, x, _, z = decode_point(data)
    return t, x, z


def _float64_sequence(data: bytes, off: int, s: dict, n: int) -> tuple[np.ndarray, int]:
    """A float64[] at offset ``off`` (after the encapsulation header): (values, offset after)."""
    off = _align(off, 4)
    (k,) = s["u32"].unpack_from(data, 4 + off)
    off += 4
    if not k:
        return np.empty(0), off
    off = _align(off, 8)
    if off + 8 * k > n:
        raise CdrError("float64[] runs past the end")
    values = np.frombuffer(data, dtype=s["f8"], count=k, offset=4 + off).astype(float)
    return values, off + 8 * k


def decode_interface_force(data: bytes) -> tuple[float, float, np.ndarray, np.ndarray]:
    """ttbi_interfaces/msg/InterfaceForce: (stamp s, total_force_n N, positions_m, forces_n)."""
    s = _structs(data)
    t, off = _header(data, s)
    n = len(data) - 4
    try:
        off = _align(off, 8)
        (total,) = s["d"].unpack_from(data, 4 + off)
        positions, off = _float64_sequence(data, off + 8, s, n)
        forces, off = _float64_sequence(data, off, s, n)
    except struct.error as exc:
        raise CdrError(f"truncated InterfaceForce: {exc}") from None
    return t, total, positions, forces


def decode_wheel_rail_forces(data: bytes, errors: str = "replace"):
    """ttbi_interfaces/msg/WheelRailForces: (stamp s, wheel ids, positions m, forces N, in_contact).

    The per-contact-point arrays are skipped. ``errors``: how a wheel_id that is not UTF-8 is
    decoded ('replace', or 'strict': CdrError).
    """
    s = _structs(data)
    t, off = _header(data, s)
    u32, d2 = s["u32"], s["2d"]
    n = len(data) - 4
    ids, xs, fs, touch = [], [], [], []
    try:
        off = _align(off, 4)
        (count,) = u32.unpack_from(data, 4 + off)
        off += 4
        if count > n // 24:
            raise CdrError(f"wheel count {count} does not fit in {n} bytes")
        for _ in range(count):
            off = _align(off, 4)
            (length,) = u32.unpack_from(data, 4 + off)
            if length == 0 or off + 4 + length > n:
                raise CdrError("bad wheel_id string")
            ids.append(data[4 + off + 4:4 + off + 3 + length].decode("utf-8", errors))
            off = _align(off + 4 + length, 8)
            x, f = d2.unpack_from(data, 4 + off)
            off += 17                                   # two float64 and uint8 contact_points
            for _arr in range(2):                       # contact_positions_m, contact_forces_n
                off = _align(off, 4)
                (k,) = u32.unpack_from(data, 4 + off)
                off += 4
                if k:
                    off = _align(off, 8) + 8 * k
                if off > n:
                    raise CdrError("float64[] runs past the end")
            if off >= n:
                raise CdrError("truncated in_contact")
            touch.append(data[4 + off] != 0)
            off += 1
            xs.append(x)
            fs.append(f)
    except struct.error as exc:
        raise CdrError(f"truncated WheelRailForces: {exc}") from None
    except UnicodeDecodeError as exc:
        raise CdrError(f"wheel_id is not UTF-8: {exc}") from None
    return t, ids, xs, fs, touch


#: Bytes after the header of the fixed-layout types the twin publishes most (little endian,
#: after std_msgs/Header and its alignment to 8): Imu 4 + 9 + 3 + 9 + 3 + 9 float64, PointStamped 3.
_FIXED_TAIL = {IMU_TYPE: 8 * 37, POINT_TYPE: 24}


def fixed_layout_ok(msg_type: str, data: bytes) -> bool:
    """True when ``data`` is certainly a whole message of ``msg_type`` in the layout every ROS 2
    writer uses for it (little-endian plain CDR; Clock, or a Header with a NUL-terminated UTF-8
    frame_id followed by the type's fixed-size fields); False means "not decided here"
    (the caller deserializes it). tests/test_exits.py checks it never accepts bytes that rclpy
    refuses."""
    if data[:4] != ENCAPSULATION_HEADER:
        return False
    if msg_type == CLOCK_TYPE:
        return len(data) == 12
    tail = _FIXED_TAIL.get(msg_type)
    if tail is None or len(data) < 17:
        return False
    (n,) = _LE["u32"].unpack_from(data, 12)
    if n < 1 or 16 + n > len(data) or data[15 + n] != 0:
        return False
    body = 12 + n
    body += -body % 8
    if len(data) != 4 + body + tail:
        return False
    try:
        data[16:15 + n].decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in data[16:15 + n]
