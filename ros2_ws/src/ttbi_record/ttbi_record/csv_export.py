"""Topics of a bag as CSV tables (analyse --csv): one file per topic, one row per message.

Columns: ``t_s`` first (the message's header stamp in s, simulation time for the twin's topics;
/clock: its value; a message without either: its log time in s since the bag's first message),
then ``log_time_ns``, ``publish_time_ns`` and every field that changes within the topic,
flattened (``linear_acceleration.z``, ``wheels.3.force_n``, arrays as ``name.0``, ``name.1``,
...). A field with the same value in every message (a frame id, a covariance, a wheel id, a
station's position) is not repeated in every row: it goes to ``<file>.constants.csv`` beside
the table (columns ``field``, ``value``), written only when there is one. A topic with a single
message keeps all its columns.
"""

from __future__ import annotations

import csv
from pathlib import Path

from ttbi_io.bag_reader import Bag

from .decode import Decoders, DecodeError, flatten, malformed


def _stamp_s(flat: dict):
    for sec, nsec in (("header.stamp.sec", "header.stamp.nanosec"), ("clock.sec", "clock.nanosec")):
        if sec in flat and nsec in flat:
            return flat[sec] + flat[nsec] * 1e-9
    return None


def csv_tables(bag: Bag, topics, decoders: Decoders) -> dict:
    """{topic: (header, rows, constants)} of topics flattened (module doc); ``constants``:
    [(field, value)] of the columns left out. All topics in one read of the bag. Raises the
    error of the first topic (in the order given) that has no schema or a message that does not
    decode."""
    topics = list(topics)
    decs, failed = {}, {}
    for topic in topics:
        try:
            decs[topic] = decoders.for_topic(topic)
        except DecodeError as exc:
            failed[topic] = exc
    rows = {t: [] for t in topics}
    columns = {t: {} for t in topics}
    first_log = None
    for m in (bag.messages(topics) if topics else ()):
        first_log = m.log_time if first_log is None else first_log
        topic = m.topic
        if topic in failed:
            continue
        try:
            flat = flatten(decs[topic](m.data))
        except Exception as exc:  # noqa: BLE001 - whatever the bytes make the decoder raise
            failed[topic] = malformed(topic, bag.topics[topic].type, len(rows[topic]), m.log_time, exc)
            continue
        for key in flat:
            columns[topic].setdefault(key, None)
        stamp = _stamp_s(flat)
        rows[topic].append((stamp if stamp is not None else (m.log_time - first_log) * 1e-9,
                            m.log_time, m.publish_time, flat))
    for topic in topics:
        if topic in failed:
            raise failed[topic]
    return {t: _table(list(columns[t]), rows[t]) for t in topics}


def _table(columns: list, rows: list):
    """(header, rows, constants): the columns whose value changes, and those that do not."""
    cells = [[flat.get(c, "") for c in columns] for *_, flat in rows]
    keep, constants = [], []
    for k, c in enumerate(columns):
        values = {repr(r[k]) for r in cells}
        if len(rows) > 1 and len(values) == 1:
            constants.append((c, cells[0][k]))
        else:
            keep.append(k)
    header = ["t_s", "log_time_ns", "publish_time_ns", *(columns[k] for k in keep)]
    body = [[t, lt, pt, *(r[k] for k in keep)] for (t, lt, pt, _), r in zip(rows, cells)]
    return header, body, constants


def write_csv(path: Path, header, rows) -> None:
    """A CSV file written atomically (floats as repr: every digit kept)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([repr(v) if isinstance(v, float) else v for v in r])
    tmp.replace(path)


def plan_csv(folder: Path, bag: Bag, topics, file_stem) -> list:
    """(path, writer) of folder/<file_stem(topic)>.csv for each topic, and of its constants file
    where it has constant fields (decoded now, written later)."""
    tables = csv_tables(bag, topics, Decoders(bag))
    planned = []
    for t in topics:
        header, rows, constants = tables[t]
        planned.append((folder / f"{file_stem(t)}.csv", lambda p, h=header, r=rows: write_csv(p, h, r)))
        if constants:
            planned.append((folder / f"{file_stem(t)}.constants.csv",
                            lambda p, c=constants: write_csv(p, ["field", "value"], c)))
    return planned
