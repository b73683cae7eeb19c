"""The dashboard node without a browser: it serves only on the loopback interface, answers 404
elsewhere, survives malformed WebSocket messages, stops cleanly on Ctrl-C, names a taken port,
starts from its script, and serves the Foxglove WebSocket protocol (channel list, CDR messages,
a layout that plots the accelerometers).

Processes run with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of their own
(tests/ros_processes.py); the tests wait on events (a log line, a frame), never on wall-clock
durations.
"""

import asyncio
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from ttbi_dashboard import dashboard_command
from ttbi_io.cdr import decode_imu_z

from dashboard_processes import http_get, published, start_dashboard, start_source
from foxglove_frames import read_frame
from ros_processes import DomainIds, ros_env, wait_for_log

REPO = Path(__file__).resolve().parents[1]
_DOMAINS = DomainIds(85, 4)
fresh_domain = _DOMAINS.fresh


# --- loopback only, 404 elsewhere, malformed WebSocket messages, Ctrl-C --------------------------------

def tcp_listening(pid: int) -> list:
    import psutil
    return sorted({(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections(kind="tcp")
                   if c.status == psutil.CONN_LISTEN})


def run_async(coro):
    """asyncio.run in a thread of its own (Playwright's sync API keeps a loop in this one)."""
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


async def _ws_session(port, messages):
    from tornado.websocket import websocket_connect
    conn = await websocket_connect(f"ws://127.0.0.1:{port}/ws")
    hello = json.loads(await asyncio.wait_for(conn.read_message(), 10))
    replies = []
    for m in messages:
        await conn.write_message(m, binary=isinstance(m, bytes))
    deadline = time.monotonic() + 20
    while len([r for r in replies if r.get("type") in ("error", "pong", "ack")]) < len(messages) \
            and time.monotonic() < deadline:
        raw = await asyncio.wait_for(conn.read_message(), 10)
        if raw is None:
            break
        replies.append(json.loads(raw))
    conn.close()
    return hello, replies


async def _ws_oversized(port):
    from tornado.websocket import websocket_connect
    conn = await websocket_connect(f"ws://127.0.0.1:{port}/ws")
    await conn.write_message("x" * 100_000)
    while True:                                   # the server closes this connection
        msg = await asyncio.wait_for(conn.read_message(), 20)
        if msg is None:
            return conn.close_code


@pytest.mark.ros
def test_loopback_only_404_elsewhere_and_malformed_messages_do_not_crash_the_node(procs, tmp_path):
    domain = fresh_domain()
    node, port = start_dashboard(procs, domain)
    listening = tcp_listening(node.pid)
    assert ("127.0.0.1", port) in listening
    assert all(ip == "127.0.0.1" for ip, _ in listening), listening      # nothing on 0.0.0.0 or ::

    for path, ctype in (("/", "text/html"), ("/dashboard.js", "javascript"), ("/dashboard.css", "text/css"),
                        ("/favicon.svg", "image/svg+xml"), ("/status.json", "application/json")):
        status, body = http_get(port, path)
        assert status == 200 and body, path
    for path in ("/nope", "/index.html", "/web/index.html", "/www/index.html", "/dashboard.js/x", "/../setup.py",
                 "/%2e%2e/%2e%2e/etc/passwd", "/static/dashboard.js", "/favicon.ico", "//dashboard.js",
                 "/dashboard.js.map", "/ws/x"):
        status, _ = http_get(port, path)
        assert status == 404, path
    # the page needs nothing from elsewhere
    for path in ("/", "/dashboard.js", "/dashboard.css"):
        text = http_get(port, path)[1].decode()
        assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//|url\(\s*["']?(https?:)?//|@import|fetch\(""",
                             text), path

    bad = ["not json", "[1, 2, 3]", '{"type": 5}', '{"type": "bogus"}', "{}", "null", '"str"',
           b"\x00\xff\x10binary", "[" * 2000 + "]" * 2000, '{"type": "ping", "id": {"a": 1}}']
    hello, replies = run_async(_ws_session(port, bad))
    assert hello["type"] == "hello" and hello["config"]["limit_mps2"] == 3.5
    kinds = [r["type"] for r in replies if r["type"] != "frame"]
    assert kinds.count("error") == len(bad) - 1 and kinds.count("pong") == 1
    assert run_async(_ws_oversized(port)) is not None
    assert node.poll() is None
    hello, replies = run_async(_ws_session(port, ['{"type": "ping", "id": 7}']))
    assert {"type": "pong", "id": 7}.items() <= [r for r in replies if r["type"] == "pong"][0].items()
    status = json.loads(http_get(port, "/status.json")[1])
    assert status["ok"] and status["bad_messages"] >= len(bad) - 1

    node.send_signal(signal.SIGINT)                     # Ctrl-C: clean stop
    assert node.wait(timeout=120) == 0, procs.log("dashboard")
    assert "dashboard: stopping" in procs.log("dashboard")
    assert "Traceback" not in procs.log("dashboard")


@pytest.mark.ros
def test_a_taken_port_is_a_clear_error(procs):
    domain = fresh_domain()
    _, port = start_dashboard(procs, domain)
    second = procs.start("second", dashboard_command(port), ros_env(domain))
    assert second.wait(timeout=300) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in procs.log("second")


def test_help_and_the_start_script():
    env = ros_env(fresh_domain())
    out = subprocess.run(dashboard_command(8765) + ["--help"], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for flag in ("--port", "--host", "--limit", "--window", "--foxglove-port", "--scenario"):
        assert flag in out.stdout
    script = REPO / "scripts" / "dashboard.sh"
    assert os.access(script, os.X_OK)
    out = subprocess.run(["bash", str(script), "--help"], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "--foxglove-port" in out.stdout, out.stderr


# --- Foxglove -------------------------------------------------------------------------------------------

async def _foxglove_client(port, want_topic, timeout_s=60.0, resubscribe_s=3.0):
    """Connect, collect the advertised channels, subscribe to ``want_topic``, return the first
    message on it. Like a live client, it subscribes again when nothing came for ``resubscribe_s``:
    on a loaded machine foxglove-sdk 0.30 can refuse a subscription to a channel it has just
    advertised ("attempted to subscribe to unknown channel"), a race inside the server."""
    from tornado.websocket import websocket_connect
    conn = await websocket_connect(f"ws://127.0.0.1:{port}/",
                                   subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"])
    selected = conn.selected_subprotocol
    server_info, channels, payload = None, {}, None
    deadline = time.monotonic() + timeout_s
    subscription_ids = []
    last_subscribe = 0.0
    while time.monotonic() < deadline and payload is None:
        if want_topic in channels and time.monotonic() - last_subscribe > resubscribe_s:
            if subscription_ids:
                await conn.write_message(json.dumps({"op": "unsubscribe", "subscriptionIds": subscription_ids[-1:]}))
            subscription_ids.append(len(subscription_ids) + 1)
            await conn.write_message(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": subscription_ids[-1], "channelId": channels[want_topic]["id"]}]}))
            last_subscribe = time.monotonic()
        frame = await read_frame(conn)
        if frame is None:
            break
        if frame[0] == "json":
            m = frame[1]
            if m["op"] == "serverInfo":
                server_info = m
            elif m["op"] == "advertise":
                channels.update({c["topic"]: c for c in m["channels"]})
        elif frame[0] == "data":
            _, sub_id, log_time, data = frame
            if sub_id in subscription_ids:
                payload = (log_time, data)
    conn.close()
    return selected, server_info, channels, payload


@pytest.mark.ros
def test_foxglove_client_gets_the_channel_list_and_cdr_messages(procs, tmp_path):
    domain = fresh_domain()
    node, _ = start_dashboard(procs, domain, foxglove_port=0)
    fox_port = int(wait_for_log(procs, "dashboard", r"foxglove: ws://127\.0\.0\.1:(\d+)").group(1))
    assert all(ip == "127.0.0.1" for ip, _ in tcp_listening(node.pid))
    # The source starts publishing when the dashboard subscribes; the Foxglove client subscribes
    # a moment later (seconds on a loaded machine) and takes the first message it gets then.
    _, npz = start_source(procs, domain, tmp_path, over=None, duration=15.0)
    topic = "/ttbi/bridge/accel/span_1_9"
    selected, info, channels, payload = run_async(_foxglove_client(fox_port, topic))
    assert selected == "foxglove.sdk.v1"
    assert info["op"] == "serverInfo"
    ch = channels[topic]
    assert ch["encoding"] == "cdr" and ch["schemaName"] == "sensor_msgs/msg/Imu" and ch["schemaEncoding"] == "ros2msg"
    assert "linear_acceleration" in ch["schema"]
    assert {"/clock", "/ttbi/contact/wheel_rail_force", "/ttbi/bridge/displacement/span_1_9"} <= set(channels)
    assert channels["/ttbi/contact/wheel_rail_force"]["schemaName"] == "ttbi_interfaces/msg/WheelRailForces"
    assert payload is not None
    log_time, data = payload
    t, a = decode_imu_z(bytes(data))
    pub = published(npz)
    i = int(round(t / 1e-3))
    assert a == pub["acc"][i, 0] and log_time == int(round(t * 1e9))     # bytes forwarded unchanged


def test_foxglove_layout_plots_the_accelerometers():
    layout = json.loads((REPO / "foxglove" / "ttbi_accelerometers.json").read_text())
    paths = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    accel = [p for p in paths if p.startswith("/ttbi/bridge/accel/")]
    assert len(accel) >= 7 and all(p.endswith(".linear_acceleration.z") for p in accel)

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    assert set(panels(layout["layout"])) == set(layout["configById"])
