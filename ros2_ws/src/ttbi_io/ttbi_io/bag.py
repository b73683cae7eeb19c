"""Write ROS 2 bags: rosbag2 folder layout, MCAP storage, CDR-encoded messages.

A bag is a folder ``<name>/`` holding ``metadata.yaml`` (rosbag2 metadata version 9, as ROS 2
Jazzy writes it) and one MCAP file ``<name>_0.mcap`` (profile ``ros2``, chunked, zstd or lz4
compressed chunks or none). Each channel carries the full ``ros2msg`` schema of its type: the
``.msg`` text followed by every dependency, each after a line of 80 ``=`` and a ``MSG: pkg/Name``
line, in the order ``ros2 bag record`` writes them. Such bags are read by the ``rosbags`` and
``mcap`` / ``mcap_ros2`` readers, by ``ros2 bag``, by Foxglove and by ttbi_io.bag_reader.
metadata.yaml is written by ttbi_io.bag_metadata, the crash-safe checkpoints by
ttbi_io.mcap_checkpoint.

Neither rclpy nor a colcon build is needed: messages are encoded with ``mcap_ros2``'s dynamic CDR
serializer built from the schema text, and the ``.msg`` files are looked up (see
:func:`message_definition_search_path`) in

1. ``share/<pkg>/msg/`` of every prefix in ``AMENT_PREFIX_PATH``,
2. ``share/<pkg>/msg/`` under the running interpreter's ``sys.prefix`` (the venv holding the
   ROS 2 wheels),
3. the work tree's ``ros2_ws/src/<pkg>/msg/`` (found from this file's resolved path), so the
   in-process simulator can write ``ttbi_interfaces`` messages without sourcing anything.

Example::

    from ttbi_io.bag import Rosbag2Writer, time_from_ns

    with Rosbag2Writer("runs/demo/bag", compression="zstd") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.write("/clock", {"clock": time_from_ns(t_ns)}, log_time_ns=t_ns)
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Callable

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from .bag_metadata import (bag_information, custom_data_strings, dump_yaml, set_bag_custom_data,  # noqa: F401
                           write_metadata_file)
from .constants import BAG_WRITER_LIBRARY, DEFAULT_QOS_PROFILE, SENSOR_QOS_PROFILE  # noqa: F401 - API
from .mcap_checkpoint import CommitStream, checkpoint, chunk_count, writer_state
from .msg_definitions import (DEFINITION_SEPARATOR, BagError, MessageDefinitionNotFoundError,  # noqa: F401
                              _split_type, find_message_definition, find_type_hash,
                              message_definition_search_path, normalize_type_name)

try:  # the dynamic CDR encoder of mcap-ros2-support (the same one mcap_ros2.writer uses)
    from mcap_ros2._dynamic import serialize_dynamic
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "ttbi_io.bag needs the 'mcap-ros2-support' package (pip install -r requirements.txt)"
    ) from exc

__all__ = [
    "BagError",
    "DEFAULT_QOS_PROFILE",
    "SENSOR_QOS_PROFILE",
    "MessageDefinitionNotFoundError",
    "Rosbag2Writer",
    "find_message_definition",
    "find_type_hash",
    "message_definition_search_path",
    "set_bag_custom_data",
    "time_from_ns",
]

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    None: CompressionType.NONE,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
}



def time_from_ns(ns: int) -> dict[str, int]:
    """``builtin_interfaces/Time`` dict for a time in integer nanoseconds (>= 0)."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f"time must be >= 0 ns, got {ns}")
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


# --------------------------------------------------------------------------------------------
# message checking: dicts -> plain Python values the dynamic encoder accepts
# --------------------------------------------------------------------------------------------

class _Field:
    __slots__ = ("name", "nested", "is_array", "array_size")

    def __init__(self, name: str, nested: str | None, is_array: bool, array_size: int | None):
        self.name = name
        self.nested = nested  # 'pkg/Name' of a complex type, None for a primitive
        self.is_array = is_array
        self.array_size = array_size  # fixed size, or None


def _parse_schema_fields(root_type: str, schema_text: str) -> dict[str, dict[str, _Field]]:
    """Field tables, keyed by 'pkg/Name', for every type in a ros2msg schema text."""
    from mcap_ros2._vendor.rosidl_adapter.parser import parse_message_string

    tables: dict[str, dict[str, _Field]] = {}
    current = root_type
    sections = re.split(r"^={3,}$", schema_text, flags=re.MULTILINE)
    for section in sections:
        section = section.strip()
        match = re.match(r"^MSG:\s+(\S+)$", section, flags=re.MULTILINE)
        if match:
            current = match.group(1)
            section = re.sub(r"^MSG:\s+(\S+)$", "", section, flags=re.MULTILINE)
        pkg, name = _split_type(current)
        spec = parse_message_string(pkg, name, section)
        table = {}
        for field in spec.fields:
            ftype = field.type
            nested = None if ftype.is_primitive_type() else f"{ftype.pkg_name}/{ftype.type}"
            fixed = ftype.array_size if ftype.is_array and not ftype.is_upper_bound else None
            table[field.name] = _Field(field.name, nested, bool(ftype.is_array), fixed)
        tables[f"{pkg}/{name}"] = table
    return tables


def _plain(value: Any) -> Any:
    """numpy scalars -> Python scalars; everything else unchanged."""
    item = getattr(value, "item", None)
    if item is not None and getattr(value, "shape", None) == ():
        return item()
    return value


def _check_message(
    value: Any, type_name: str, tables: dict[str, dict[str, _Field]], where: str
) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise TypeError(f"{where}: expected a dict for {type_name}, got {type(value).__name__}")
    table = tables[type_name]
    out: dict[str, Any] = {}
    for key, item in value.items():
        field = table.get(key)
        if field is None:
            known = ", ".join(table) or "(none)"
            raise KeyError(f"{where}: {type_name} has no field {key!r} (fields: {known})")
        path = f"{where}.{key}"
        if field.is_array:
            if hasattr(item, "tolist") and not isinstance(item, (bytes, bytearray)):
                item = item.tolist()  # numpy array
            elif isinstance(item, (tuple, range)):
                item = list(item)
            if field.nested is not None:
                if not isinstance(item, list):
                    raise TypeError(f"{path}: expected a list of {field.nested}")
                item = [
                    _check_message(v, field.nested, tables, f"{path}[{i}]")
                    for i, v in enumerate(item)
                ]
            elif not isinstance(item, (list, bytes, bytearray)):
                raise TypeError(f"{path}: expected a sequence, got {type(item).__name__}")
            elif isinstance(item, list):
                item = [_plain(v) for v in item]
            if field.array_size is not None and len(item) != field.array_size:
                raise ValueError(
                    f"{path}: fixed-size array of {field.array_size} elements, got {len(item)}"
                )
            if isinstance(item, bytearray):
                item = bytes(item)
        elif field.nested is not None:
            item = _check_message(item, field.nested, tables, path)
        else:
            item = _plain(item)
        out[key] = item
    return out


# --------------------------------------------------------------------------------------------
# the writer
# --------------------------------------------------------------------------------------------

class _Topic:
    __slots__ = ("name", "msg_type", "channel_id", "qos", "type_hash", "count", "encoder",
                 "tables")

    def __init__(self, name, msg_type, channel_id, qos, type_hash, encoder, tables):
        self.name = name
        self.msg_type = msg_type
        self.channel_id = channel_id
        self.qos = qos
        self.type_hash = type_hash
        self.encoder = encoder
        self.tables = tables
        self.count = 0


class Rosbag2Writer:
    """Writes one rosbag2 bag (MCAP storage, CDR messages) into a new folder.

    ``folder`` is created; it must not exist or be empty, unless ``overwrite`` is true, in which
    case an earlier bag in it (metadata.yaml and .mcap files) is removed first (any other file in
    it is refused, so a wrong path never costs data). ``compression`` is the MCAP chunk
    compression: 'zstd' (default), 'lz4' or None. metadata.yaml is written at once (no
    messages), after each add_topic(), and with the final numbers by close().

    ``crash_safe``: the MCAP file is written in checkpoints (ttbi_io.mcap_checkpoint): at
    :meth:`checkpoint` and whenever a chunk is full, the chunks so far are written with a summary
    and footer, so that the file on disk is a whole, indexed MCAP file that every reader (rosbags,
    mcap, Foxglove) opens even if the process is killed; close() finalises it as usual. Without
    it, a killed writer leaves a file without summary and footer.
    """

    def __init__(
        self,
        folder: str | os.PathLike[str],
        *,
        compression: str | None = "zstd",
        chunk_size_bytes: int = 1_048_576,
        overwrite: bool = False,
        crash_safe: bool = False,
    ) -> None:
        key = compression.lower() if isinstance(compression, str) else compression
        if key not in _COMPRESSION:
            raise ValueError(f"compression must be 'zstd', 'lz4' or None, got {compression!r}")
        if int(chunk_size_bytes) <= 0:
            raise ValueError(f"chunk_size_bytes must be > 0, got {chunk_size_bytes}")
        self.folder = Path(folder)
        self._prepare_folder(overwrite)
        self.compression = None if _COMPRESSION[key] is CompressionType.NONE else key
        self.mcap_path = self.folder / f"{self.folder.name}_0.mcap"
        self.metadata_path = self.folder / "metadata.yaml"
        self._topics: dict[str, _Topic] = {}
        self._schema_ids: dict[str, int] = {}
        self._encoders: dict[str, tuple[Callable[[Any], bytes], dict]] = {}
        self._definitions: dict[str, str] = {}
        self._message_count = 0
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._closed = False
        self._metadata_stale = False
        self._custom_data: dict[str, str] = {}
        self.crash_safe = bool(crash_safe)
        self._chunks_seen = 0
        self._flushed_count = 0
        self._stream = CommitStream(self.mcap_path) if self.crash_safe \
            else open(self.mcap_path, "wb")  # noqa: SIM115 - closed in close()
        try:
            import mcap

            library = f"{BAG_WRITER_LIBRARY} (mcap-python {getattr(mcap, '__version__', '?')})"
            self._mcap = McapWriter(
                self._stream,
                chunk_size=int(chunk_size_bytes),
                compression=_COMPRESSION[key],
            )
            self._mcap.start(profile="ros2", library=library)
            self._mcap_state = writer_state(self._mcap) if self.crash_safe else None
            self._write_metadata()
            if self.crash_safe:
                self.checkpoint()
        except BaseException:
            self._stream.close()
            raise

    # -- folder ---------------------------------------------------------------------------
    def _prepare_folder(self, overwrite: bool) -> None:
        folder = self.folder
        if folder.exists() and not folder.is_dir():
            raise FileExistsError(f"bag path {folder} exists and is not a folder")
        if folder.is_dir():
            entries = sorted(folder.iterdir())
            if entries and not overwrite:
                raise FileExistsError(
                    f"bag folder {folder} exists and is not empty ({len(entries)} entries, e.g. "
                    f"{entries[0].name!r}): choose a new folder or pass overwrite=True"
                )
            if entries:
                bag_files = [e for e in entries if e.is_file() and (
                    e.name == "metadata.yaml" or e.suffix == ".mcap" or e.name.endswith(".tmp"))]
                others = [e.name for e in entries if e not in bag_files]
                if others:
                    raise FileExistsError(
                        f"refusing to overwrite {folder}: it holds files that are not part of a "
                        f"bag: {', '.join(others[:5])}"
                    )
                for entry in bag_files:
                    entry.unlink()
        folder.mkdir(parents=True, exist_ok=True)

    # -- topics ---------------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        msg_type: str,
        *,
        offered_qos_profiles: list[Mapping[str, Any]] | None = None,
        definition: str | None = None,
    ) -> None:
        """Declare a topic and its type ('pkg/msg/Name'); must come before writing to it.
        ``definition``: the type's ros2msg schema text (e.g. copied from another bag) instead of
        the .msg files found on this machine.

        Declaring the same topic again with the same type does nothing; with another type is an
        error. ``offered_qos_profiles`` (rosbag2 v9 dicts) defaults to [DEFAULT_QOS_PROFILE].
        """
        self._check_open()
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ValueError(f"topic must be an absolute ROS name like '/clock', got {topic!r}")
        full_type = normalize_type_name(msg_type)
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.msg_type != full_type:
                raise BagError(
                    f"topic {topic} was added with type {existing.msg_type}, not {full_type}"
                )
            return
        if definition is not None and full_type not in self._definitions:
            self._definitions[full_type] = definition
        definition = self._definition(full_type)
        schema_id = self._schema_ids.get(full_type)
        if schema_id is None:
            schema_id = self._mcap.register_schema(full_type, "ros2msg", definition.encode())
            self._schema_ids[full_type] = schema_id
        encoder, tables = self._encoder(full_type, definition)
        qos = [dict(p) for p in (offered_qos_profiles
                                 if offered_qos_profiles is not None else [DEFAULT_QOS_PROFILE])]
        type_hash = find_type_hash(full_type, definition)
        channel_id = self._mcap.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={
                "offered_qos_profiles": dump_yaml(qos).rstrip("\n") if qos else "",
                "topic_type_hash": type_hash,
            },
        )
        self._topics[topic] = _Topic(topic, full_type, channel_id, qos, type_hash, encoder, tables)
        self._metadata_stale = True   # rewritten before the next message (see write_serialized)

    def _definition(self, full_type: str) -> str:
        text = self._definitions.get(full_type)
        if text is None:
            text = find_message_definition(full_type)
            self._definitions[full_type] = text
        return text

    def _encoder(self, full_type: str, definition: str):
        cached = self._encoders.get(full_type)
        if cached is None:
            encoders = serialize_dynamic(full_type, definition)
            tables = _parse_schema_fields(full_type, definition)
            cached = (encoders[full_type], tables)
            self._encoders[full_type] = cached
        return cached

    # -- messages -------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        message: Mapping[str, Any],
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Encode ``message`` (a nested dict of the type's fields; missing fields are zero /
        empty, unknown fields are an error; numpy arrays and scalars are accepted) to CDR and
        write it. ``log_time_ns`` is the receive time (rosbag2's timestamp), integer ns."""
        info = self._topic(topic)
        short = "/".join(_split_type(info.msg_type))
        checked = _check_message(message, short, info.tables, f"{topic} message")
        try:
            data = info.encoder(checked)
        except Exception as exc:
            raise BagError(f"could not encode a {info.msg_type} message for {topic}: {exc}") \
                from exc
        self.write_serialized(topic, data, log_time_ns, publish_time_ns)

    def write_serialized(
        self,
        topic: str,
        cdr_bytes: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Write an already CDR-encoded message (e.g. from a raw=True subscription)."""
        self._write_records([(topic, cdr_bytes)], log_time_ns, publish_time_ns)

    def write_serialized_many(self, messages: Sequence[tuple[str, bytes]], log_time_ns: int) -> None:
        """Write several already CDR-encoded messages (topic, bytes) that share one timestamp
        (log and publish time), e.g. all sensors of one sample: the same records as one
        :meth:`write_serialized` per message, with the checks made once."""
        self._write_records(messages, log_time_ns, None)

    def _write_records(self, messages: Sequence[tuple[str, bytes]], log_time_ns: int,
                       publish_time_ns: int | None) -> None:
        """The records of messages (topic, CDR bytes) with one log and publish time."""
        self._check_open()
        infos = [self._topic(topic) for topic, _ in messages]
        if self._metadata_stale:
            # Topics declared since the last metadata.yaml: list them before their first
            # message, so that a bag cut short still names every topic it holds.
            self._write_committed_metadata()
        log_time = _time_ns(log_time_ns, "log_time_ns")
        publish_time = log_time if publish_time_ns is None else _time_ns(publish_time_ns,
                                                                         "publish_time_ns")
        add = self._mcap.add_message
        for info, (_, cdr_bytes) in zip(infos, messages):
            add(channel_id=info.channel_id, log_time=log_time, data=bytes(cdr_bytes), publish_time=publish_time,
                sequence=info.count)
            info.count += 1
        if infos:
            self._message_count += len(infos)
            self._start_ns = log_time if self._start_ns is None else min(self._start_ns, log_time)
            self._end_ns = log_time if self._end_ns is None else max(self._end_ns, log_time)
        if self.crash_safe and chunk_count(self._mcap_state) != self._chunks_seen:
            # a full chunk went out: make the file whole again (metadata.yaml waits for the next
            # checkpoint(): rewriting it costs far more than the MCAP summary)
            self.checkpoint(metadata=False)

    def _topic(self, topic: str) -> _Topic:
        self._check_open()
        info = self._topics.get(topic)
        if info is None:
            raise BagError(f"topic {topic!r} was not added: call add_topic({topic!r}, type) first")
        return info

    def add_mcap_metadata(self, name: str, values: Mapping[str, Any], *, write_now: bool = False) -> None:
        """An MCAP metadata record (string key/values), written outside any chunk; with
        ``write_now`` it is on disk at once (a :meth:`checkpoint` follows)."""
        self._check_open()
        self._mcap.add_metadata(name, {str(k): str(v) for k, v in values.items()})
        if write_now:
            self.checkpoint()

    def set_custom_data(self, values: Mapping[str, Any]) -> None:
        """Key/values for metadata.yaml ``custom_data`` (rosbag2 v9: a map of strings; values
        that are not strings are stored as compact YAML, e.g. ``[4.78, 19.1]``); written with the
        next metadata.yaml (at once here)."""
        self._check_open()
        self._custom_data.update(custom_data_strings(values))
        self._write_committed_metadata()

    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic (in the order the topics were added)."""
        return {name: t.count for name, t in self._topics.items()}

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type ('pkg/msg/Name')."""
        return {name: t.msg_type for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far, all topics."""
        return self._message_count

    # -- flushing and closing ------------------------------------------------------------
    def flush(self) -> bool:
        """Write everything written so far to the file in complete chunks and rewrite
        metadata.yaml; False (and nothing done) if no message came since the last flush.

        With ``crash_safe`` the file is then a whole MCAP file with summary and footer
        (:meth:`checkpoint`), readable by rosbags and mcap after a kill. The recorder calls it
        every ``--flush-period``."""
        if self._closed or self._message_count == self._flushed_count:
            return False
        self.checkpoint()
        if not self.crash_safe:
            self._write_metadata()
        self._flushed_count = self._message_count
        return True

    def checkpoint(self, metadata: bool = True) -> None:
        """Write the open chunk out; with ``crash_safe`` also a summary and footer after it, so
        that the file is a whole MCAP file up to here, and (``metadata``) metadata.yaml with its
        counts."""
        self._check_open()
        if self.crash_safe:
            checkpoint(self._mcap, self._stream)
            self._chunks_seen = chunk_count(self._mcap_state)
            if metadata:
                self._write_metadata()
        else:
            self._mcap.flush()

    def close(self) -> None:
        """Finish the MCAP file (summary and indexes) and write the final metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        try:
            info = self._bag_information()
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info)})
            self._mcap.finish()
        finally:
            self._stream.close()
        self._write_metadata()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "Rosbag2Writer":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.folder} is closed")

    # -- metadata -------------------------------------------------------------------------
    def _bag_information(self) -> dict[str, Any]:
        return bag_information(self._topics.values(), self.mcap_path.name, self._message_count,
                               self._start_ns, self._end_ns, self._custom_data)

    def _write_metadata(self) -> None:
        self._metadata_stale = False
        write_metadata_file(self.metadata_path, self._bag_information())

    def _write_committed_metadata(self) -> None:
        """metadata.yaml between checkpoints. With ``crash_safe`` through :meth:`checkpoint`, so
        that its counts never run ahead of the messages in the file: counts that included the
        open chunk's messages would claim more than a reader finds in a bag killed before the
        next checkpoint."""
        if self.crash_safe:
            self.checkpoint()
        else:
            self._write_metadata()


def _time_ns(value: Any, what: str) -> int:
    if isinstance(value, float):
        if not math.isfinite(value) or value != int(value):
            raise ValueError(f"{what} must be integer nanoseconds, got {value!r}")
    try:
        ns = int(value)
    except (TypeError, ValueError):
        raise TypeError(f"{what} must be integer nanoseconds, got {value!r}") from None
    if ns < 0 or ns >= 2**63:
        raise ValueError(f"{what} out of range for a bag timestamp: {ns}")
    return ns
