"""The dashboard's Foxglove server as Lichtblick and older Foxglove apps use it: a client that
offers only the subprotocol foxglove.websocket.v1 connects, is answered with that name, and
receives every /ttbi topic of a replayed in-process bag of the ballasted base model (deck
accelerations and displacements, car bodies, the ballast-deck interface force, wheel-rail
forces) as the bag's CDR bytes, stamped with their simulation time.

Processes run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of the test's own
(ros-domain-coordinator), stopped by PID; waits are on log lines and messages, with generous
deadlines only so that a broken run ends.
"""

import asyncio
import json
import sys
import time

import pytest
from rclpy.serialization import deserialize_message

from ttbi_dashboard import dashboard_command
from ttbi_dashboard.ws_subprotocol import rewrite_protocol_header
from ttbi_io.bag_reader import open_bag
from ttbi_io.msg_definitions import message_class

from inprocess_bag import short_run
from foxglove_frames import read_frame
from ros_processes import DomainIds, ros_env, wait_for_log

_DOMAINS = DomainIds(230, 2)


async def _collect(port, want, timeout_s=300.0):
    """Connect with foxglove.websocket.v1 only, subscribe to every advertised channel of ``want``
    (again every 3 s until one message came: foxglove-sdk can refuse a subscription to a channel
    it has just advertised); returns (selected subprotocol, channels, {topic: (log time, bytes)})."""
    from tornado.websocket import websocket_connect
    conn = await websocket_connect(f"ws://127.0.0.1:{port}/", subprotocols=["foxglove.websocket.v1"])
    selected = conn.selected_subprotocol
    channels, got, subs, asked = {}, {}, {}, {}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not want <= set(got):
        for topic in want & set(channels) - set(got):
            if time.monotonic() - asked.get(topic, 0.0) > 3.0:
                sid = len(subs) + 1
                subs[sid] = topic
                asked[topic] = time.monotonic()
                await conn.write_message(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": sid, "channelId": channels[topic]["id"]}]}))
        frame = await read_frame(conn)
        if frame is None:
            break
        if frame[0] == "json" and frame[1]["op"] == "advertise":
            channels.update({c["topic"]: c for c in frame[1]["channels"]})
        elif frame[0] == "data":
            _, sub_id, log_time, data = frame
            topic = subs.get(sub_id)
            if topic is not None and topic not in got:
                got[topic] = (log_time, data)
    conn.close()
    return selected, channels, got


@pytest.mark.ros
def test_lichtblick_style_client_gets_every_ttbi_topic_of_a_replayed_inprocess_bag(procs, tmp_path):
    run = short_run(tmp_path / "inprocess")
    bag = open_bag(run / "bag")
    want = {t for t in bag.topics if t.startswith("/ttbi/")}
    assert {"/ttbi/bridge/interface_force", "/ttbi/vehicle/car1/body_accel", "/ttbi/contact/wheel_rail_force"} <= want
    domain = _DOMAINS.fresh()
    procs.start("dashboard", dashboard_command(0, foxglove_port=0), ros_env(domain))
    port = int(wait_for_log(procs, "dashboard", r"foxglove: ws://127\.0\.0\.1:(\d+)").group(1))
    procs.start("player", [sys.executable, "-m", "ttbi_record.player", str(run / "bag"), "--loop",
                           "--wait-for-subscribers", "1", "--wait-timeout", "300"], ros_env(domain))
    selected, channels, got = asyncio.run(_collect(port, want))
    assert selected == "foxglove.websocket.v1"
    assert set(got) == want, sorted(want - set(got))
    for topic in want:
        ch = channels[topic]
        assert ch["encoding"] == "cdr" and ch["schemaName"] == bag.topics[topic].type, topic
        log_time, data = got[topic]
        # the bag's message (DDS may change the CDR padding at the end, not a value)
        cls = message_class(bag.topics[topic].type)
        assert deserialize_message(data, cls) in [deserialize_message(m.data, cls) for m in bag.messages([topic])], \
            topic
        stamp = int.from_bytes(data[4:8], "little") * 10**9 + int.from_bytes(data[8:12], "little")
        assert log_time == stamp, topic                                      # simulation time


def test_subprotocol_header_is_renamed_only_where_the_new_name_is_missing():
    head = b"GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n"
    new, changed = rewrite_protocol_header(head, "foxglove.websocket.v1", "foxglove.sdk.v1")
    assert changed and b"Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n" in new and b"Host: x" in new
    both = head.replace(b"foxglove.websocket.v1", b"foxglove.websocket.v1, foxglove.sdk.v1")
    assert rewrite_protocol_header(both, "foxglove.websocket.v1", "foxglove.sdk.v1") == (both, False)
    assert rewrite_protocol_header(b"GET / HTTP/1.1\r\n\r\n", "a", "b") == (b"GET / HTTP/1.1\r\n\r\n", False)
