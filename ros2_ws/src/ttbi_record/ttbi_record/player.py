"""Replay a ROS 2 MCAP bag: each topic with its recorded type, as the recorded CDR bytes.

    python -m ttbi_record.player BAG [--rate X] [--topics PATTERN ...] [--exclude PATTERN ...]
        [--start-offset S] [--loop] [--clock auto|bag|synth|none] [--clock-hz HZ]
        [--qos-depth N] [--wait-for-subscribers N] [--wait-timeout S] [--delay S]
        [--recover] [--ros-args ...]

BAG is a rosbag2 folder (ours, or one from ``ros2 bag record -s mcap``) or a bare .mcap file.
Timing (``--timing``): ``sim`` (default) plays the messages in simulation time, the spacing of
their header stamps (/clock: its clock value; a message without a stamp goes with the stamped
message before it), so 2.3 s simulated take 2.3 s whatever the twin's wall clock did; ``log``
plays them at the spacing of their log (receive) times, the recording's wall clock. In both, the
spacing is divided by ``--rate`` (2 = twice as fast), playback starts ``--start-offset`` s (of
that time) after the first message, and ``--loop`` starts again at the end. A bag without stamped
messages is played in log time (with a note).
The bytes are published as they are (rclpy publishes serialized messages), so subscribers get the
same topics, types, header stamps and values as in the live run.

/clock: ``auto`` (default) publishes the bag's /clock messages if it has any, else synthesises
rosgraph_msgs/Clock from the log times (bag time at the playback position) at ``--clock-hz``
(default 100); ``bag`` / ``synth`` force one of the two; ``none`` publishes no /clock beyond a
selected /clock topic.

QoS: KEEP_LAST ``--qos-depth`` (default 5000, as the twin's sensor topics), reliable unless a
recorded publisher was best effort, transient-local if every recorded publisher was (as the twin's
are), so that the subscribers that matched the live topics match the replay.

The lockstep topics of a recorded exchange (``/ttbi_lockstep/...``: scripts/run_twin.sh
--record-exchange) are played only when named exactly: a running twin's nodes would step on them.

Every message of the chosen topics is deserialized with its type before anything is published:
a message that does not decode is named (topic, index, log time) and nothing is played.

Exit codes: 0 played (or stopped by SIGINT/SIGTERM), 2 bad input (missing/non-MCAP/truncated bag,
unknown topic, type without a Python class, nothing to play: no playable topic or no message on
the chosen ones, only a synthesised /clock, a message that does not decode as its type), 1 no
subscriber within ``--wait-timeout``.
"""

from __future__ import annotations

import argparse
import gc
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from ttbi_io import cdr
from ttbi_io.bag_reader import BagReadError, is_pattern, open_bag
from ttbi_io.cdr import fixed_layout_ok, stamp_ns
from ttbi_io.constants import CLOCK_TOPIC, CLOCK_TYPE, LOCKSTEP_TOPIC_PREFIX, SENSOR_QOS_DEPTH

from .rosutil import MessageTypeError, install_stop_handlers, message_class, replay_qos


class PlaybackError(RuntimeError):
    """Bad input for a replay (names the problem)."""


def plan_playback(bag, topics=None, exclude=(), clock: str = "auto", clock_hz: float = 100.0,
                  start_offset_s: float = 0.0, timing: str = "sim"):
    """(topics {name: type}, events [(t_ns from the first played instant, topic, bytes)], notes).

    Raises PlaybackError / BagReadError naming the problem."""
    selected = bag.select(topics)                   # UnknownTopicError for names not in the bag
    explicit = {t for t in (topics or []) if not is_pattern(t)}
    exchange = [t for t in selected if t.startswith(LOCKSTEP_TOPIC_PREFIX) and t not in explicit]
    if exchange:
        # A recorded exchange (--record-exchange) played to a running twin's nodes would step them.
        selected = [t for t in selected if t not in exchange]
    if exclude:
        excluded = set(bag.select(exclude))
        selected = [t for t in selected if t not in excluded]
    notes = []
    has_bag_clock = CLOCK_TOPIC in bag.topics and bag.topics[CLOCK_TOPIC].count > 0
    if clock not in ("auto", "bag", "synth", "none"):
        raise PlaybackError(f"--clock must be auto, bag, synth or none, got {clock!r}")
    if clock == "bag" and not has_bag_clock:
        raise PlaybackError(f"--clock bag: {bag.path} has no /clock messages (use --clock synth)")
    use_bag_clock = clock in ("auto", "bag") and has_bag_clock
    synth_clock = clock == "synth" or (clock == "auto" and not has_bag_clock)
    if use_bag_clock and CLOCK_TOPIC not in selected:
        selected.append(CLOCK_TOPIC)
    if synth_clock and CLOCK_TOPIC in selected:
        selected.remove(CLOCK_TOPIC)
        notes.append("the bag's /clock is replaced by a synthesised one (--clock synth)")
    if exchange:
        notes.append(f"the recorded lockstep exchange ({len(exchange)} topics under {LOCKSTEP_TOPIC_PREFIX}) is not "
                     "played unless named (--topics NAME): played to a running twin's nodes it would step them")
    chosen = {}
    for name in selected:
        info = bag.topics[name]
        if info.message_encoding and info.message_encoding != "cdr":
            why = f"{name}: message encoding {info.message_encoding!r} is not CDR"
        else:
            try:
                message_class(info.type)
                why = None
            except MessageTypeError as exc:
                why = f"{name}: {exc}"
        if why is not None:
            if name in explicit:
                raise PlaybackError(why)
            notes.append(f"skipped {why}")
            continue
        chosen[name] = info.type
    if not chosen:
        raise PlaybackError(f"nothing to play: no playable topic selected from {bag.path}"
                            + (f" ({'; '.join(notes)})" if notes else ""))
    if bag.start_ns is None or not any(bag.topics[t].count for t in chosen):
        raise PlaybackError(f"nothing to play: {bag.path} holds no messages on "
                            f"{', '.join(chosen)}")
    messages = list(bag.messages(list(chosen)))     # one read of the bag for the checks and the plan
    check_decodable(bag, chosen, messages)
    if start_offset_s < 0:
        raise PlaybackError(f"--start-offset must be >= 0, got {start_offset_s}")
    timed = message_times(bag, chosen, timing, notes, messages)
    first, last = timed[0][0], max(t for t, _, _ in timed)
    start = first + int(round(start_offset_s * 1e9))
    if start > last:
        raise PlaybackError(f"--start-offset {start_offset_s:g} s is past the end of the bag "
                            f"({(last - first) / 1e9:.3f} s long)")
    events = [(t - start, topic, data) for t, topic, data in timed if t >= start]
    if not events:
        raise PlaybackError(f"nothing to play: no message of {', '.join(chosen)} at or after --start-offset "
                            f"{start_offset_s:g} s")
    if synth_clock:
        if clock_hz <= 0:
            raise PlaybackError(f"--clock-hz must be > 0, got {clock_hz}")
        chosen[CLOCK_TOPIC] = CLOCK_TYPE
        period = 1e9 / clock_hz
        ticks = []
        j = 0
        while start + j * period <= last:
            t = int(round(start + j * period))
            sec, nsec = divmod(t, 1_000_000_000)
            ticks.append((t - start, CLOCK_TOPIC, cdr.encode_clock(sec, nsec)))
            j += 1
        events = sorted(events + ticks, key=lambda e: e[0])
        notes.append(f"/clock synthesised from the {'log' if timing == 'log' else 'message'} times at "
                     f"{clock_hz:g} Hz")
    return chosen, events, notes


def _starts_with_stamp(type_name: str) -> bool:
    """True if the type's first field is a std_msgs/Header or a builtin_interfaces/Time."""
    fields = message_class(type_name).get_fields_and_field_types()
    first = next(iter(fields.values()), "")
    return first in ("std_msgs/Header", "builtin_interfaces/Time")


def message_times(bag, chosen: dict, timing: str, notes: list, messages: list | None = None) -> list:
    """[(t_ns, topic, bytes)] of the chosen topics, sorted by t (stable: log order for equal
    times): t = log time (``timing`` 'log') or simulation time (``sim``: the message's stamp; an
    unstamped message takes the stamp of the stamped message before it in log order, or of the
    first one)."""
    if timing not in ("sim", "log"):
        raise PlaybackError(f"--timing must be sim or log, got {timing!r}")
    if messages is None:
        messages = list(bag.messages(list(chosen)))
    stamped = {name: _starts_with_stamp(t) for name, t in chosen.items()} if timing == "sim" else {}
    if timing == "log" or not any(stamped.values()):
        if timing == "sim":
            notes.append("no topic carries a stamp: played in log time")
        return [(m.log_time, m.topic, m.data) for m in messages]
    stamps = [stamp_ns(m.data) if stamped[m.topic] else None for m in messages]
    last = next((t for t in stamps if t is not None), 0)
    timed = []
    for m, t in zip(messages, stamps):
        last = last if t is None else t
        timed.append((last, m.topic, m.data))
    timed.sort(key=lambda e: e[0])
    return timed


def check_decodable(bag, chosen: dict, messages=None) -> None:
    """Raise PlaybackError naming the topic, index (0 = first on its topic) and log time of the
    first message that does not deserialize as its topic's type, so that the replay never
    publishes bytes that a subscriber cannot read. Messages of the common fixed layouts are
    checked by :func:`ttbi_io.cdr.fixed_layout_ok` (about 1 us), the rest with rclpy's own deserializer
    (about 0.15 ms a message)."""
    from rclpy.serialization import deserialize_message

    classes = {name: message_class(type_name) for name, type_name in chosen.items()}
    index = dict.fromkeys(chosen, 0)
    for m in (bag.messages(list(chosen)) if messages is None else messages):
        try:
            if not fixed_layout_ok(chosen[m.topic], m.data):
                deserialize_message(m.data, classes[m.topic])
        except Exception as exc:  # noqa: BLE001 - rclpy raises RMWError (and others) for bad bytes
            why = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
            raise PlaybackError(f"{m.topic}: message {index[m.topic]} (log time {m.log_time} ns) does not decode "
                                f"as {chosen[m.topic]}: {why}; nothing was published") from None
        index[m.topic] += 1


def play(node, bag, chosen: dict, events: list, rate: float, loop: bool, qos_depth: int,
         stop=lambda: False, wait_for_subscribers: int = 0, wait_timeout: float = 30.0,
         delay: float = 0.0) -> int:
    """Publish the events; returns the number of messages published."""
    publishers = {}
    for name, type_name in chosen.items():
        offered = bag.topics[name].offered_qos_profiles if name in bag.topics else []
        publishers[name] = node.create_publisher(message_class(type_name), name, replay_qos(offered, qos_depth))
    if wait_for_subscribers > 0:
        deadline = time.monotonic() + wait_timeout
        while any(p.get_subscription_count() < wait_for_subscribers for p in publishers.values()):
            if stop():
                return 0
            if time.monotonic() > deadline:
                missing = [t for t, p in publishers.items() if p.get_subscription_count() < wait_for_subscribers]
                raise TimeoutError(f"no subscriber on {', '.join(missing)} within {wait_timeout:g} s")
            time.sleep(0.01)
    if delay > 0:
        time.sleep(delay)
    published = 0
    gc.collect()
    gc.freeze()             # the bag's messages stay: no collector pass walks them mid-playback
    gc.disable()
    try:
        published = _publish_events(publishers, events, rate, loop, stop)
    finally:
        gc.enable()
    for p in publishers.values():
        p.wait_for_all_acked(Duration(seconds=5.0))
    return published


def _publish_events(publishers, events, rate, loop, stop) -> int:
    """The playback loop: each message at t0 + (its offset / rate), sleeping in slices of at most
    50 ms (so a signal stops it quickly); late messages go out at once, in order."""
    plan = [(t_ns / 1e9 / rate, publishers[topic].publish, data) for t_ns, topic, data in events]
    clock = time.perf_counter
    published = 0
    while True:
        t0 = clock()
        for target, publish, data in plan:
            ahead = t0 + target - clock()
            while ahead > 0:
                if stop():
                    return published
                time.sleep(ahead if ahead < 0.05 else 0.05)
                ahead = t0 + target - clock()
            publish(data)
            published += 1
            if published % 4096 == 0 and stop():
                return published
        if not loop or stop():
            return published


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m ttbi_record.player", description="Replay a ROS 2 MCAP bag.")
    p.add_argument("bag", help="rosbag2 folder or .mcap file")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--topics", nargs="+", default=None, metavar="PATTERN", help="topics to play (default: all)")
    p.add_argument("--exclude", nargs="+", default=[], metavar="PATTERN", help="topics not to play")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="start this many seconds after the bag's first message")
    p.add_argument("--loop", action="store_true", help="play again from the start at the end")
    p.add_argument("--timing", choices=("sim", "log"), default="sim",
                   help="sim (default): the spacing of the messages' header stamps (simulation time); "
                        "log: of their log times (the recording's wall clock)")
    p.add_argument("--clock", choices=("auto", "bag", "synth", "none"), default="auto",
                   help="/clock source (default auto: the bag's, else synthesised)")
    p.add_argument("--clock-hz", type=float, default=100.0, help="rate of a synthesised /clock (default 100)")
    p.add_argument("--qos-depth", type=int, default=SENSOR_QOS_DEPTH, help="KEEP_LAST depth of the publishers")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="start only when every topic has N subscribers")
    p.add_argument("--wait-timeout", type=float, default=30.0, metavar="S")
    p.add_argument("--delay", type=float, default=0.0, metavar="S", help="wait S s before the first message")
    p.add_argument("--linger", type=float, default=0.3, metavar="S", help="stay up S s after the last message")
    p.add_argument("--recover", action="store_true", help="play what is readable from a truncated bag")
    p.add_argument("--node-name", default="ttbi_player")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else ["player", *argv])
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    if not args.rate > 0:
        print(f"error: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return 2
    try:
        bag = open_bag(args.bag, recover=args.recover)
        for w in bag.warnings:
            print(f"warning: {w}", file=sys.stderr)
        chosen, events, notes = plan_playback(bag, args.topics, args.exclude, args.clock, args.clock_hz,
                                              args.start_offset, args.timing)
    except (BagReadError, PlaybackError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    span = events[-1][0] / 1e9 if events else 0.0
    print(f"playing {bag.path}: {len(events)} messages on {len(chosen)} topics, {span:.3f} s of "
          f"{'simulation' if args.timing == 'sim' else 'log'} time at rate {args.rate:g}{' (loop)' if args.loop else ''}", file=sys.stderr, flush=True)
    stop = {"signal": None}
    previous = install_stop_handlers(lambda signum: stop.__setitem__("signal", signum))
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.node_name)
    t0 = time.monotonic()
    code = 0
    published = 0
    try:
        published = play(node, bag, chosen, events, args.rate, args.loop, args.qos_depth,
                         stop=lambda: stop["signal"] is not None,
                         wait_for_subscribers=args.wait_for_subscribers, wait_timeout=args.wait_timeout,
                         delay=args.delay)
        end = time.monotonic() + args.linger
        while time.monotonic() < end and stop["signal"] is None:
            time.sleep(0.02)
    except TimeoutError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 1
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    print(f"played {published} messages in {time.monotonic() - t0:.2f} s"
          f"{' (stopped)' if stop['signal'] is not None else ''}", flush=True)
    return code


if __name__ == "__main__":
    raise SystemExit(main())
