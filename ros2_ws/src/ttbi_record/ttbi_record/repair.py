"""Repair a bag that was cut short: rewrite what is readable of it as a finalised bag.

    python -m ttbi_record.repair BAG_FOLDER

A bag of the project's recorder that was killed is a whole MCAP file up to its last checkpoint
(ttbi_io.mcap_checkpoint): rosbags and the mcap readers open it as it is, so this tool says
so and changes nothing. A bag that ends inside a record or holds a damaged chunk (another
recorder's after a kill, ours killed inside the one write of a checkpoint, a copy cut short) is
rewritten: every message before the damage, with its topics, schemas, offered QoS, log and
publish times and the MCAP metadata records, into a new finalised bag in the same folder; the
old file is kept beside it as ``<name>.damaged``. The twin launcher runs this when its recorder
died.

Prints one line: "bag FOLDER: readable as it is (N messages)" or "bag FOLDER: repaired: N
messages ... (the damaged file is kept as ...)". Exit codes: 0 readable as it is or repaired;
2 not a bag folder, or nothing readable in it.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from ttbi_io.bag import Rosbag2Writer
from ttbi_io.bag_reader import Bag, BagReadError, CorruptBagError, TruncatedBagError, open_bag


def rewrite(bag: Bag, folder: Path) -> None:
    """Write everything ``bag`` holds into a new finalised bag at ``folder`` (must not exist)."""
    with Rosbag2Writer(folder) as out:
        for name, info in bag.topics.items():
            out.add_topic(name, info.type, offered_qos_profiles=info.offered_qos_profiles or None,
                          definition=info.schema or None)
        for name, values in bag.mcap_metadata.items():
            if name != "rosbag2":                 # written anew by close()
                out.add_mcap_metadata(name, values)
        for m in bag.messages():
            out.write_serialized(m.topic, m.data, m.log_time, m.publish_time)


def repair(folder: Path) -> str:
    """Repair the bag folder if it needs it; returns the line to print. Raises BagReadError."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BagReadError(f"{folder} is not a bag folder (give the rosbag2 folder, not a file)")
    try:
        bag = open_bag(folder)
        return f"bag {folder}: readable as it is ({bag.message_count} messages)"
    except (TruncatedBagError, CorruptBagError) as exc:
        problem = str(exc).split(". The ")[0]
    bag = open_bag(folder, recover=True)
    if not bag.topics:
        raise BagReadError(f"{folder}: nothing readable to repair ({problem})")
    if len(bag.files) != 1:
        raise BagReadError(f"{folder}: a bag of {len(bag.files)} storage files is not repaired by this tool")
    work = folder.parent / f".{folder.name}.repair"
    shutil.rmtree(work, ignore_errors=True)
    new_bag = work / folder.name
    rewrite(bag, new_bag)
    old = bag.files[0]
    kept = old.with_name(old.name + ".damaged")
    old.replace(kept)
    for item in new_bag.iterdir():
        item.replace(folder / item.name)
    shutil.rmtree(work, ignore_errors=True)
    return (f"bag {folder}: repaired: {bag.message_count} messages on {len(bag.topics)} topics rewritten as a "
            f"finalised bag (was: {problem}; the damaged file is kept as {kept.name})")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ttbi_record.repair",
                                description="Rewrite what is readable of a bag cut short as a finalised bag.")
    p.add_argument("bag", help="rosbag2 folder")
    args = p.parse_args(argv)
    try:
        print(repair(Path(args.bag)), flush=True)
    except (BagReadError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
