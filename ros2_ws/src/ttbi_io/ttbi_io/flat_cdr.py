"""CDR of flat message types, made from their rosidl field list: the lockstep exchange's encoder.

The lockstep transport (ttbi_io.lockstep) publishes the step services' own request and response
types (ttbi_interfaces/srv/VehicleStep_Request, ..._Response, TrackBridgeStep_*) on its topics,
serialized here rather than by rosidl: the four messages of one step, encoded and decoded, took
49 us here against 132 us for the rosidl objects built from the same numpy arrays, serialized,
deserialized and turned back into numpy arrays (``python -m ttbi_io.cdr_benchmark``,
BENCHMARKS.md). The bytes are plain CDR as every ROS 2 reader
takes them (rclpy's ``deserialize_message``, rosbags, Foxglove; tests/test_lockstep.py holds
the encoder and the decoder to rclpy's serializer both ways, field by field).

A flat message type has primitive scalars, strings and unbounded sequences of primitives (the
step services do). Its layout is made once from ``get_fields_and_field_types()``, so that it
cannot drift from the .srv file. CDR (XCDR1, little endian: the encapsulation header
``00 01 00 00``, then the fields in order, each primitive aligned to its own size counted from
the end of that header; a sequence or string is a uint32 count aligned to 4, then its elements,
aligned to their size when there are any; a string's count includes its NUL) puts the fields at
offsets that depend on the lengths of the sequences before them, but only through the offset
modulo 8; the message ends padded with zeros to whole 4-byte words, as Fast DDS sends it (so a
recorder gets these very bytes; rclpy's serialize_message leaves them off). So the fields are cut
into segments, each the scalars up to the next sequence or string plus that one's count, and each
segment gets one ``struct.Struct`` per starting offset modulo 8, padding included: a message is
one pack (or unpack) per segment and one ``tobytes`` (or ``numpy.frombuffer``) per sequence.
Padding is written as zeros and never read.

:meth:`CdrLayout.new` makes a :class:`FlatMessage` with the fields' defaults, which the nodes'
and the proxies' code fill and read exactly as the rosidl objects (sequences come back as numpy
arrays, views of the bytes decoded).
"""

from __future__ import annotations

import struct

import numpy as np

from .cdr import ENCAPSULATION_HEADER, CdrError

_SCALARS = {"boolean": "?", "octet": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h",
            "uint32": "I", "int32": "i", "uint64": "Q", "int64": "q", "float": "f", "double": "d"}
_ARRAYS = {"boolean": np.bool_, "octet": np.uint8, "uint8": np.uint8, "int8": np.int8, "uint16": np.uint16,
           "int16": np.int16, "uint32": np.uint32, "int32": np.int32, "uint64": np.uint64, "int64": np.int64,
           "float": np.float32, "double": np.float64}
_ZEROS = b"\0" * 8
_HEADER_SIZE = len(ENCAPSULATION_HEADER)

_SEQUENCE, _STRING, _END = 1, 2, 3


class FlatMessage:
    """The fields of one flat message (a plain object: set and read them as attributes)."""

    def __repr__(self) -> str:
        return f"FlatMessage({vars(self)})"


def _packed(start: int, formats: list, with_count: bool) -> tuple:
    """The Struct of scalars of ``formats`` (then a uint32 count) starting at an offset of
    ``start`` modulo 8, each aligned to its size: (Struct, offset modulo 8 after it)."""
    offset = start
    layout = "<"
    for code in formats + (["I"] if with_count else []):
        size = struct.calcsize(code)
        pad = -offset % size
        layout += "x" * pad + code
        offset += pad + size
    return struct.Struct(layout), offset % 8


class _Segment:
    """Scalars up to the next sequence or string, and that one's count (module doc)."""

    def __init__(self, scalars: list, formats: list, kind: int, name: str | None = None, dtype=None):
        self.scalars = scalars
        self.kind = kind
        self.name = name
        self.dtype = dtype
        self.itemsize = dtype.itemsize if dtype is not None else 1
        # [start offset modulo 8] -> (Struct, offset modulo 8 after it)
        self.heads = [_packed(start, formats, kind != _END) for start in range(8)]


class CdrLayout:
    """The CDR layout of a flat rosidl message type (module doc)."""

    def __init__(self, msg_class):
        self.msg_class = msg_class
        self.type_name = msg_class.__name__
        self.segments = []
        scalars, formats = [], []
        self.sequences = {}             # field name -> numpy dtype
        for name, kind in msg_class.get_fields_and_field_types().items():
            if kind in _SCALARS:
                scalars.append(name)
                formats.append(_SCALARS[kind])
                continue
            if kind.startswith("sequence<") and kind[9:-1] in _ARRAYS:
                dtype = np.dtype(_ARRAYS[kind[9:-1]]).newbyteorder("<")
                self.segments.append(_Segment(scalars, formats, _SEQUENCE, name, dtype))
                self.sequences[name] = dtype
            elif kind == "string":
                self.segments.append(_Segment(scalars, formats, _STRING, name))
            else:
                raise TypeError(f"{self.type_name}.{name}: {kind} is not a flat field (primitive, string or "
                                "unbounded sequence of primitives)")
            scalars, formats = [], []
        self.segments.append(_Segment(scalars, formats, _END))
        defaults = msg_class()
        self._defaults = {name: getattr(defaults, name) for segment in self.segments for name in segment.scalars}
        self._defaults.update({s.name: "" for s in self.segments if s.kind == _STRING})
        self._empty = {name: np.zeros(0, dtype) for name, dtype in self.sequences.items()}
        # The segments as plain tuples for the loops of encode and decode (attribute look-ups cost).
        self._plan = [(sg.scalars, sg.kind, sg.name, sg.dtype, sg.itemsize, [(h.pack, after) for h, after in sg.heads])
                      for sg in self.segments]
        self._unpack_plan = [(sg.scalars, sg.kind, sg.name, sg.dtype, sg.itemsize,
                              [(h.unpack_from, h.size) for h, _ in sg.heads]) for sg in self.segments]

    def new(self) -> FlatMessage:
        """A message with every field at its default (0, False, "", empty arrays)."""
        message = FlatMessage()
        message.__dict__.update(self._defaults)
        message.__dict__.update(self._empty)
        return message

    def encode(self, message) -> bytes:
        """The CDR bytes (encapsulation header first) of ``message``: any object with the fields
        as attributes, a FlatMessage or the rosidl message itself. A value out of its field's
        range is a struct.error."""
        parts = [ENCAPSULATION_HEADER]
        append = parts.append
        offset = 0                      # modulo 8, from the end of the encapsulation header
        for scalars, kind, name, dtype, itemsize, heads in self._plan:
            pack, after = heads[offset]
            values = [getattr(message, field) for field in scalars]
            if kind == _SEQUENCE:
                value = getattr(message, name)
                if type(value) is not np.ndarray or value.dtype != dtype:
                    value = np.asarray(value, dtype)     # array.array, list: no copy where the type fits
                count = value.size
                append(pack(*values, count))
                if count:
                    pad = -after % itemsize
                    if pad:
                        append(_ZEROS[:pad])
                    append(value.tobytes())
                    offset = (after + pad + count * itemsize) & 7
                else:
                    offset = after
            elif kind == _STRING:
                text = getattr(message, name).encode()
                append(pack(*values, len(text) + 1))
                append(text + b"\0")
                offset = (after + len(text) + 1) & 7
            else:
                append(pack(*values))
                if after & 3:           # whole 4-byte words, as Fast DDS pads what it sends
                    append(_ZEROS[:-after & 3])
        return b"".join(parts)

    def decode(self, data) -> FlatMessage:
        """The message of CDR bytes ``data`` (bytes or bytearray; with a bytearray the arrays are
        writable views of it). Bytes that are not a little-endian CDR message of this type are a
        CdrError naming the type and the field."""
        if data[:_HEADER_SIZE] != ENCAPSULATION_HEADER:
            raise CdrError(f"{self.type_name}: not little-endian plain CDR (encapsulation "
                           f"{bytes(data[:_HEADER_SIZE]).hex()}, expected {ENCAPSULATION_HEADER.hex()})")
        message = FlatMessage()
        fields = message.__dict__
        size = len(data)
        position = _HEADER_SIZE
        empty = self._empty             # shared by the messages: a field is replaced, never filled
        for scalars, kind, name, dtype, itemsize, heads in self._unpack_plan:
            unpack, head_size = heads[(position - _HEADER_SIZE) & 7]
            try:
                values = unpack(data, position)
            except struct.error:
                raise CdrError(f"{self.type_name}: the bytes end before {name or scalars[-1]}") from None
            if scalars:
                fields.update(zip(scalars, values))
            position += head_size
            if kind == _SEQUENCE:
                count = values[-1]
                if count == 0:
                    fields[name] = empty[name]
                    continue
                position += -(position - _HEADER_SIZE) % itemsize
                end = position + count * itemsize
                if end > size:
                    raise CdrError(f"{self.type_name}.{name}: {count} values do not fit the message")
                fields[name] = np.frombuffer(data, dtype, count, position)
                position = end
            elif kind == _STRING:
                count = values[-1]
                end = position + count
                if count == 0 or end > size:
                    raise CdrError(f"{self.type_name}.{name}: a string of {count} bytes (with its NUL) "
                                   "does not fit the message")
                fields[name] = bytes(data[position:end - 1]).decode(errors="replace")
                position = end
        return message
