"""rosbag2's metadata.yaml (version 9, as ROS 2 Jazzy writes it) for the bag writer (ttbi_io.bag).

The YAML is written as yaml-cpp (rosbag2) writes it: block style, sequences indented under their
key, keys in rosbag2's order; ``custom_data`` is a map of strings. A bag's ``recorded_utc``
custom data is the wall-clock start of its run as ISO 8601 UTC (:func:`utc_iso`, :func:`parse_utc`):
the messages' header stamps are simulation time from 0, so when a pass was must come from here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import yaml

#: rosbag2 metadata version written by ROS 2 Jazzy.
METADATA_VERSION = 9
#: custom_data key of the run's wall-clock start (ISO 8601 UTC).
RECORDED_UTC_KEY = "recorded_utc"


def utc_iso(ns_since_epoch: int) -> str:
    """A wall-clock time (ns since the Unix epoch) as ISO 8601 UTC, to the millisecond:
    '2026-12-24T10:15:30.123Z'."""
    t = datetime.fromtimestamp(int(ns_since_epoch) // 1_000_000 / 1000.0, tz=timezone.utc)
    return t.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def parse_utc(text: str) -> datetime:
    """An ISO 8601 time as an aware UTC datetime (a time without a zone is taken as UTC);
    ValueError if it is not one."""
    t = datetime.fromisoformat(str(text).strip())
    return (t if t.tzinfo is not None else t.replace(tzinfo=timezone.utc)).astimezone(timezone.utc)


class _IndentDumper(yaml.SafeDumper):
    """Indent block sequences under their key, as yaml-cpp (rosbag2) does."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        return super().increase_indent(flow, False)


def dump_yaml(data: Any) -> str:
    """YAML text as rosbag2 writes it."""
    return yaml.dump(data, Dumper=_IndentDumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=1_000_000)


def bag_information(topics, mcap_name: str, message_count: int, start_ns: int | None, end_ns: int | None,
                    custom_data: Mapping[str, str]) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` of a one-file MCAP bag. ``topics``: objects with name,
    msg_type, qos (offered profiles), type_hash and count; times in ns (None: no message yet)."""
    start = start_ns if start_ns is not None else 0
    duration = (end_ns - start_ns) if start_ns is not None else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": message_count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msg_type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos,
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        # MCAP chunk compression is storage-internal: rosbag2's own (file/message)
        # compression fields stay empty, as Jazzy writes them for MCAP storage.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [
            {
                "path": mcap_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": message_count,
            }
        ],
        "custom_data": dict(custom_data) or None,
        "ros_distro": "jazzy",
    }


def write_metadata_file(path: Path, information: Mapping[str, Any]) -> None:
    """metadata.yaml with ``information``, replaced atomically (a reader never sees half a file)."""
    text = dump_yaml({"rosbag2_bagfile_information": information})
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def custom_data_strings(values: Mapping[str, Any]) -> dict[str, str]:
    """custom_data values as rosbag2 stores them: strings (others as one-line YAML)."""
    return {str(k): v if isinstance(v, str) else yaml.safe_dump(v, default_flow_style=True,
                                                                  width=1_000_000).strip().removesuffix("...").strip()
            for k, v in values.items()}


def set_bag_custom_data(folder: str | os.PathLike[str], values: Mapping[str, Any]) -> None:
    """Add key/values to ``custom_data`` in the metadata.yaml of a finished bag (e.g. what a
    recorder that only saw the topics could not know: the scenario and bridge frequencies)."""
    path = Path(folder) / "metadata.yaml"
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    info = data["rosbag2_bagfile_information"]
    info["custom_data"] = {**(info.get("custom_data") or {}), **custom_data_strings(values)}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(dump_yaml(data), encoding="utf-8")
    os.replace(tmp, path)
