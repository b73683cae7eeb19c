"""An MCAP file that is whole on disk at every moment: committed in checkpoints.

A recorder that is killed (kill -9, a crash, the machine's OOM killer) leaves an MCAP file without
its summary and footer, which the ``rosbags`` and ``mcap`` readers refuse or read as empty. With
:class:`CommitStream` as the output of ``mcap.writer.Writer``, what the writer writes is held in
memory until :meth:`CommitStream.commit`, which writes it followed by a *tail* (DataEnd, a summary
section with every schema, channel, chunk index and metadata index written so far, the statistics,
the summary offsets, the footer and the closing magic) in one ``pwrite`` at the end of the data
committed before. The next commit writes its data over that tail. So the file is at any moment
either the previous whole file or the new one; only a kill inside the one ``pwrite`` call leaves
it damaged (the project's reader still reads every chunk before the damage with ``--recover``).

:func:`checkpoint_tail` builds the tail from the state that mcap 1.6's ``Writer`` keeps for its
own ``finish()`` (the layout is the one ``finish()`` writes, with a DataEnd CRC of 0, "not
computed"). That state is private to the Writer; :func:`writer_state` is the one place that reads
it, and tests/test_bag.py fails loudly (naming the missing attribute) if an mcap release renames
or drops any of it. mcap is pinned in requirements.txt; tests/test_exits.py reads checkpointed
files with rosbags and both mcap readers.
"""

from __future__ import annotations

import os
import struct
import zlib
from typing import NamedTuple

import mcap
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import DataEnd, Footer, SummaryOffset
from mcap.writer import Writer as McapWriter

MCAP0_MAGIC = b"\x89MCAP0\r\n"


class CommitStream:
    """The output stream of an MCAP writer: writes are held until :meth:`commit`."""

    def __init__(self, path: str | os.PathLike[str]):
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        self._committed = 0          # bytes of data (not tail) on disk
        self._size = 0               # file size after the last commit
        self._pending = bytearray()
        self.chunk_index_records = bytearray()   # the chunk indexes serialized so far (checkpoint_tail)
        self.chunk_indexes_done = 0

    def write(self, data) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self._committed + len(self._pending)

    def flush(self) -> None:
        """Nothing: data reach the file only with commit()."""

    def commit(self, tail: bytes = b"") -> None:
        """Write the pending data and then ``tail`` at the end of the committed data (over the
        previous tail), in one pwrite."""
        self._pending += tail
        view = memoryview(self._pending)
        offset, done = self._committed, 0
        while done < len(view):
            done += os.pwrite(self._fd, view[done:], offset + done)
        view.release()
        self._committed += len(self._pending) - len(tail)
        end = self._committed + len(tail)
        if end < self._size:
            os.ftruncate(self._fd, end)
        self._size = end
        self._pending = bytearray()

    def close(self) -> None:
        if self._fd is not None:
            self.commit()
            os.close(self._fd)
            self._fd = None

    @property
    def closed(self) -> bool:
        return self._fd is None


class WriterState(NamedTuple):
    """What an mcap Writer has written so far, as its own finish() uses it."""

    schemas: dict            # id -> Schema record
    channels: dict           # id -> Channel record
    statistics: object       # the Statistics record (counts so far)
    chunk_indices: list      # ChunkIndex records, one per written chunk (only grows)
    attachment_indexes: list
    metadata_indexes: list


#: The Writer's private attributes behind WriterState (name-mangled ``_Writer__<name>``).
WRITER_STATE_ATTRIBUTES = WriterState._fields


def writer_state(writer: McapWriter) -> WriterState:
    """The state of ``writer`` that :func:`checkpoint_tail` needs: the only code of the project
    that reads mcap Writer internals (mcap 1.6: private, name-mangled attributes). The values are
    the Writer's own objects, which it updates in place, so a state taken once stays current
    (tests/test_bag.py checks both). Raises RuntimeError naming the attribute if the installed
    mcap has no such attribute."""
    values = []
    for name in WRITER_STATE_ATTRIBUTES:
        try:
            values.append(getattr(writer, "_Writer__" + name))
        except AttributeError:
            raise RuntimeError(f"mcap.writer.Writer has no private attribute __{name} (mcap "
                               f"{getattr(mcap, '__version__', '?')}): ttbi_io.mcap_checkpoint "
                               "needs the mcap version pinned in requirements.txt") from None
    return WriterState(*values)


def _chunk_index_records(state: WriterState, stream: CommitStream) -> bytes:
    """The serialized ChunkIndex records of every chunk so far; only the new ones are serialized
    (the list only grows), so a checkpoint costs the same in a long recording as in a short one."""
    indexes = state.chunk_indices
    builder = RecordBuilder()
    for index in indexes[stream.chunk_indexes_done:]:
        index.write(builder)
    stream.chunk_index_records += builder.end()
    stream.chunk_indexes_done = len(indexes)
    return bytes(stream.chunk_index_records)


def checkpoint_tail(writer: McapWriter, stream: CommitStream) -> bytes:
    """DataEnd, summary section, footer and magic for the records ``writer`` has written so far,
    in ``stream``, whose data section ends at its tell(). Call it with no open chunk (after the
    writer's flush()), so that the statistics count only messages that are in written chunks."""
    data_end = stream.tell()
    head = RecordBuilder()
    DataEnd(data_section_crc=0).write(head)
    head_bytes = head.end()
    summary_start = data_end + len(head_bytes)
    summary = RecordBuilder()
    offsets = []
    state = writer_state(writer)
    chunk_indexes = _chunk_index_records(state, stream)
    groups = (
        (Opcode.SCHEMA, list(state.schemas.values())),
        (Opcode.CHANNEL, list(state.channels.values())),
        (Opcode.STATISTICS, [state.statistics]),
        (Opcode.CHUNK_INDEX, [chunk_indexes] if chunk_indexes else []),
        (Opcode.ATTACHMENT_INDEX, list(state.attachment_indexes)),
        (Opcode.METADATA_INDEX, list(state.metadata_indexes)),
    )
    for opcode, records in groups:
        if not records:
            continue
        start = summary.count
        for record in records:
            if isinstance(record, bytes):
                summary.write(record)            # already serialized records
            else:
                record.write(summary)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                     group_length=summary.count - start))
    summary_offset_start = summary_start + summary.count
    for offset in offsets:
        offset.write(summary)
    summary_bytes = summary.end()
    crc = zlib.crc32(summary_bytes)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, summary_offset_start), crc)
    foot = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(foot)
    return head_bytes + summary_bytes + foot.end() + MCAP0_MAGIC


def checkpoint(writer: McapWriter, stream: CommitStream) -> None:
    """Close the writer's open chunk and commit everything with a tail describing it."""
    writer.flush()
    stream.commit(checkpoint_tail(writer, stream))


def chunk_count(state: WriterState) -> int:
    """Chunks the writer of ``state`` has written so far."""
    return state.statistics.chunk_count
