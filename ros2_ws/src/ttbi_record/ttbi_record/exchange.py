"""The lockstep exchange of a twin run, read back from its bag as typed messages.

    python -m ttbi_record.exchange BAG [--step N] [--node vehicle|track_bridge]

A twin run with ``--record-exchange`` (scripts/run_twin.sh) has in its bag the waitset
transport's topics (ttbi_io.lockstep): ``/ttbi_lockstep/<node>/request`` typed
``ttbi_interfaces/srv/VehicleStep_Request`` or ``TrackBridgeStep_Request``, and
``.../reply`` typed ``..._Response``, every field named and documented in the .srv files.
:func:`read_exchange` gives each node's calls in the order they were made: each request with its
reply, decoded by ttbi_io.flat_cdr's layout of the type the bag names (attributes named as the
fields, sequences as numpy arrays), and the bytes as recorded. The pings before the first step
(mode MODE_PING) and the copies of a request sent again, or of its reply (the same bytes, the
same request_number), are left out and counted.

The command prints what the bag holds per node and, with ``--step N``, every request of step N
(a prediction of step N carries the commit of step N - 1: VehicleStep.srv) and its reply, field by
field. ttbi_record.exchange_replay compares a recorded exchange with the in-process run, step by
step. Exit codes: 0, 2 for a bag that is missing, unreadable or holds no exchange.
"""

from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass, field

import numpy as np
from ttbi_io.bag_reader import BagReadError, open_bag
from ttbi_io.cdr import CdrError
from ttbi_io.constants import LOCKSTEP_TOPIC_PREFIX, STEP_MODE_PING
from ttbi_io.flat_cdr import CdrLayout, FlatMessage
from ttbi_io.lockstep import reply_topic, request_number_of, request_topic
from ttbi_io.msg_definitions import MessageTypeError, message_class

NODES = ("vehicle", "track_bridge")


class ExchangeError(BagReadError):
    """A bag that holds no readable lockstep exchange (the message says why)."""


@dataclass
class Call:
    """One request of the exchange and its reply (None when the bag holds no reply to it)."""

    request: FlatMessage
    reply: FlatMessage | None
    request_data: bytes
    reply_data: bytes | None


@dataclass
class NodeExchange:
    """One node's side of the exchange, in the order of the requests (their request_number)."""

    node: str
    request_type: str               # e.g. 'ttbi_interfaces/srv/VehicleStep_Request'
    reply_type: str
    calls: list = field(default_factory=list)       # Call
    pings: int = 0                  # pings and their answers left out
    copies: int = 0                 # requests or replies recorded again (resent) and left out


def _layout(bag, topic: str) -> tuple:
    """(type name, CdrLayout) of a lockstep topic of the bag."""
    type_name = bag.topics[topic].type
    try:
        return type_name, CdrLayout(message_class(type_name))
    except (MessageTypeError, TypeError) as exc:
        raise ExchangeError(f"{bag.path}: {topic} is of type {type_name}, which this checkout cannot decode: "
                            f"{exc}") from None


def _decode(layout: CdrLayout, topic: str, number: int, data: bytes) -> FlatMessage:
    try:
        return layout.decode(data)
    except CdrError as exc:
        raise ExchangeError(f"{topic}: the message of request_number {number} does not decode: {exc}") from None


def read_exchange(path, recover: bool = False) -> dict:
    """{node: NodeExchange} of the nodes whose lockstep topics the bag holds (module doc).
    ExchangeError when it holds none, or a message does not decode as its type."""
    bag = open_bag(path, recover=recover)
    found = {}
    for node in NODES:
        topics = (request_topic(node), reply_topic(node))
        if topics[0] not in bag.topics:
            continue
        if topics[1] not in bag.topics:
            raise ExchangeError(f"{bag.path}: {topics[0]} is recorded but {topics[1]} is not")
        (request_type, request_layout), (reply_type, reply_layout) = _layout(bag, topics[0]), _layout(bag, topics[1])
        requests, replies = {}, {}
        exchange = NodeExchange(node, request_type, reply_type)
        for index, message in enumerate(bag.messages(list(topics))):
            data = bytes(message.data)
            try:
                number = request_number_of(data)
            except struct.error:
                raise ExchangeError(f"{message.topic}: message {index} (log time {message.log_time} ns) is "
                                    f"{len(data)} bytes, too short for a step service's message") from None
            kept = requests if message.topic == topics[0] else replies
            if number in kept:
                exchange.copies += 1
                continue
            kept[number] = data
        for number in sorted(requests):
            data = requests[number]
            request = _decode(request_layout, topics[0], number, data)
            reply_data = replies.pop(number, None)
            if request.mode == STEP_MODE_PING:
                exchange.pings += 1
                continue
            reply = None if reply_data is None else _decode(reply_layout, topics[1], number, reply_data)
            exchange.calls.append(Call(request, reply, data, reply_data))
        found[node] = exchange
    if not found:
        raise ExchangeError(f"{bag.path} holds no lockstep topics ({LOCKSTEP_TOPIC_PREFIX}**): record the twin with "
                            "scripts/run_twin.sh --record-exchange")
    return found


def describe(message: FlatMessage | None, indent: str = "    ") -> str:
    """The fields of a message, one a line (arrays in full up to 12 values)."""
    if message is None:
        return f"{indent}(no reply recorded)"
    lines = []
    for name, value in vars(message).items():
        if isinstance(value, np.ndarray):
            shown = np.array2string(value, precision=17, threshold=12, max_line_width=200)
            value = f"[{value.size}] {shown}"
        lines.append(f"{indent}{name}: {value}")
    return "\n".join(lines)


def _summary_line(exchange: NodeExchange) -> str:
    steps = [c.request.step for c in exchange.calls]
    unanswered = sum(c.reply is None for c in exchange.calls)
    return (f"{exchange.node}: {len(exchange.calls)} requests ({exchange.request_type}), steps "
            f"{min(steps) if steps else '-'}-{max(steps) if steps else '-'}, {unanswered} without a recorded "
            f"reply; {exchange.pings} ping(s) and {exchange.copies} resent copies left out")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ttbi_record.exchange",
                                     description="The twin's recorded lockstep exchange, as typed messages.")
    parser.add_argument("bag", help="bag folder or .mcap file of a run with --record-exchange")
    parser.add_argument("--step", type=int, default=None, help="print every request of this step and its reply")
    parser.add_argument("--node", choices=NODES, default=None, help="only this node's side")
    parser.add_argument("--recover", action="store_true", help="read a truncated bag up to its last good chunk")
    args = parser.parse_args(argv)
    try:
        exchange = read_exchange(args.bag, args.recover)
    except BagReadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.node is not None and args.node not in exchange:
        print(f"error: --node: got {args.node}; the bag holds the exchange of {', '.join(exchange)}", file=sys.stderr)
        return 2
    for node, side in exchange.items():
        if args.node not in (None, node):
            continue
        print(_summary_line(side))
        if args.step is None:
            continue
        calls = [c for c in side.calls if c.request.step == args.step]
        if not calls:
            print(f"  no request of step {args.step}")
        for call in calls:
            print(f"  request {call.request.request_number} (mode {call.request.mode}):")
            print(describe(call.request))
            print("  reply:")
            print(describe(call.reply))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
