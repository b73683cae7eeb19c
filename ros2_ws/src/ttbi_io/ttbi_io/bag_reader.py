"""Read ROS 2 MCAP bags: a rosbag2 folder (metadata.yaml + .mcap files) or a bare .mcap file.

No ROS import. Built on mcap's record reader (``mcap.stream_reader.StreamReader``, which reads a
file record by record and does not need a summary or footer), so a bag without a summary section
or footer, as other recorders leave it after kill -9, is read up to its last complete chunk; a
bag of the project's recorder killed before it finalised the bag (a whole file up to its last
checkpoint: ttbi_io.mcap_checkpoint, recognised by its writer's name in the header and no
'rosbag2' metadata record) is read and reported as not finalised; one that ends inside a record
is *truncated* and refused (:class:`TruncatedBagError`) unless ``recover=True``, which keeps
everything before the broken record. Chunk CRCs are checked.

:func:`open_bag` reads every file once, for the topics, counts, times and problems; the messages
are not kept: :meth:`Bag.messages` reads the files again and yields them in log-time order (file
order for equal log times), holding only the messages of chunks whose time ranges overlap::

    bag = open_bag("runs/demo/bag")            # folder, or the .mcap file itself
    for m in bag.messages(["/ttbi/bridge/accel/*"]):
        m.topic, m.log_time, m.publish_time, m.data  # CDR bytes as recorded

Topic patterns (here and in the tools): exact names, or shell-style patterns where ``*`` matches
within one name level and ``**`` across levels ('/ttbi/**' = everything under /ttbi).
"""

from __future__ import annotations

import heapq
import itertools
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import yaml
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .constants import BAG_WRITER_LIBRARY

__all__ = [
    "Bag", "BagMessage", "BagReadError", "BagNotFoundError", "NotAnMcapError", "TruncatedBagError",
    "CorruptBagError", "UnknownTopicError", "TopicInfo", "match_topics", "open_bag", "topic_pattern",
]

MCAP_MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
#: The header 'library' of files written by ttbi_io.bag, which writes a 'rosbag2' metadata
#: record only when it finalises a file.
_CHECKPOINTING_WRITER = BAG_WRITER_LIBRARY
_RECORD_HEADER = struct.Struct("<BQ")


class BagReadError(Exception):
    """A bag cannot be read as asked; the message names the file and the problem."""


class BagNotFoundError(BagReadError):
    pass


class NotAnMcapError(BagReadError):
    pass


class TruncatedBagError(BagReadError):
    pass


class CorruptBagError(BagReadError):
    pass


class UnknownTopicError(BagReadError):
    pass


@dataclass
class TopicInfo:
    name: str
    type: str                       # 'pkg/msg/Name' (a service's request or response: 'pkg/srv/Name_Request')
    count: int = 0
    schema: str = ""                # ros2msg text (with dependencies)
    schema_encoding: str = ""
    message_encoding: str = ""
    offered_qos_profiles: list = field(default_factory=list)   # rosbag2 dicts (may be empty)
    type_hash: str = ""


@dataclass
class BagMessage:
    topic: str
    log_time: int                   # ns (rosbag2: receive time)
    publish_time: int               # ns
    data: bytes                     # CDR, as recorded
    sequence: int = 0


@dataclass
class _FileScan:
    """What reading one file found: where to stop reading it again, and how it ended."""

    path: Path
    records: int = 0                # top-level records readable (reading stops after them)
    footer: bool = False
    library: str = ""
    metadata_names: set = field(default_factory=set)
    problem: str | None = None      # why reading stopped early (None: clean)
    kind: type | None = None        # TruncatedBagError or CorruptBagError
    messages: int = 0
    unit_sizes: list = field(default_factory=list)   # messages per unit holding messages
    loose_messages: bool = False    # messages outside chunks

    @property
    def indexed(self) -> bool:
        """Whole, chunked and finalised or checkpointed: mcap's seeking reader reads it again
        from its summary's chunk index (skipping the message indexes)."""
        return self.footer and self.problem is None and not self.loose_messages and bool(self.unit_sizes)


@dataclass
class Bag:
    """Everything readable in a bag; the messages are read from the files when asked for."""

    path: Path                                  # what the user named
    files: list[Path]                           # the .mcap files read
    metadata: dict | None                       # rosbag2_bagfile_information, or None
    topics: dict[str, TopicInfo]
    complete: bool                              # every file ended with an MCAP footer
    truncated: bool                             # some file ended inside a record (recover=True)
    warnings: list[str]
    mcap_metadata: dict[str, dict[str, str]]    # MCAP metadata records by name
    chunks: int = 0
    message_count: int = 0
    start_ns: int | None = None                 # first log time
    end_ns: int | None = None                   # last log time
    #: what tools derive from the messages and keep with the bag (e.g. ttbi_record.decode's
    #: decoded sensor series, so that a second tool call does not read the files again)
    derived: dict = field(default_factory=dict, repr=False, compare=False)
    _scans: list = field(default_factory=list, repr=False)
    # per unit (a chunk or a message outside chunks) holding messages, in file order: the
    # smallest log time in it and in every unit after it; None when the files are in order
    _suffix_min: list | None = field(default=None, repr=False)

    # -- queries ---------------------------------------------------------------------------
    def select(self, patterns: Iterable[str] | None) -> list[str]:
        """Topics matching the patterns (all topics for None); an exact name or a pattern that
        matches nothing raises UnknownTopicError listing what the bag holds."""
        return match_topics(list(self.topics), patterns, where=str(self.path))

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages of the chosen topics (names or patterns), in log-time order (file order for
        equal log times), read from the files as they are yielded."""
        names = None if topics is None else set(self.select(topics))
        units = _read_units(self._scans, names)
        if self._suffix_min is None:                  # already in log-time order in the files
            ordered = (m for _, unit in units for m in unit)
        else:
            ordered = _merge_units(units, self._suffix_min)
        for m in ordered:
            if start_ns is None or m.log_time >= start_ns:
                yield m

    def counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self.topics.items()}


# ------------------------------------------------------------------------------------------
# topic patterns
# ------------------------------------------------------------------------------------------

def topic_pattern(pattern: str) -> re.Pattern:
    """Compile a topic pattern: '*' within a level, '**' across levels, '?' one character."""
    out, i = [], 0
    while i < len(pattern):
        if pattern.startswith("**", i):
            out.append(".*")
            i += 2
        elif pattern[i] == "*":
            out.append("[^/]*")
            i += 1
        elif pattern[i] == "?":
            out.append("[^/]")
            i += 1
        else:
            out.append(re.escape(pattern[i]))
            i += 1
    return re.compile("^" + "".join(out) + "$")


def is_pattern(text: str) -> bool:
    return any(c in text for c in "*?")


def match_topics(available: list[str], patterns: Iterable[str] | None, where: str = "the bag",
                 strict: bool = True) -> list[str]:
    """Names in ``available`` matching any of ``patterns`` (None: all), in ``available`` order."""
    if patterns is None:
        return list(available)
    patterns = list(patterns)
    chosen: list[str] = []
    missing = []
    for p in patterns:
        rx = topic_pattern(p)
        hits = [t for t in available if rx.match(t)]
        if not hits:
            missing.append(p)
        chosen.extend(h for h in hits if h not in chosen)
    if missing and strict:
        listing = ", ".join(sorted(available)) or "(none)"
        raise UnknownTopicError(
            f"unknown topic{'s' if len(missing) > 1 else ''} {', '.join(repr(m) for m in missing)}: "
            f"not in {where}, which holds: {listing}")
    return [t for t in available if t in chosen]


# ------------------------------------------------------------------------------------------
# the files of a bag
# ------------------------------------------------------------------------------------------

def _load_metadata(folder: Path) -> dict | None:
    path = folder / "metadata.yaml"
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BagReadError(f"{path}: not a readable rosbag2 metadata.yaml ({exc})") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagReadError(f"{path}: no 'rosbag2_bagfile_information' section: not a rosbag2 metadata.yaml")
    storage = info.get("storage_identifier", "mcap")
    if storage != "mcap":
        raise BagReadError(f"{folder}: rosbag2 storage '{storage}' is not supported, only 'mcap' "
                           "(record with `ros2 bag record -s mcap`, or convert the bag)")
    return info


def _bag_files(path: Path) -> tuple[list[Path], dict | None]:
    if not path.exists():
        raise BagNotFoundError(f"no such bag: {path} (give a rosbag2 folder or an .mcap file)")
    if path.is_dir():
        meta = _load_metadata(path)
        if meta is not None:
            names = meta.get("relative_file_paths") or [f.get("path") for f in meta.get("files") or []]
            files = [path / n for n in names if n]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagNotFoundError(f"bag {path}: metadata.yaml lists {', '.join(missing)}, which "
                                       "does not exist")
            if not files:
                raise BagReadError(f"bag {path}: metadata.yaml lists no storage file")
            return files, meta
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagNotFoundError(f"{path} is a folder with neither metadata.yaml nor an .mcap file: not a bag")
        return files, None
    meta = None
    if (path.parent / "metadata.yaml").is_file():
        try:
            meta = _load_metadata(path.parent)
        except BagReadError:
            meta = None
    return [path], meta


def _qos_profiles(text: str) -> list:
    if not text:
        return []
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


def _not_mcap(path: Path, magic: bytes) -> str:
    if not magic:
        return f"{path} is empty: not an MCAP file"
    if magic.startswith(b"SQLite f"):
        return (f"{path} is an SQLite (rosbag2 .db3) file, not MCAP: only MCAP storage is supported "
                "(record with `ros2 bag record -s mcap`)")
    if magic.startswith(b"#ROSBAG"):
        return f"{path} is a ROS 1 bag, not a ROS 2 MCAP file"
    if len(magic) < 8 and MCAP_MAGIC.startswith(magic):
        return f"{path} is truncated: it ends inside the MCAP magic ({len(magic)} bytes)"
    return f"{path} is not an MCAP file (starts with {magic!r}, not the MCAP magic)"


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.title().replace("_", "")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


def _why_stopped(f, pos: int, size: int, exc: Exception) -> tuple[type | None, str | None]:
    """Why mcap's reader stopped at the record starting at ``pos``: (None, None) at a clean end
    of the file, a truncated record (it needs more bytes than the file has), or a record that
    does not parse (corrupt)."""
    f.seek(pos)
    head = f.read(9)
    if not head:
        return None, None                                         # clean end (no footer)
    if len(head) < 9:
        return TruncatedBagError, f"the file ends inside a record header at byte {pos} of {size}"
    opcode, length = _RECORD_HEADER.unpack(head)
    if pos + 9 + length > size:
        return TruncatedBagError, (f"the file ends inside a {_opcode_name(opcode)} record: it starts at byte "
                                   f"{pos} and needs {length} bytes, {size - pos - 9} are there (file size {size})")
    return CorruptBagError, (f"cannot parse the {_opcode_name(opcode)} record at byte {pos}: "
                             f"{type(exc).__name__}: {exc}")


class _BoundedFile:
    """A file read through mcap's reader that never asks for more than the file holds: a record
    length damaged into a huge number then ends in a short read, not in a huge allocation."""

    def __init__(self, f, size: int):
        self._f, self._size = f, size

    def read(self, n: int = -1) -> bytes:
        if 0 <= n <= 65536:                   # the fields of a record: no allocation to fear
            return self._f.read(n)
        left = self._size - self._f.tell()
        return self._f.read(left if n is None or n < 0 or n > left else n)


def _file_records(scan: _FileScan, limit: int | None = None) -> Iterator[tuple[object, list]]:
    """(top-level record, the records inside it if it is a chunk) of one MCAP file, in file
    order, with mcap's StreamReader. The first read (``limit`` None) stops at the footer or at
    the first record that is cut short or does not parse, noting why in ``scan``; a read again
    stops after the ``limit`` records the first one found readable."""
    with open(scan.path, "rb") as f:
        magic = f.read(8)
        if magic != MCAP_MAGIC:
            raise NotAnMcapError(_not_mcap(scan.path, magic))
        f.seek(0)
        size = os.fstat(f.fileno()).st_size
        records = StreamReader(_BoundedFile(f, size), emit_chunks=True, record_size_limit=size).records
        pos, count = 8, 0
        while limit is None or count < limit:
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as exc:  # noqa: BLE001 - cut short or damaged: say which and where
                scan.kind, scan.problem = _why_stopped(f, pos, size, exc)
                return
            inner = []
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=limit is None)
                except Exception as exc:  # noqa: BLE001 - CRC, decompression, short data
                    scan.kind = CorruptBagError
                    scan.problem = f"chunk at byte {pos} is damaged: {type(exc).__name__}: {exc}"
                    return
            count += 1
            if limit is None:
                scan.records = count
            yield record, inner
            if isinstance(record, Footer):
                scan.footer = True
                return
            pos = f.tell()


def _indexed_messages(scan: _FileScan) -> Iterator[tuple[str, Message]]:
    """(topic, message) of a whole chunked file in file order, with mcap's seeking reader."""
    with open(scan.path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            yield channel.topic, message


def _streamed_messages(scan: _FileScan) -> Iterator[tuple[str, Message]]:
    """(topic, message) of a file in file order, up to where the first read stopped."""
    channels: dict[int, str] = {}
    for record, inner in _file_records(scan, limit=scan.records):
        for rec in inner or (record,):
            if isinstance(rec, Message):
                yield channels[rec.channel_id], rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec.topic


def _read_units(scans: list[_FileScan], names: set | None) -> Iterator[tuple[int, list[BagMessage]]]:
    """(unit number, its messages on the chosen topics) of every unit holding messages (a
    chunk, or a message outside chunks), files in order: the second read of each file."""
    unit = 0
    for scan in scans:
        source = _indexed_messages(scan) if scan.indexed else _streamed_messages(scan)
        for size in scan.unit_sizes:
            out, got = [], 0
            for topic, rec in itertools.islice(source, size):
                got += 1
                if names is None or topic in names:
                    out.append(BagMessage(topic, rec.log_time, rec.publish_time, rec.data, rec.sequence))
            if got != size:
                raise CorruptBagError(f"{scan.path}: read again, it holds fewer messages than at first "
                                      "(its summary's chunk index misses chunks, or the file changed)")
            yield unit, out
            unit += 1


def _merge_units(units: Iterator[tuple[int, list[BagMessage]]], suffix_min: list) -> Iterator[BagMessage]:
    """Messages of units that are not in log-time order, sorted by (log time, file order): a
    buffered message goes out once no later unit holds an earlier one (the smallest log time of
    the units from there on, found by the first read), so only overlapping units are held."""
    heap: list = []
    order = 0
    for number, messages in units:
        bound = suffix_min[number]
        while heap and heap[0][0] <= bound:
            yield heapq.heappop(heap)[2]
        for m in messages:
            heapq.heappush(heap, (m.log_time, order, m))
            order += 1
    while heap:
        yield heapq.heappop(heap)[2]


# ------------------------------------------------------------------------------------------
# opening
# ------------------------------------------------------------------------------------------

class _Totals:
    """What the first read of all files adds up: topics, counts, times, the units' order."""

    def __init__(self):
        self.topics: dict[str, TopicInfo] = {}
        self.mcap_metadata: dict[str, dict[str, str]] = {}
        self.chunks = 0
        self.messages = 0
        self.start: int | None = None
        self.end: int | None = None
        self.unit_min: list[int] = []            # smallest log time per unit holding messages
        self.in_order = True

    def add_channel(self, file: Path, rec: Channel, schemas: dict, channels: dict) -> None:
        topics = self.topics
        if rec.topic in topics and channels.get(rec.id) == rec.topic:
            return
        schema = schemas.get(rec.schema_id)
        type_name = schema.name if schema is not None else ""
        if type_name.count("/") == 1:          # 'pkg/Name' (ROS 1 style) -> 'pkg/msg/Name'; 'pkg/srv/...' stays
            pkg, name = type_name.split("/", 1)
            type_name = f"{pkg}/msg/{name}"
        existing = topics.get(rec.topic)
        if existing is not None and existing.type != type_name:
            raise CorruptBagError(f"{file}: topic {rec.topic} has two types, {existing.type} and {type_name}")
        channels[rec.id] = rec.topic
        if existing is None:
            topics[rec.topic] = TopicInfo(
                name=rec.topic, type=type_name,
                schema=schema.data.decode("utf-8", "replace") if schema is not None else "",
                schema_encoding=schema.encoding if schema is not None else "",
                message_encoding=rec.message_encoding,
                offered_qos_profiles=_qos_profiles(rec.metadata.get("offered_qos_profiles", "")),
                type_hash=rec.metadata.get("topic_type_hash", ""))

    def add_unit(self, file: Path, records: list, scan: _FileScan, schemas: dict, channels: dict) -> None:
        low, n_unit = None, 0
        for rec in records:
            if isinstance(rec, Message):
                topic = channels.get(rec.channel_id)
                if topic is None:
                    raise CorruptBagError(f"{file}: a message refers to channel {rec.channel_id}, which is not "
                                          "defined before it")
                self.topics[topic].count += 1
                t = rec.log_time
                if self.end is not None and t < self.end:
                    self.in_order = False
                self.start = t if self.start is None or t < self.start else self.start
                self.end = t if self.end is None or t > self.end else self.end
                low = t if low is None or t < low else low
                n_unit += 1
                scan.messages += 1
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.add_channel(file, rec, schemas, channels)
            elif isinstance(rec, Metadata):
                self.mcap_metadata[rec.name] = dict(rec.metadata)
                scan.metadata_names.add(rec.name)
            elif isinstance(rec, Header):
                scan.library = rec.library
        if low is not None:
            self.unit_min.append(low)
            scan.unit_sizes.append(n_unit)
            if len(records) == 1 and isinstance(records[0], Message):
                scan.loose_messages = True

    def suffix_min(self) -> list | None:
        if self.in_order:
            return None
        out = list(self.unit_min)
        for i in range(len(out) - 2, -1, -1):
            out[i] = min(out[i], out[i + 1])
        return out


def _scan_file(file: Path, totals: _Totals) -> _FileScan:
    """The first read of one file: its records into ``totals``."""
    scan = _FileScan(file)
    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    for record, inner in _file_records(scan):
        if isinstance(record, Chunk):
            totals.chunks += 1
        totals.add_unit(file, inner or [record], scan, schemas, channels)
    totals.messages += scan.messages
    return scan


def _file_state(scan: _FileScan, recover: bool, warnings: list) -> tuple[bool, bool]:
    """(complete, truncated) of one read file, with its warnings; raises for a cut-short or
    damaged file unless ``recover``."""
    file, kept = scan.path, scan.messages
    complete, truncated = True, False
    if scan.problem is not None:
        if not recover:
            raise scan.kind(f"{file} is {'truncated' if scan.kind is TruncatedBagError else 'damaged'}: "
                            f"{scan.problem}. The {kept} messages before it are readable: pass --recover "
                            "to use them")
        truncated = True
        warnings.append(f"{file}: {scan.problem}; using the {kept} messages before it (--recover)")
    if scan.footer and scan.library.startswith(_CHECKPOINTING_WRITER) and "rosbag2" not in scan.metadata_names:
        complete = False
        warnings.append(f"{file} was not finalised (the recorder was killed or is still running): read the "
                        f"{kept} messages of its last checkpoint")
    elif not scan.footer:
        complete = False
        if scan.problem is None:
            warnings.append(f"{file} was not finalised (no MCAP summary or footer: the recorder was killed "
                            f"or is still running); read {kept} messages in its complete chunks")
    return complete, truncated


def _reconcile(meta: dict | None, topics: dict[str, TopicInfo], total: int, complete: bool,
               warnings: list) -> None:
    """What metadata.yaml adds: QoS profiles and types the MCAP channels lack; a warning when
    its message count differs from the storage's in a finalised bag."""
    if meta is None:
        return
    listed = meta.get("message_count")
    if isinstance(listed, int) and listed != total and complete:
        warnings.append(f"metadata.yaml lists {listed} messages, the storage holds {total}")
    for entry in meta.get("topics_with_message_count") or []:
        tm = entry.get("topic_metadata") or {}
        info = topics.get(tm.get("name"))
        if info is not None and not info.offered_qos_profiles and isinstance(tm.get("offered_qos_profiles"), list):
            info.offered_qos_profiles = tm["offered_qos_profiles"]
        if info is not None and not info.type and tm.get("type"):
            info.type = tm["type"]


def open_bag(path: str | os.PathLike[str], recover: bool = False) -> Bag:
    """Read a bag (rosbag2 folder, or one .mcap file). Raises a BagReadError subclass naming the
    file and the problem: BagNotFoundError, NotAnMcapError, TruncatedBagError (unless ``recover``),
    CorruptBagError (unless ``recover``)."""
    path = Path(path)
    files, meta = _bag_files(path)
    totals = _Totals()
    warnings: list[str] = []
    complete, truncated, scans = True, False, []
    for file in files:
        scan = _scan_file(file, totals)
        scans.append(scan)
        file_complete, file_truncated = _file_state(scan, recover, warnings)
        complete, truncated = complete and file_complete, truncated or file_truncated
    _reconcile(meta, totals.topics, totals.messages, complete, warnings)
    return Bag(path=path, files=files, metadata=meta, topics=totals.topics, complete=complete,
               truncated=truncated, warnings=warnings, mcap_metadata=totals.mcap_metadata, chunks=totals.chunks,
               message_count=totals.messages, start_ns=totals.start, end_ns=totals.end, _scans=scans,
               _suffix_min=totals.suffix_min())
