"""The lockstep transport of the twin: a request/reply topic pair per node, raw bytes, no executor.

Two transports carry the STM exchange between the coordinator and the vehicle and track-bridge
nodes (ROS parameter ``transport`` of all three; docs/twin.md):

- ``executor``: the step services (ttbi_interfaces VehicleStep, TrackBridgeStep) through rclpy's
  executor, as any ROS 2 client would call them;
- ``waitset`` (default): the same request and response fields as raw fixed-layout bytes
  (ttbi_twin.flat_wire) on two topics per node, ``/ttbi_lockstep/<node>/request`` and
  ``.../reply``, each side waiting on a wait set of just the entities it serves
  (ttbi_twin.rclpy_waitset) instead of spinning an executor. The nodes answer their services
  (handshake, step, parameters) from the same loop, so a tool may still call them by hand.

The topics are outside /ttbi, so neither the recorder nor the dashboard takes them. Every frame
carries a request number; a reply answers the request of that number, anything else is dropped.
Before the first request the coordinator pings each node until a pong comes back, which proves
that both directions are matched (a volatile topic loses what is sent before that).
"""

from __future__ import annotations

import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt8MultiArray

from .flat_wire import KIND_CALL, KIND_PING, KIND_PONG, KIND_REPLY, FlatLayout, WireError, frame, unframe
from .rclpy_waitset import EntityWaitSet, serve_request, take_raw

TRANSPORT_EXECUTOR = "executor"
TRANSPORT_WAITSET = "waitset"
TRANSPORTS = (TRANSPORT_EXECUTOR, TRANSPORT_WAITSET)
DEFAULT_TRANSPORT = TRANSPORT_WAITSET

LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
WAIT_SLICE_S = 0.05        # s: longest single wait, so that timeouts and shutdown are seen


def request_topic(node_key: str) -> str:
    """The topic a node takes its lockstep requests from (``node_key``: vehicle, track_bridge)."""
    return f"/ttbi_lockstep/{node_key}/request"


def reply_topic(node_key: str) -> str:
    return f"/ttbi_lockstep/{node_key}/reply"


# ---------------------------------------------------------------------------- the coordinator's side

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

    def pump(self, timeout_s: float = WAIT_SLICE_S) -> None:
        """Hand every reply there is to its link; if there is none, do the idle work, and then
        wait up to ``timeout_s`` for replies."""
        if self._take_all(self.links):
            return
        if self.idle:
            self.run_idle()
            if self._take_all(self.links):
                return
        ready, _ = self._wait_set.wait(timeout_s)
        self._take_all([link for link in self.links if link.subscription in ready])

    def run_idle(self) -> None:
        """Do the idle work queued so far (the coordinator's sample publications)."""
        while self.idle:
            self.idle.pop(0)()

    @staticmethod
    def _take_all(links) -> bool:
        took = False
        for link in links:
            while (data := take_raw(link.subscription)) is not None:
                link.on_frame(data)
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


class ReplySlot:
    """A request on its way over a TopicLink, with the interface of an rclpy Future that
    ros_proxies.PendingCall uses (``done``, ``result``)."""

    __slots__ = ("link", "number", "data")

    def __init__(self, link: "TopicLink", number: int):
        self.link = link
        self.number = number
        self.data = None

    def done(self) -> bool:
        return self.data is not None

    def result(self):
        data, offset, end = self.data
        return self.link.response_layout.decode(data, offset, end)


class TopicLink:
    """One node's step service, reached over its lockstep topic pair; the interface of
    ros_proxies.ServiceLink (``new_request``, ``send``, ``call``, ``wait_a_little``, ``cancel``)."""

    def __init__(self, node, hub: ReplyHub, srv_type, node_key: str, service: str, peer: str, call_timeout_s: float):
        self.node = node
        self.hub = hub
        self.srv_type = srv_type
        self.service = service
        self.peer = peer
        self.call_timeout_s = call_timeout_s
        self.request_layout = FlatLayout(srv_type.Request)
        self.response_layout = FlatLayout(srv_type.Response)
        self.publisher = node.create_publisher(UInt8MultiArray, request_topic(node_key), LOCKSTEP_QOS)
        self.subscription = node.create_subscription(UInt8MultiArray, reply_topic(node_key), _ignore, LOCKSTEP_QOS,
                                                     raw=True)
        self.connected = False
        self._number = 0
        self._waiting = {}          # request number -> ReplySlot
        hub.add(self)

    def new_request(self):
        return self.request_layout.new()

    def send(self, request):
        from .ros_proxies import PendingCall
        self._number += 1
        slot = ReplySlot(self, self._number)
        self._waiting[slot.number] = slot
        self.publisher.publish(frame(slot.number, KIND_CALL, self.request_layout.encode(request)))
        return PendingCall(self, slot, request)

    def call(self, request):
        return self.send(request).response()

    def wait_a_little(self) -> None:
        self.hub.pump()

    def cancel(self, slot: ReplySlot) -> None:
        self._waiting.pop(slot.number, None)

    def ping(self) -> None:
        self._number += 1
        self.publisher.publish(frame(self._number, KIND_PING))

    def on_frame(self, data: bytes) -> None:
        try:
            number, kind, offset, end = unframe(data)
        except WireError as exc:
            self.node.get_logger().warning(f"dropped a frame from the {self.peer} node: {exc}")
            return
        if kind == KIND_PONG:
            self.connected = True
        elif kind == KIND_REPLY:
            slot = self._waiting.pop(number, None)
            if slot is not None:
                slot.data = (bytearray(data), offset, end)


def _ignore(_message) -> None:
    """The callback of a subscription that no executor spins (its messages are taken raw)."""


# ---------------------------------------------------------------------------- the nodes' side

class LockstepServer:
    """A node's loop: its lockstep requests and its services, from one wait set, until shutdown.

    ``handler(request, response)`` is the node's step callback (the one its step service
    runs), given FlatMessages instead of rosidl objects. A node with ``publish_after_reply``
    (a callable) gets it called after each reply went out: its sensor messages leave the
    critical path.
    """

    def __init__(self, node, srv_type, node_key: str, handler):
        self.node = node
        self.handler = handler
        self.request_layout = FlatLayout(srv_type.Request)
        self.response_layout = FlatLayout(srv_type.Response)
        self.subscription = node.create_subscription(UInt8MultiArray, request_topic(node_key), _ignore,
                                                     LOCKSTEP_QOS, raw=True)
        self.publisher = node.create_publisher(UInt8MultiArray, reply_topic(node_key), LOCKSTEP_QOS)
        self.after_reply = getattr(node, "publish_after_reply", None)

    def spin(self, stop_requested=lambda: False) -> None:
        """Serve until the node's context is shut down (SIGINT, SIGTERM) or ``stop_requested()``."""
        context = self.node.context
        wait_set = EntityWaitSet(context, [self.subscription], list(self.node.services))
        while context.ok() and not stop_requested():
            ready_subs, ready_services = wait_set.wait(WAIT_SLICE_S * 2)
            for service in ready_services:
                serve_request(service)
            if ready_subs:
                while (data := take_raw(self.subscription)) is not None:
                    self.answer(data)

    def answer(self, data: bytes) -> None:
        try:
            number, kind, offset, end = unframe(data)
            if kind == KIND_PING:
                self.publisher.publish(frame(number, KIND_PONG))
                return
            if kind != KIND_CALL:
                raise WireError(f"frame kind {kind}: expected a call ({KIND_CALL}) or a ping ({KIND_PING})")
            request = self.request_layout.decode(bytearray(data), offset, end)
        except WireError as exc:
            self.node.get_logger().error(f"dropped a lockstep request: {exc}")
            return
        response = self.response_layout.new()
        self.handler(request, response)
        self.publisher.publish(frame(number, KIND_REPLY, self.response_layout.encode(response)))
        if self.after_reply is not None:
            self.after_reply()


# ---------------------------------------------------------------------------- a node's parameter and main()

def declare_transport(node) -> str:
    """Declare and check the ROS parameter ``transport`` (module doc); a bad value is a
    ScenarioError naming it (exit 2)."""
    from ttbi_common.scenario import ScenarioError
    value = node.declare_parameter("transport", DEFAULT_TRANSPORT).value
    if value not in TRANSPORTS:
        raise ScenarioError("transport", value, f"expected one of {', '.join(TRANSPORTS)}")
    return value


def spin_lockstep_node(make_node, srv_type, node_key: str, args=None) -> int:
    """ttbi_io.ros_support.spin_node for a node of the lockstep, by its ``transport`` parameter:
    executor, rclpy.spin; waitset, a LockstepServer with ``node.on_step`` as the handler. Exit
    code 0 on a clean shutdown (Ctrl-C, SIGTERM), 2 for a scenario or parameter error (printed)."""
    import signal
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from ttbi_common.scenario import ScenarioError

    # rclpy's handlers shut the context down on SIGINT and SIGTERM and chain to the handler
    # installed before them: a no-op for SIGTERM, so that the process exits 0 (as spin_node).
    signal.signal(signal.SIGTERM, lambda _signum, _frame: None)
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        if node.transport == TRANSPORT_WAITSET:
            LockstepServer(node, srv_type, node_key, node.on_step).spin()
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
