"""The lockstep transport of the twin: a request/reply topic pair per node, no executor.

Two transports carry the STM exchange between the coordinator and the vehicle and track-bridge
nodes (ROS parameter ``transport`` of all three; docs/twin.md):

- ``executor``: the step services (ttbi_interfaces VehicleStep, TrackBridgeStep) through rclpy's
  executor, as any ROS 2 client would call them;
- ``waitset`` (default): the services' own request and response messages
  (``ttbi_interfaces/srv/VehicleStep_Request`` and ``_Response``, ``TrackBridgeStep_*``) on two
  topics per node, ``/ttbi_lockstep/<node>/request`` and ``.../reply``, serialized by
  ttbi_io.flat_cdr, each side waiting on a wait set of just the entities it serves
  (ttbi_io.rclpy_waitset) instead of spinning an executor. The nodes answer their services
  (handshake, step, parameters) from the same loop, so a tool may still call them by hand.

The topics are outside /ttbi, so the recorder takes them only when asked (the twin's
``--record-exchange``: ttbi_record.exchange reads them back). Every request carries its
``request_number`` and its reply the same one; a reply to any other number is dropped. Before
the first request the coordinator pings each node (a request of mode MODE_PING) until the
answer comes back, which proves that both directions are matched (a volatile topic loses what
is sent before that).

The topics are best effort: with one message in flight per node, DDS's reliable delivery had
nothing to repair, but its acknowledgements kept an event thread busy in every process (about
0.17 ms of CPU a step over the three, BENCHMARKS.md). Delivery is made sure here instead: the
coordinator sends a request again when its answer is ``RESEND_AFTER_S`` late
(ttbi_twin.lockstep_client), and a node answers a request it has answered already with the same
reply again, without stepping twice, and drops a request older than that (a late copy).
Request numbers grow over the life of the machine (they start at the monotonic clock's
nanoseconds), so a new coordinator's requests are never taken for a former one's. A twin whose
exchange is recorded (ROS parameter ``record_exchange`` of all three) publishes the topics
reliable and transient-local with a history of RECORDED_QOS_DEPTH messages instead, so that
the recorder, a reliable subscriber, gets every message, those sent before it subscribed too.

This module has the topics, their types and QoS and the nodes' side (LockstepServer); the
coordinator's side is ttbi_twin.lockstep_client.
"""

from __future__ import annotations

import struct

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .cdr import ENCAPSULATION_HEADER, CdrError
from .constants import LOCKSTEP_TOPIC_PREFIX, STEP_MODE_PING
from .flat_cdr import CdrLayout
from .rclpy_waitset import EntityWaitSet, serve_request, take_raw

TRANSPORT_EXECUTOR = "executor"
TRANSPORT_WAITSET = "waitset"
TRANSPORTS = (TRANSPORT_EXECUTOR, TRANSPORT_WAITSET)
DEFAULT_TRANSPORT = TRANSPORT_WAITSET

LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=64, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)
RECORDED_QOS_DEPTH = 10_000    # messages: more than the requests of the default run sent before a recorder subscribes
RECORDED_LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORDED_QOS_DEPTH,
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
WAIT_SLICE_S = 0.05        # s: longest single wait, so that timeouts and shutdown are seen
RESEND_AFTER_S = 0.25      # s: a request not answered after this long is sent again (module doc)

# The fields every message of the exchange starts with, right after the encapsulation header: a
# request's request_number and mode, a response's request_number (checked by check_step_service).
REQUEST_NUMBER = struct.Struct("<Q")
REQUEST_NUMBER_AND_MODE = struct.Struct("<QB")
_FIELDS_OFFSET = len(ENCAPSULATION_HEADER)


def request_topic(node_key: str) -> str:
    """The topic a node takes its lockstep requests from (``node_key``: vehicle, track_bridge)."""
    return f"{LOCKSTEP_TOPIC_PREFIX}{node_key}/request"


def reply_topic(node_key: str) -> str:
    return f"{LOCKSTEP_TOPIC_PREFIX}{node_key}/reply"


def lockstep_qos(recorded: bool) -> QoSProfile:
    """The QoS of the lockstep topics' publishers: best effort, or for a recorded exchange
    reliable and transient-local (module doc). Subscribers are best effort either way."""
    return RECORDED_LOCKSTEP_QOS if recorded else LOCKSTEP_QOS


def check_step_service(srv_type) -> None:
    """TypeError unless ``srv_type`` is a step service as the transport needs it: the request
    begins with ``uint64 request_number`` and ``uint8 mode``, the response with ``uint64
    request_number``, and MODE_PING is STEP_MODE_PING."""
    request = list(srv_type.Request.get_fields_and_field_types().items())[:2]
    response = list(srv_type.Response.get_fields_and_field_types().items())[:1]
    if (request != [("request_number", "uint64"), ("mode", "uint8")]
            or response != [("request_number", "uint64")]
            or getattr(srv_type.Request, "MODE_PING", None) != STEP_MODE_PING):
        raise TypeError(f"{srv_type.__name__} is not a lockstep step service: its request must begin with uint64 "
                        "request_number and uint8 mode, its response with uint64 request_number, and "
                        f"MODE_PING={STEP_MODE_PING}")


def request_number_of(data) -> int:
    """The request_number of a serialized request or response of a step service."""
    return REQUEST_NUMBER.unpack_from(data, _FIELDS_OFFSET)[0]


def ignore_message(_message) -> None:
    """The callback of a subscription that no executor spins (its messages are taken raw)."""


# ---------------------------------------------------------------------------- the nodes' side

class LockstepServer:
    """A node's loop: its lockstep requests and its services, from one wait set, until shutdown.

    ``handler(request, response)`` is the node's step callback (the one its step service
    runs), given FlatMessages instead of rosidl objects. A node with ``publish_after_reply``
    (a callable) gets it called after each reply went out: its sensor messages leave the
    critical path. A request of the number last answered gets that reply again; one of a lower
    number is dropped (module doc); ``resent`` and ``dropped`` count them. ``recorded``: the
    reply topic's QoS for a recorded exchange (lockstep_qos).
    """

    def __init__(self, node, srv_type, node_key: str, handler, recorded: bool = False):
        check_step_service(srv_type)
        self.node = node
        self.handler = handler
        self.request_layout = CdrLayout(srv_type.Request)
        self.response_layout = CdrLayout(srv_type.Response)
        self.subscription = node.create_subscription(srv_type.Request, request_topic(node_key), ignore_message,
                                                     LOCKSTEP_QOS, raw=True)
        self.publisher = node.create_publisher(srv_type.Response, reply_topic(node_key), lockstep_qos(recorded))
        self.after_reply = getattr(node, "publish_after_reply", None)
        self.last_number = -1           # the request last answered, and its reply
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
            # One message a wait: a message left behind keeps the wait set ready
            # (tests/test_lockstep.py), and a take that finds nothing costs as much as one that finds one.
            if ready_subs and (data := take_raw(self.subscription)) is not None:
                self.answer(data)

    def answer(self, data: bytes) -> None:
        try:
            if data[:_FIELDS_OFFSET] != ENCAPSULATION_HEADER:
                raise CdrError(f"not little-endian plain CDR (encapsulation {bytes(data[:_FIELDS_OFFSET]).hex()})")
            number, mode = REQUEST_NUMBER_AND_MODE.unpack_from(data, _FIELDS_OFFSET)
            if mode == STEP_MODE_PING:
                pong = self.response_layout.new()
                pong.request_number, pong.ok = number, True
                self.publisher.publish(self.response_layout.encode(pong))
                return
            if number <= self.last_number:
                if number == self.last_number:       # its reply was lost or late: the same again
                    self.resent += 1
                    self.publisher.publish(self.last_reply)
                else:
                    self.dropped += 1
                return
            request = self.request_layout.decode(bytearray(data))
        except (CdrError, struct.error) as exc:
            self.node.get_logger().error(f"dropped a lockstep request: {exc}")
            return
        response = self.response_layout.new()
        self.handler(request, response)
        response.request_number = number
        reply = self.response_layout.encode(response)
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


def declare_record_exchange(node) -> bool:
    """Declare and check the ROS parameter ``record_exchange`` (module doc: the lockstep topics'
    QoS for a recorder); anything but true or false is a ScenarioError naming it (exit 2)."""
    from rcl_interfaces.msg import ParameterDescriptor
    from ttbi_common.scenario import ScenarioError
    value = node.declare_parameter("record_exchange", False, ParameterDescriptor(dynamic_typing=True)).value
    if not isinstance(value, bool):
        raise ScenarioError("record_exchange", value, "expected true or false")
    return value


def spin_lockstep_node(make_node, srv_type, node_key: str, args=None) -> int:
    """ttbi_io.ros_support.spin_node for a node of the lockstep, by its ``transport`` parameter:
    executor, rclpy.spin; waitset, a LockstepServer with ``node.on_step`` as the handler (and
    the QoS of the ``record_exchange`` parameter). Exit code 0 on a clean shutdown (Ctrl-C,
    SIGTERM), 2 for a scenario or parameter error (printed)."""
    import rclpy

    from .ros_support import spin_node

    def spin(node) -> None:
        recorded = declare_record_exchange(node)
        if node.transport == TRANSPORT_WAITSET:
            LockstepServer(node, srv_type, node_key, node.on_step, recorded).spin()
        else:
            rclpy.spin(node)

    return spin_node(make_node, args, spin)
