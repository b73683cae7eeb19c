"""The lockstep transport of the twin: a request/reply topic pair per node, raw bytes, no executor.

Two transports carry the STM exchange between the coordinator and the vehicle and track-bridge
nodes (ROS parameter ``transport`` of all three; docs/twin.md):

- ``executor``: the step services (ttbi_interfaces VehicleStep, TrackBridgeStep) through rclpy's
  executor, as any ROS 2 client would call them;
- ``waitset`` (default): the same request and response fields as raw fixed-layout bytes
  (ttbi_io.flat_wire) on two topics per node, ``/ttbi_lockstep/<node>/request`` and
  ``.../reply``, each side waiting on a wait set of just the entities it serves
  (ttbi_io.rclpy_waitset) instead of spinning an executor. The nodes answer their services
  (handshake, step, parameters) from the same loop, so a tool may still call them by hand.

The topics are outside /ttbi, so neither the recorder nor the dashboard takes them. Every frame
carries a request number; a reply answers the request of that number, anything else is dropped.
Before the first request the coordinator pings each node until a pong comes back, which proves
that both directions are matched (a volatile topic loses what is sent before that).

The topics are best effort: with one frame in flight per node, DDS's reliable delivery had
nothing to repair, but its acknowledgements kept an event thread busy in every process (about
0.17 ms of CPU a step over the three, BENCHMARKS.md). Delivery is made sure here instead: the
coordinator sends a request again when its answer is ``RESEND_AFTER_S`` late
(ttbi_twin.lockstep_client), and a node answers a request it has answered already with the same
reply again, without stepping twice, and drops a request older than that (a late copy).
Request numbers grow over the life of the machine (they start at the monotonic clock's
nanoseconds), so a new coordinator's requests are never taken for a former one's.

This module has the wire's topics and QoS and the nodes' side (LockstepServer); the coordinator's
side is ttbi_twin.lockstep_client.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import UInt8MultiArray

from .flat_wire import KIND_CALL, KIND_PING, KIND_PONG, KIND_REPLY, FlatLayout, WireError, frame, unframe
from .rclpy_waitset import EntityWaitSet, serve_request, take_raw

TRANSPORT_EXECUTOR = "executor"
TRANSPORT_WAITSET = "waitset"
TRANSPORTS = (TRANSPORT_EXECUTOR, TRANSPORT_WAITSET)
DEFAULT_TRANSPORT = TRANSPORT_WAITSET

LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
WAIT_SLICE_S = 0.05        # s: longest single wait, so that timeouts and shutdown are seen
RESEND_AFTER_S = 0.25      # s: a request not answered after this long is sent again (module doc)


def request_topic(node_key: str) -> str:
    """The topic a node takes its lockstep requests from (``node_key``: vehicle, track_bridge)."""
    return f"/ttbi_lockstep/{node_key}/request"


def reply_topic(node_key: str) -> str:
    return f"/ttbi_lockstep/{node_key}/reply"


def ignore_message(_message) -> None:
    """The callback of a subscription that no executor spins (its messages are taken raw)."""


# ---------------------------------------------------------------------------- the nodes' side

class LockstepServer:
    """A node's loop: its lockstep requests and its services, from one wait set, until shutdown.

    ``handler(request, response)`` is the node's step callback (the one its step service
    runs), given FlatMessages instead of rosidl objects. A node with ``publish_after_reply``
    (a callable) gets it called after each reply went out: its sensor messages leave the
    critical path. A request of the number last answered gets that reply again; one of a lower
    number is dropped (module doc); ``resent`` and ``dropped`` count them.
    """

    def __init__(self, node, srv_type, node_key: str, handler):
        self.node = node
        self.handler = handler
        self.request_layout = FlatLayout(srv_type.Request)
        self.response_layout = FlatLayout(srv_type.Response)
        self.subscription = node.create_subscription(UInt8MultiArray, request_topic(node_key), ignore_message,
                                                     LOCKSTEP_QOS, raw=True)
        self.publisher = node.create_publisher(UInt8MultiArray, reply_topic(node_key), LOCKSTEP_QOS)
        self.after_reply = getattr(node, "publish_after_reply", None)
        self.last_number = -1           # the request last answered, and its reply frame
        self.last_reply = b""
        self.resent = 0
        self.dropped = 0

    def spin(self, stop_requested=lambda: False) -> None:
        """Serve until the node's context is shut down (SIGINT, SIGTERM) or ``stop_requested()``."""
        context = self.node.context
        wait_set = EntityWaitSet(context, [self.subscription], list(self.node.services))
        while context.ok() and not stop_requested():
            ready_subs, ready_services = wait_set.wait(WAIT_SLICE_S * 2)
            for service in ready_services:
                serve_request(service)
            # One frame a wait: a frame left behind keeps the wait set ready (tests/test_lockstep.py),
            # and a take that finds nothing costs as much as one that finds a frame.
            if ready_subs and (data := take_raw(self.subscription)) is not None:
                self.answer(data)

    def answer(self, data: bytes) -> None:
        try:
            number, kind, offset, end = unframe(data)
            if kind == KIND_PING:
                self.publisher.publish(frame(number, KIND_PONG))
                return
            if kind != KIND_CALL:
                raise WireError(f"frame kind {kind}: expected a call ({KIND_CALL}) or a ping ({KIND_PING})")
            if number <= self.last_number:
                if number == self.last_number:       # its reply was lost or late: the same again
                    self.resent += 1
                    self.publisher.publish(self.last_reply)
                else:
                    self.dropped += 1
                return
            request = self.request_layout.decode(bytearray(data), offset, end)
        except WireError as exc:
            self.node.get_logger().error(f"dropped a lockstep request: {exc}")
            return
        response = self.response_layout.new()
        self.handler(request, response)
        reply = frame(number, KIND_REPLY, self.response_layout.encode(response))
        self.last_number, self.last_reply = number, reply
        self.publisher.publish(reply)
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
    import rclpy

    from .ros_support import spin_node

    def spin(node) -> None:
        if node.transport == TRANSPORT_WAITSET:
            LockstepServer(node, srv_type, node_key, node.on_step).spin()
        else:
            rclpy.spin(node)

    return spin_node(make_node, args, spin)
