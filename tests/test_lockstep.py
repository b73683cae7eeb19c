"""The twin's lockstep transport (ttbi_io.lockstep, ttbi_twin.lockstep_client): the step services' request and
response messages, serialized by ttbi_io.flat_cdr, over a topic pair per node, waited for on a wait set of its own
instead of rclpy's executor.

- the rclpy internals it relies on are there (and a missing one is named loudly);
- the CDR layout carries every field of the step services' requests and responses: rclpy deserializes what it
  encodes and it decodes what rclpy serializes, field for field and bit for bit;
- a round trip through the wait sets in this process: ping, a call, a service answered from the
  same loop; a request or a reply lost on the (best-effort) topics is sent again and the node
  steps once;
- the twin with ``transport`` waitset gives bit for bit the histories of the twin with the
  executor (the step services), and both those of the in-process runner.
"""

import array
import json
import threading
import time

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.serialization import deserialize_message, serialize_message

from ttbi_common.scenario import load_scenario_file
from ttbi_interfaces.srv import Handshake, TrackBridgeStep, VehicleStep
from ttbi_io import rclpy_waitset
from ttbi_io.cdr import CdrError
from ttbi_io.constants import STEP_MODE_PING
from ttbi_io.flat_cdr import CdrLayout
from ttbi_io.lockstep import LOCKSTEP_QOS, LockstepServer, check_step_service, ignore_message, request_number_of
from ttbi_twin.lockstep_client import ReplyHub, TopicLink

from ros_processes import DomainIds, wait_until
from test_twin import RUN_TIMEOUT_S, in_process, scenario_path, start_twin

pytestmark = [pytest.mark.ros]

_DOMAINS = DomainIds(60, 4)


# --- the rclpy internals ------------------------------------------------------------------------------

def test_the_rclpy_internals_of_the_wait_loop_are_there():
    rclpy_waitset.check_rclpy_internals()


def test_a_missing_rclpy_internal_is_named(monkeypatch):
    monkeypatch.delattr(rclpy_waitset._rclpy.WaitSet, "get_ready_entities")
    with pytest.raises(rclpy_waitset.RclpyInternalsChanged, match=r"_rclpy\.WaitSet\.get_ready_entities"):
        rclpy_waitset.check_rclpy_internals()


# --- the byte layout ----------------------------------------------------------------------------------

def _filled(msg_class, rng):
    """A rosidl message with every field set to a value of its own (random arrays, lengths 0-40)."""
    msg = msg_class()
    for name, kind in msg_class.get_fields_and_field_types().items():
        if kind == "sequence<double>":
            setattr(msg, name, array.array("d", rng.normal(size=rng.integers(0, 41)).tolist()))
        elif kind == "sequence<uint32>":
            setattr(msg, name, array.array("I", rng.integers(0, 2**32, size=rng.integers(0, 41)).tolist()))
        elif kind == "double":
            setattr(msg, name, float(rng.normal()))
        elif kind == "boolean":
            setattr(msg, name, bool(rng.integers(2)))
        elif kind == "uint8":
            setattr(msg, name, int(rng.integers(256)))
        elif kind == "uint64":
            setattr(msg, name, int(rng.integers(2**63)))
        elif kind == "string":
            setattr(msg, name, "step 7 — ünïcode " * int(rng.integers(0, 3)))
        else:
            raise AssertionError(f"{msg_class.__name__}.{name}: {kind} not covered by this test")
    return msg


_FLAT_TYPES = [VehicleStep.Request, VehicleStep.Response, TrackBridgeStep.Request, TrackBridgeStep.Response,
               Handshake.Request, Handshake.Response]


def _assert_same_fields(msg_class, got, want):
    for name, kind in msg_class.get_fields_and_field_types().items():
        value, expected = getattr(got, name), getattr(want, name)
        if kind.startswith("sequence"):
            assert np.asarray(value).tobytes() == bytes(memoryview(expected)), name     # bit for bit
        else:
            assert value == expected, name


@pytest.mark.parametrize("msg_class", _FLAT_TYPES)
def test_every_field_of_a_step_message_travels_as_rclpy_serializes_it(msg_class):
    """Both ways: rclpy's deserialize_message reads what the layout encodes, the layout reads
    what rclpy's serialize_message writes (whose padding bytes are not zeroed); random lengths
    0-40, so each sequence starts at every offset modulo 8 that CDR allows."""
    layout = CdrLayout(msg_class)
    rng = np.random.default_rng(3)
    for _ in range(60):
        msg = _filled(msg_class, rng)
        assert deserialize_message(layout.encode(msg), msg_class) == msg
        _assert_same_fields(msg_class, layout.decode(serialize_message(msg)), msg)
        _assert_same_fields(msg_class, layout.decode(bytearray(layout.encode(msg))), msg)


def test_a_new_message_has_the_rosidl_defaults():
    msg = CdrLayout(TrackBridgeStep.Request).new()
    assert msg.request_number == 0 and msg.mode == 0 and msg.step == 0 and msg.dt_s == 0.0
    assert msg.commit_before is False
    assert msg.interface_dofs.dtype == np.uint32 and msg.interface_dofs.size == 0
    assert CdrLayout(TrackBridgeStep.Response).new().error == ""


def test_the_step_services_begin_with_the_request_number():
    for srv in (VehicleStep, TrackBridgeStep):
        check_step_service(srv)
        assert srv.Request.MODE_PING == STEP_MODE_PING
        msg = srv.Request(request_number=2**63 + 5, mode=3)
        assert request_number_of(serialize_message(msg)) == 2**63 + 5
    with pytest.raises(TypeError, match="Handshake is not a lockstep step service"):
        check_step_service(Handshake)


def test_bytes_that_are_not_a_message_of_the_layout_are_refused():
    layout = CdrLayout(VehicleStep.Request)
    msg = layout.new()
    msg.wheel_forces_n = np.ones(12)
    data = layout.encode(msg)
    with pytest.raises(CdrError, match="not little-endian plain CDR"):
        layout.decode(b"\x00\x00\x00\x00" + data[4:])            # big-endian CDR
    with pytest.raises(CdrError, match="the bytes end before"):
        layout.decode(data[:10])
    with pytest.raises(CdrError, match="wheel_forces_n: 12 values do not fit"):
        layout.decode(data[:-60])
    with pytest.raises(CdrError, match="error: a string of 0 bytes"):
        CdrLayout(VehicleStep.Response).decode(b"\x00\x01\x00\x00" + bytes(24))


# --- a round trip through the wait sets, in this process ----------------------------------------------

class _EchoNode:
    """What LockstepServer asks of a node: a handler (here: twice the forces as displacements)."""

    def __init__(self, node):
        self.node = node
        self.after = 0
        self.steps = []

    def on_step(self, request, response):
        self.steps.append(request.step)
        response.wheel_disp_m = 2.0 * np.asarray(request.wheel_forces_n)
        response.ok = request.step != 13
        response.error = "" if response.ok else "step 13 refused"

    def publish_after_reply(self):
        self.after += 1


@pytest.fixture
def contexts(monkeypatch):
    """A server's and a client's rclpy context in this process, on a domain of their own, and the
    Event that ends a LockstepServer's loop; set and shut down after the test."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(_DOMAINS.fresh()))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    server_context, client_context = rclpy.Context(), rclpy.Context()
    stop = threading.Event()
    try:
        rclpy.init(context=server_context)
        rclpy.init(context=client_context)
        yield server_context, client_context, stop
    finally:
        stop.set()
        for context in (server_context, client_context):
            context.try_shutdown()


def test_a_call_and_a_service_through_the_wait_sets(contexts):
    server_context, client_context, stop = contexts
    server_node = rclpy.create_node("lockstep_test_server", context=server_context)
    echo = _EchoNode(server_node)
    answered = []

    def handshake(request, response):
        answered.append(request.coordinator)
        response.accepted = True
        return response

    server_node.create_service(Handshake, "/lockstep_test/handshake", handshake)
    server = LockstepServer(server_node, VehicleStep, "test_vehicle", echo.on_step)
    server.after_reply = echo.publish_after_reply
    thread = threading.Thread(target=server.spin, args=(stop.is_set,), daemon=True)
    thread.start()

    client_node = rclpy.create_node("lockstep_test_client", context=client_context)
    hub = ReplyHub(client_node)
    link = TopicLink(client_node, hub, VehicleStep, "test_vehicle", "/test_vehicle/step", "vehicle", 60.0)
    hub.connect(time.monotonic() + 120.0)
    assert link.connected
    request = link.new_request()
    request.step = 12
    request.wheel_forces_n = np.array([1.0, -2.5, 3.25])
    response = link.call(request)
    assert response.ok and np.array_equal(response.wheel_disp_m, [2.0, -5.0, 6.5])
    assert echo.after == 1
    request.step = 13
    with pytest.raises(RuntimeError, match="step 13 refused"):
        link.call(request)
    # the service, answered from the server's loop (a tool calling the node by hand)
    client = client_node.create_client(Handshake, "/lockstep_test/handshake")
    assert client.wait_for_service(timeout_sec=120.0)
    future = client.call_async(Handshake.Request(coordinator="by hand"))
    rclpy.spin_until_future_complete(client_node, future, timeout_sec=120.0,
                                     executor=rclpy.executors.SingleThreadedExecutor(context=client_context))
    assert future.done() and future.result().accepted and answered == ["by hand"]


def test_messages_left_after_a_take_keep_the_wait_set_ready(contexts):
    """What the loops rely on when they take one message a wait (the nodes) or leave a link that
    expects nothing alone until the wait (the coordinator): a wait set stays ready while a
    message is queued, without a new one arriving."""
    server_context, client_context, _ = contexts
    sender = rclpy.create_node("lockstep_level_sender", context=client_context)
    receiver = rclpy.create_node("lockstep_level_receiver", context=server_context)
    publisher = sender.create_publisher(VehicleStep.Request, "/lockstep_level", LOCKSTEP_QOS)
    subscription = receiver.create_subscription(VehicleStep.Request, "/lockstep_level", ignore_message,
                                                LOCKSTEP_QOS, raw=True)
    wait_set = rclpy_waitset.EntityWaitSet(server_context, [subscription])
    wait_until(lambda: publisher.get_subscription_count() and subscription.get_publisher_count(), 120.0,
               "the publisher and the subscription of /lockstep_level to match")
    deadline = time.monotonic() + 120.0
    ready = []
    while not ready and time.monotonic() < deadline:    # best effort: a message sent before the match is lost
        publisher.publish(serialize_message(VehicleStep.Request(request_number=1)))
        ready, _ = wait_set.wait(5.0)
    assert ready == [subscription]
    # nothing taken and nothing new: ready again at once, as often as asked
    assert wait_set.wait(60.0)[0] == [subscription] and wait_set.wait(60.0)[0] == [subscription]
    while (data := rclpy_waitset.take_raw(subscription)) is not None:
        assert request_number_of(data) == 1
    assert wait_set.wait(0.2)[0] == []


class _LoseFirst:
    """A publisher's publish that loses the first message that ``is_step(data)`` says is part of a
    step (no ping or its answer), as a best-effort topic may."""

    def __init__(self, publisher, is_step):
        self.publish_for_real = publisher.publish
        self.is_step = is_step
        self.lost = 0

    def __call__(self, data):
        if not self.lost and self.is_step(data):
            self.lost += 1
            return
        self.publish_for_real(data)


def test_a_lost_request_or_reply_is_sent_again_and_stepped_once(contexts):
    server_context, client_context, stop = contexts
    server_node = rclpy.create_node("lockstep_loss_server", context=server_context)
    echo = _EchoNode(server_node)
    server = LockstepServer(server_node, VehicleStep, "loss_vehicle", echo.on_step)
    server.after_reply = echo.publish_after_reply
    client_node = rclpy.create_node("lockstep_loss_client", context=client_context)
    hub = ReplyHub(client_node)
    link = TopicLink(client_node, hub, VehicleStep, "loss_vehicle", "/loss_vehicle/step", "vehicle", 60.0)
    lose_request = _LoseFirst(link.publisher, lambda data: data[12] != STEP_MODE_PING)     # mode: after the number
    lose_reply = _LoseFirst(server.publisher, lambda data: request_number_of(data) not in link._pings)
    link.publisher.publish = lose_request
    server.publisher.publish = lose_reply
    thread = threading.Thread(target=server.spin, args=(stop.is_set,), daemon=True)
    thread.start()
    hub.connect(time.monotonic() + 120.0)
    request = link.new_request()
    for step, forces in ((1, [1.0, -2.0]), (2, [0.5, 4.0])):
        request.step = step
        request.wheel_forces_n = np.array(forces)
        response = link.call(request)
        assert response.ok and np.array_equal(response.wheel_disp_m, 2.0 * np.array(forces)), step
    # step 1's request was lost and sent again; step 2's reply was lost, the request sent
    # again and answered with the same reply, without stepping again
    assert lose_request.lost == 1 and lose_reply.lost == 1
    assert link.resent >= 2 and server.resent >= 1
    assert echo.steps == [1, 2] and echo.after == 2
    # a late copy of an answered request is dropped, not stepped
    request.request_number = server.last_number - 1
    stale = link.request_layout.encode(request)
    lose_request.publish_for_real(stale)
    request.step = 3
    assert link.call(request).ok
    assert echo.steps == [1, 2, 3] and server.dropped == 1
    # a new coordinator (a new link, numbering afresh) is answered, not taken for a late copy
    client_node_2 = rclpy.create_node("lockstep_loss_client_2", context=client_context)
    hub_2 = ReplyHub(client_node_2)
    link_2 = TopicLink(client_node_2, hub_2, VehicleStep, "loss_vehicle", "/loss_vehicle/step", "vehicle", 60.0)
    hub_2.connect(time.monotonic() + 120.0)
    request.step = 4
    assert link_2.call(request).ok
    assert echo.steps == [1, 2, 3, 4] and server.dropped == 1


# --- the twin: waitset against executor ----------------------------------------------------------------

def _short_sprung_mass(tmp_path):
    sc = load_scenario_file(scenario_path("sprung_mass_biggs"))
    sc["run"] = {"duration_s": 0.2}
    path = tmp_path / "short_sprung_mass.yaml"
    path.write_text(yaml.safe_dump(sc))
    return path


def test_the_wait_loop_answers_as_the_executor_path_bit_for_bit(procs, tmp_path):
    scenario = _short_sprung_mass(tmp_path)
    runs = {}
    for transport in ("executor", "waitset"):
        out = tmp_path / transport
        env_params = {"transport": transport}
        nodes = start_twin(procs, scenario, _DOMAINS.fresh(), out, coordinator_params=env_params,
                           node_params=env_params, prefix=transport)
        assert nodes["coordinator"].wait(timeout=RUN_TIMEOUT_S) == 0, procs.log(transport + "coordinator")
        assert json.loads((out / "summary.json").read_text())["complete"]
        runs[transport] = np.load(out / "histories.npz")
    reference = in_process(scenario).histories
    for key in reference:
        executor, waitset = runs["executor"][key], runs["waitset"][key]
        assert executor.shape == waitset.shape == reference[key].shape, key
        assert executor.tobytes() == waitset.tobytes(), key           # bit for bit
        assert waitset.tobytes() == reference[key].tobytes(), key


@pytest.mark.parametrize("kind", ["coordinator", "vehicle", "track_bridge"])
def test_an_unknown_transport_is_refused_naming_it(kind):
    import subprocess
    from ros_processes import ros_env
    from ttbi_twin.twin import node_command

    done = subprocess.run(node_command(kind, scenario_path("sprung_mass_biggs"), {"transport": "carrier_pigeon"}),
                          env=ros_env(_DOMAINS.fresh()), capture_output=True, text=True, timeout=600)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "error: transport: got 'carrier_pigeon'; expected one of executor, waitset" in done.stderr
