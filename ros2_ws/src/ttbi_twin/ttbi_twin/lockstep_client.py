"""The coordinator's side of the lockstep transport (ttbi_io.lockstep: the topics, their types
and the nodes' side): one wait set over the reply topics of both links, and a link per node with
the interface of ros_proxies.ServiceLink. A request not answered after RESEND_AFTER_S is sent
again (the topics are best effort; ttbi_io.lockstep).

A link of a recorded exchange also keeps a digest of what it sent and received
(:class:`ExchangeDigest`: the number of requests and the SHA-256 of their bytes, and of their
replies', in the order they were sent and answered, one request in flight per link; pings left
out), which the coordinator writes into summary.json, so that a recording can be checked against
what the coordinator saw."""

from __future__ import annotations

import hashlib
import time

from ttbi_io.cdr import ENCAPSULATION_HEADER
from ttbi_io.constants import STEP_MODE_PING
from ttbi_io.flat_cdr import CdrLayout
from ttbi_io.lockstep import (LOCKSTEP_QOS, RESEND_AFTER_S, WAIT_SLICE_S, check_step_service, ignore_message,
                              lockstep_qos, reply_topic, request_number_of, request_topic)
from ttbi_io.rclpy_waitset import EntityWaitSet, take_raw

from .ros_proxies import PendingCall


class ReplyHub:
    """The coordinator's one wait set over the reply topics of all its links."""

    def __init__(self, node):
        self.node = node
        self.links = []
        self.idle = []              # work to do while waiting for replies (callables; in order)
        self._wait_set = None

    def add(self, link: "TopicLink") -> None:
        self.links.append(link)
        self._wait_set = EntityWaitSet(self.node.context, [link.subscription for link in self.links])

    def pump(self, timeout_s: float = WAIT_SLICE_S) -> bool:
        """Hand every reply there is to its link; if there is none, do the idle work, and then
        wait up to ``timeout_s`` for replies. False when none came.

        Before the wait only the links that expect a reply are looked at, each until its reply
        came (a take that finds nothing costs as much as one that finds a message); after it,
        every link that the wait found ready is emptied, so that a late copy of an answer
        cannot keep the wait set ready."""
        if self._take(self.links, expected_only=True):
            return True
        if self.idle:
            self.run_idle()
            if self._take(self.links, expected_only=True):
                return True
        ready, _ = self._wait_set.wait(timeout_s)
        return self._take([link for link in self.links if link.subscription in ready], expected_only=False)

    def run_idle(self) -> None:
        """Do the idle work queued so far (the coordinator's sample publications)."""
        while self.idle:
            self.idle.pop(0)()

    @staticmethod
    def _take(links, expected_only: bool) -> bool:
        """Hand each link its replies until none is left (``expected_only``: or it expects none)."""
        took = False
        for link in links:
            while (not expected_only or link.expecting()) and (data := take_raw(link.subscription)) is not None:
                link.on_reply(data)
                took = True
        return took

    def connect(self, deadline: float, ping_period_s: float = 0.1) -> None:
        """Ping every link until it answers (both directions matched); TimeoutError naming the
        nodes that did not answer by ``deadline`` (time.monotonic)."""
        next_ping = 0.0
        while not all(link.connected for link in self.links):
            now = time.monotonic()
            if now > deadline:
                silent = [link.peer for link in self.links if not link.connected]
                raise TimeoutError(f"no answer on the lockstep topics from the {' and '.join(silent)} node")
            if now >= next_ping:
                for link in self.links:
                    if not link.connected:
                        link.ping()
                next_ping = now + ping_period_s
            self.pump(min(WAIT_SLICE_S, ping_period_s))


class ExchangeDigest:
    """What one link sent and received (module doc): the count of requests, the SHA-256 of
    their serialized bytes one after the other, and that of their replies'."""

    def __init__(self):
        self.requests = 0
        self._requests = hashlib.sha256()
        self._replies = hashlib.sha256()

    def sent(self, data: bytes) -> None:
        self.requests += 1
        self._requests.update(data)

    def received(self, data) -> None:
        self._replies.update(data)

    def summary(self) -> dict:
        return {"requests": self.requests, "requests_sha256": self._requests.hexdigest(),
                "replies_sha256": self._replies.hexdigest()}


class ReplySlot:
    """A request on its way over a TopicLink, with the interface of an rclpy Future that
    ros_proxies.PendingCall uses (``done``, ``result``)."""

    __slots__ = ("link", "number", "data", "sent", "reply")

    def __init__(self, link: "TopicLink", number: int, data: bytes):
        self.link = link
        self.number = number
        self.data = data                    # the request's bytes
        self.sent = time.monotonic()        # s, when they last went out
        self.reply = None

    def done(self) -> bool:
        return self.reply is not None

    def result(self):
        return self.link.response_layout.decode(self.reply)


class TopicLink:
    """One node's step service, reached over its lockstep topic pair; the interface of
    ros_proxies.ServiceLink (``new_request``, ``send``, ``call``, ``wait_a_little``, ``cancel``).
    ``recorded``: the request topic's QoS for a recorded exchange, and a digest kept (module doc)."""

    def __init__(self, node, hub: ReplyHub, srv_type, node_key: str, service: str, peer: str, call_timeout_s: float,
                 recorded: bool = False):
        check_step_service(srv_type)
        self.node = node
        self.hub = hub
        self.srv_type = srv_type
        self.service = service
        self.peer = peer
        self.call_timeout_s = call_timeout_s
        self.request_layout = CdrLayout(srv_type.Request)
        self.response_layout = CdrLayout(srv_type.Response)
        self.publisher = node.create_publisher(srv_type.Request, request_topic(node_key), lockstep_qos(recorded))
        self.subscription = node.create_subscription(srv_type.Response, reply_topic(node_key), ignore_message,
                                                     LOCKSTEP_QOS, raw=True)
        self.digest = ExchangeDigest() if recorded else None
        self.connected = False
        self._number = time.monotonic_ns()    # request numbers grow across coordinators (ttbi_io.lockstep)
        self._waiting = {}          # request number -> ReplySlot
        self._pings = set()         # the numbers of the pings sent
        self.resent = 0             # requests sent again
        hub.add(self)

    def new_request(self):
        return self.request_layout.new()

    def send(self, request):
        self._number += 1
        request.request_number = self._number
        slot = ReplySlot(self, self._number, self.request_layout.encode(request))
        self._waiting[slot.number] = slot
        self.publisher.publish(slot.data)
        if self.digest is not None:
            self.digest.sent(slot.data)
        return PendingCall(self, slot, request)

    def call(self, request):
        return self.send(request).response()

    def wait_a_little(self) -> None:
        if not self.hub.pump():
            self.resend_overdue()

    def resend_overdue(self) -> None:
        """Send again every request that has waited RESEND_AFTER_S since it last went out."""
        now = time.monotonic()
        for slot in self._waiting.values():
            if now - slot.sent > RESEND_AFTER_S:
                if not self.resent:
                    self.node.get_logger().info(
                        f"the {self.peer} node had not answered a request after {RESEND_AFTER_S:g} s: sent it "
                        "again (the lockstep topics are best effort; later resends are counted, not logged)")
                self.resent += 1
                slot.sent = now
                self.publisher.publish(slot.data)

    def expecting(self) -> bool:
        """A reply is due: the answer to a request on its way, or the ping's before the first."""
        return bool(self._waiting) or not self.connected

    def cancel(self, slot: ReplySlot) -> None:
        self._waiting.pop(slot.number, None)

    def ping(self) -> None:
        self._number += 1
        ping = self.request_layout.new()
        ping.request_number, ping.mode = self._number, STEP_MODE_PING
        self._pings.add(self._number)
        self.publisher.publish(self.request_layout.encode(ping))

    def on_reply(self, data: bytes) -> None:
        if data[:len(ENCAPSULATION_HEADER)] != ENCAPSULATION_HEADER or len(data) < 12:
            self.node.get_logger().warning(f"dropped a reply from the {self.peer} node: not little-endian plain CDR "
                                           f"of {self.srv_type.__name__}_Response")
            return
        number = request_number_of(data)
        slot = self._waiting.pop(number, None)
        if slot is not None:
            slot.reply = bytearray(data)
            if self.digest is not None:
                self.digest.received(data)
        elif number in self._pings:
            self.connected = True
