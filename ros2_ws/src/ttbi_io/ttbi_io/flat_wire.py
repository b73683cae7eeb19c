"""Raw fixed-layout bytes for the lockstep exchange: a flat message as one struct plus its arrays.

The lockstep transport (ttbi_io.lockstep) carries the very fields of the step services'
requests and responses (ttbi_interfaces VehicleStep, TrackBridgeStep), but not as rosidl
objects: building and serializing a TrackBridgeStep.Request took about 140 us a step, decoding
one on the other side as much again, against about 20 us for these bytes (BENCHMARKS.md).

A flat message type (primitive scalars, strings and sequences of primitives, as the step
services have) gets one layout, made from its rosidl field list (``get_fields_and_field_types``)
so that it cannot drift from the .srv file: a little-endian struct of every scalar in field
order followed by the length of every string and sequence, padded to 8 bytes; then each
sequence's values (float64, uint32, ...) and each string's UTF-8 bytes, each padded to 8 bytes.
:meth:`FlatLayout.new` makes a :class:`FlatMessage` with the fields' defaults, which the nodes'
and the proxies' code fill and read exactly as the rosidl objects (sequences come back as numpy
arrays).

On the wire every message is one std_msgs/UInt8MultiArray (its CDR: encapsulation header, an
empty layout, the uint8 sequence) whose data begins with the lockstep header (request number,
kind) and then the flat message, so ``ros2 topic echo`` still decodes what goes by.
"""

from __future__ import annotations

import struct

import numpy as np

_SCALARS = {"boolean": "?", "octet": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h",
            "uint32": "I", "int32": "i", "uint64": "Q", "int64": "q", "float": "f", "double": "d"}
_ARRAYS = {"boolean": np.bool_, "octet": np.uint8, "uint8": np.uint8, "int8": np.int8, "uint16": np.uint16,
           "int16": np.int16, "uint32": np.uint32, "int32": np.int32, "uint64": np.uint64, "int64": np.int64,
           "float": np.float32, "double": np.float64}
_ZEROS = b"\0" * 8

# The frame: CDR of a std_msgs/UInt8MultiArray (little-endian encapsulation 00 01 00 00; layout.dim
# empty, layout.data_offset 0; data length), then the lockstep header in the data.
_CDR_PREFIX = struct.Struct("<4sIII")
_ENCAPSULATION = b"\x00\x01\x00\x00"
_LOCKSTEP_HEADER = struct.Struct("<QB7x")        # request number, kind
FRAME_OVERHEAD = _CDR_PREFIX.size + _LOCKSTEP_HEADER.size     # bytes before the flat message

KIND_CALL = 1       # a request, answered with KIND_REPLY and the same request number
KIND_REPLY = 2
KIND_PING = 3       # answered with KIND_PONG: both directions of the topic pair are matched
KIND_PONG = 4


class WireError(ValueError):
    """Bytes that are not a lockstep frame of the expected layout."""


def frame(number: int, kind: int, payload: bytes = b"") -> bytes:
    """A lockstep frame: CDR prefix, lockstep header (request ``number``, ``kind``), payload."""
    data_length = _LOCKSTEP_HEADER.size + len(payload)
    return b"".join((_CDR_PREFIX.pack(_ENCAPSULATION, 0, 0, data_length), _LOCKSTEP_HEADER.pack(number, kind),
                     payload))


def unframe(data: bytes) -> tuple:
    """(request number, kind, offset of the payload, end of the payload) of a lockstep frame."""
    if len(data) < FRAME_OVERHEAD:
        raise WireError(f"a lockstep frame has at least {FRAME_OVERHEAD} bytes, got {len(data)}")
    encapsulation, n_dims, _offset, data_length = _CDR_PREFIX.unpack_from(data, 0)
    end = _CDR_PREFIX.size + data_length
    if encapsulation != _ENCAPSULATION or n_dims != 0 or end > len(data) or data_length < _LOCKSTEP_HEADER.size:
        raise WireError("not a lockstep frame (std_msgs/UInt8MultiArray, little-endian CDR, no layout)")
    number, kind = _LOCKSTEP_HEADER.unpack_from(data, _CDR_PREFIX.size)
    return number, kind, FRAME_OVERHEAD, end


class FlatMessage:
    """The fields of one flat message (a plain object: set and read them as attributes)."""

    def __repr__(self) -> str:
        return f"FlatMessage({vars(self)})"


class FlatLayout:
    """The byte layout of a flat rosidl message type (module doc)."""

    def __init__(self, msg_class):
        self.msg_class = msg_class
        self.scalars = []           # field names, in order
        self.sequences = []         # (field name, numpy dtype)
        self.strings = []           # field names
        formats = []
        for name, kind in msg_class.get_fields_and_field_types().items():
            if kind in _SCALARS:
                self.scalars.append(name)
                formats.append(_SCALARS[kind])
            elif kind.startswith("sequence<") and kind[9:-1] in _ARRAYS:
                self.sequences.append((name, np.dtype(_ARRAYS[kind[9:-1]]).newbyteorder("<")))
            elif kind == "string":
                self.strings.append(name)
            else:
                raise TypeError(f"{msg_class.__name__}.{name}: {kind} is not a flat field (primitive, string or "
                                "sequence of primitives)")
        fmt = "<" + "".join(formats) + "I" * (len(self.sequences) + len(self.strings))
        pad = -struct.calcsize(fmt) % 8
        self.header = struct.Struct(fmt + "x" * pad)
        defaults = msg_class()
        self._defaults = {name: getattr(defaults, name) for name in self.scalars}
        self._defaults.update({name: "" for name in self.strings})
        self._empty = {name: np.zeros(0, dtype) for name, dtype in self.sequences}

    def new(self) -> FlatMessage:
        """A message with every field at its default (0, False, "", empty arrays)."""
        message = FlatMessage()
        message.__dict__.update(self._defaults)
        for name, empty in self._empty.items():
            setattr(message, name, empty)
        return message

    def encode(self, message) -> bytes:
        """The bytes of ``message`` (any object with the fields as attributes: a FlatMessage or
        the rosidl message itself)."""
        counts = []
        blobs = []
        for name, dtype in self.sequences:
            value = getattr(message, name)
            if type(value) is not np.ndarray or value.dtype != dtype:
                value = np.asarray(value, dtype)       # array.array, list: no copy where the type fits
            counts.append(value.size)
            blobs.append(value.tobytes())
        for name in self.strings:
            text = getattr(message, name).encode()
            counts.append(len(text))
            blobs.append(text)
        parts = [self.header.pack(*[getattr(message, name) for name in self.scalars], *counts)]
        for raw in blobs:
            if raw:
                parts.append(raw)
                if len(raw) % 8:
                    parts.append(_ZEROS[:-len(raw) % 8])
        return b"".join(parts)

    def decode(self, data, offset: int = 0, end: int | None = None) -> FlatMessage:
        """The message at ``offset`` of ``data`` (bytes or bytearray; with a bytearray the arrays
        are writable views of it). A layout that does not fit the bytes is a WireError."""
        end = len(data) if end is None else end
        try:
            values = self.header.unpack_from(data, offset)
        except struct.error as exc:
            raise WireError(f"{self.msg_class.__name__}: {exc}") from None
        message = FlatMessage()
        n = len(self.scalars)
        message.__dict__.update(zip(self.scalars, values[:n]))
        position = offset + self.header.size
        counts = values[n:]
        empty = self._empty             # shared by the messages: a field is replaced, never filled
        for (name, dtype), count in zip(self.sequences, counts):
            if count == 0:
                setattr(message, name, empty[name])
                continue
            size = count * dtype.itemsize
            if position + size > end:
                raise WireError(f"{self.msg_class.__name__}.{name}: {count} values do not fit the message")
            setattr(message, name, np.frombuffer(data, dtype, count, position))
            position += size + (-size % 8)
        for name, count in zip(self.strings, counts[len(self.sequences):]):
            if position + count > end:
                raise WireError(f"{self.msg_class.__name__}.{name}: {count} bytes do not fit the message")
            setattr(message, name, bytes(data[position:position + count]).decode(errors="replace"))
            position += count + (-count % 8)
        return message
