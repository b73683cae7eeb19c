"""The dashboard's web side: a tornado HTTP + WebSocket server in a thread of its own (no ROS import).

Serves exactly these paths, everything else is a 404:

    /                 the page (www/index.html)
    /dashboard.js, /charts.js, /panels.js   its scripts
    /dashboard.css    its style         /favicon.svg     its icon
    /status.json      a small health report (clients, channels, samples, run)
    /run.csv          the run's accelerometer samples (?t0=&t1= in s: only that stretch)
    /ws               the WebSocket: frames out, a few commands in

Every asset is read from the installed package at start-up; nothing comes from the internet.
Frames go out at ``frame_rate_hz``; a browser whose previous frame has not been written out yet
(tornado's write future still pending: its socket is full) is skipped for this tick and gets
everything it missed in its next frame (``aggregator.Cursor``): the node never waits for a browser.
Client messages are JSON objects ``{"type": "reset_stats"}`` or ``{"type": "ping", "id": ...}``;
anything else gets an ``{"type": "error"}`` reply and is otherwise ignored.

Host header: a request (HTTP or the WebSocket upgrade) whose Host is not 127.0.0.1, localhost,
[::1] or the server's own ``host``, with no port or the server's port, gets 403 before anything
else: a page from another site that a DNS rebinding points at 127.0.0.1 sends its own name as
the Host, so it can neither read the page nor open the WebSocket (tornado checks the WebSocket's
Origin against the Host too). A request without a Host header (HTTP/1.0) is served.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import threading
import time
from pathlib import Path

import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import tornado.web
import tornado.websocket

from .aggregator import Aggregator, Cursor
from .analysis import run_csv

__all__ = ["ASSETS", "DashboardServer", "WEB_DIR"]

WEB_DIR = Path(__file__).resolve().parent / "www"
ASSETS = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/dashboard.js": ("dashboard.js", "text/javascript; charset=utf-8"),
    "/dashboard.css": ("dashboard.css", "text/css; charset=utf-8"),
    "/charts.js": ("charts.js", "text/javascript; charset=utf-8"),
    "/panels.js": ("panels.js", "text/javascript; charset=utf-8"),
    "/favicon.svg": ("favicon.svg", "image/svg+xml"),
}
MAX_CLIENT_MESSAGE = 4096          # bytes; a larger message closes that connection (not the node)

log = logging.getLogger("ttbi_dashboard.web")


def _json_default(value):
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _dumps(obj) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False, default=_json_default)


_LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]")


def split_host(header: str) -> tuple[str, str | None]:
    """'name:port' / '[v6]:port' / 'name' -> (lowercase name, port text or None); IPv6 names keep
    their brackets."""
    header = header.strip().lower()
    if header.startswith("["):
        name, _, rest = header.partition("]")
        if rest and not rest.startswith(":"):
            return header, None                     # '[v6]junk': not a name of this server
        return name + "]", rest[1:] if rest else None
    name, sep, port = header.rpartition(":")
    if not sep or ":" in name:
        return header, None
    return name, port


def host_allowed(header: str | None, own_host: str, port: int) -> bool:
    """Whether a request's Host header names this server (see the module docstring)."""
    if header is None:
        return True
    name, given_port = split_host(header)
    own = own_host.strip().lower()
    names = set(_LOCAL_HOSTS) | {own, f"[{own}]" if ":" in own and not own.startswith("[") else own}
    return name in names and (given_port is None or given_port == str(port))


class _HostChecked(tornado.web.RequestHandler):
    """403 for a Host header that does not name this server (DNS rebinding)."""

    def prepare(self):
        server = self.settings["ttbi_server"]
        if not host_allowed(self.request.headers.get("Host"), server.host, server.port):
            log.warning("refused a request for Host %r (not this server)", self.request.headers.get("Host", "")[:80])
            self.set_status(403)
            self.set_header("Content-Type", "text/plain; charset=utf-8")
            self.finish("403 Forbidden: the Host header does not name this server\n")


class _NotFound(_HostChecked):
    def prepare(self):
        super().prepare()
        if self._finished:
            return
        self.set_status(404)
        self.set_header("Content-Type", "text/plain; charset=utf-8")
        self.finish("404 Not Found\n")


class _Asset(_HostChecked):
    def initialize(self, body: bytes, content_type: str):
        self.body = body
        self.content_type = content_type

    def get(self):
        self.set_header("Content-Type", self.content_type)
        self.set_header("Cache-Control", "no-cache")
        self.set_header("X-Content-Type-Options", "nosniff")
        self.write(self.body)

    def head(self):
        self.set_header("Content-Type", self.content_type)
        self.set_header("Content-Length", str(len(self.body)))


class _Status(_HostChecked):
    def initialize(self, server: "DashboardServer"):
        self.server = server

    def get(self):
        self.set_header("Content-Type", "application/json")
        self.write(_dumps(self.server.status()))


class _RunCsv(_HostChecked):
    """The run's accelerometer samples as CSV (analysis.run_csv); ?t0=&t1= (s) limit the rows."""

    def initialize(self, server: "DashboardServer"):
        self.server = server

    def get(self):
        bounds = []
        for name in ("t0", "t1"):
            text = self.get_query_argument(name, "")
            try:
                value = float(text) if text else None
                if value is not None and not math.isfinite(value):
                    raise ValueError
            except ValueError:
                self.set_status(400)
                self.set_header("Content-Type", "text/plain; charset=utf-8")
                self.finish(f"error: {name}: got {text[:40]!r}; a time in s\n")
                return
            bounds.append(value)
        agg = self.server.aggregator
        self.set_header("Content-Type", "text/csv; charset=utf-8")
        self.set_header("Content-Disposition", f'attachment; filename="ttbi-run{agg.epoch}.csv"')
        self.write(run_csv(agg.samples_snapshot(), *bounds))


class _Socket(tornado.websocket.WebSocketHandler, _HostChecked):
    def initialize(self, server: "DashboardServer"):
        self.server = server
        self.cursor = Cursor()
        self.pending = None
        self.dropped = 0
        self.bad_messages = 0

    def open(self):
        self.set_nodelay(True)
        self.server.clients.add(self)
        self.write_message(_dumps({"type": "hello", **self.server.hello()}))
        log.info("browser connected (%d open)", len(self.server.clients))

    def on_close(self):
        self.server.clients.discard(self)
        log.info("browser disconnected (%d open)", len(self.server.clients))

    def on_message(self, message):
        try:
            if isinstance(message, bytes):
                raise ValueError("binary messages are not understood")
            msg = json.loads(message)
            if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
                raise ValueError("expected a JSON object with a string 'type'")
            kind = msg["type"]
            if kind == "reset_stats":
                self.server.aggregator.reset_stats()
                self.write_message(_dumps({"type": "ack", "of": "reset_stats"}))
            elif kind == "ping":
                ident = msg.get("id")
                if not isinstance(ident, (int, float, str, type(None))):
                    ident = None
                self.write_message(_dumps({"type": "pong", "id": ident, "server_time": time.time()}))
            else:
                raise ValueError(f"unknown message type {kind[:40]!r}")
        except (ValueError, RecursionError) as exc:     # json.JSONDecodeError is a ValueError
            self.bad_messages += 1
            self.server.bad_messages += 1
            if self.bad_messages <= 5 or self.bad_messages % 100 == 0:
                log.warning("malformed message from a browser (%d so far): %s", self.bad_messages, exc)
            try:
                self.write_message(_dumps({"type": "error", "error": str(exc)[:200]}))
            except tornado.websocket.WebSocketClosedError:
                pass

    def send_frame(self) -> None:
        if self.pending is not None and not self.pending.done():
            self.dropped += 1                 # still writing the last one: skip, catch up later
            self.server.dropped_frames += 1
            return
        frame = self.server.aggregator.frame(self.cursor)
        frame["dropped"] = self.dropped
        try:
            self.pending = self.write_message(_dumps(frame))
        except tornado.websocket.WebSocketClosedError:
            self.server.clients.discard(self)


class DashboardServer:
    """Runs the tornado IOLoop in a daemon thread; ``start()`` returns once it listens."""

    def __init__(self, aggregator: Aggregator, host: str = "127.0.0.1", port: int = 8765,
                 frame_rate_hz: float = 20.0, info: dict | None = None):
        if not 1.0 <= frame_rate_hz <= 120.0:
            raise ValueError("frame_rate_hz must be within 1..120")
        self.aggregator = aggregator
        self.host = host
        self.port = int(port)
        self.frame_rate_hz = float(frame_rate_hz)
        self.info = dict(info or {})
        self.clients: set = set()
        self.dropped_frames = 0
        self.bad_messages = 0
        self.frames_sent = 0
        self._thread = None
        self._loop = None
        self._http = None
        self._ready = threading.Event()
        self._error = None
        self._assets = {}
        for path, (name, ctype) in ASSETS.items():
            self._assets[path] = ((WEB_DIR / name).read_bytes(), ctype)

    # -------------------------------------------------------------- info
    def hello(self) -> dict:
        return {"config": {**self.aggregator.config(), "frame_rate_hz": self.frame_rate_hz, **self.info}}

    def status(self) -> dict:
        agg = self.aggregator
        with agg.lock:
            channels = sorted(agg.accel)
            samples = agg.total_samples
            epoch = agg.epoch
        return {"ok": True, "clients": len(self.clients), "accel_channels": channels,
                "total_samples": samples, "epoch": epoch, "dropped_frames": self.dropped_frames,
                "bad_messages": self.bad_messages, **self.info}

    # -------------------------------------------------------------- lifecycle
    def _app(self) -> tornado.web.Application:
        handlers = [(r"/ws", _Socket, {"server": self}), (r"/status\.json", _Status, {"server": self}),
                    (r"/run\.csv", _RunCsv, {"server": self})]
        for path, (body, ctype) in self._assets.items():
            handlers.append((_exact(path), _Asset,
                             {"body": body, "content_type": ctype}))
        return tornado.web.Application(handlers, default_handler_class=_NotFound, ttbi_server=self,
                                       websocket_max_message_size=MAX_CLIENT_MESSAGE,
                                       websocket_ping_interval=10, compress_response=False)

    def _run(self) -> None:
        asyncio.set_event_loop(asyncio.new_event_loop())
        self._loop = tornado.ioloop.IOLoop.current()
        try:
            self._http = tornado.httpserver.HTTPServer(self._app(), max_buffer_size=1 << 20)
            sockets = tornado.netutil.bind_sockets(self.port, address=self.host)
            self._http.add_sockets(sockets)
            self.port = sockets[0].getsockname()[1]
        except OSError as exc:
            self._error = exc
            self._ready.set()
            return
        self._ticker = tornado.ioloop.PeriodicCallback(self._tick, 1000.0 / self.frame_rate_hz)
        self._ticker.start()
        self._ready.set()
        self._loop.start()
        # stopped: close what is left
        self._loop.close(all_fds=False)

    def _tick(self) -> None:
        for client in list(self.clients):
            try:
                client.send_frame()
                self.frames_sent += 1
            except Exception as exc:        # one bad client never stops the others
                log.warning("frame to a browser failed: %s", exc)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="ttbi-dashboard-web", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise self._error

    def stop(self, timeout_s: float = 5.0) -> None:
        loop = self._loop
        if loop is None or self._thread is None:
            return

        def shutdown():
            self._ticker.stop()
            self._http.stop()
            for client in list(self.clients):
                client.close(1001, "dashboard stopping")
            loop.add_callback(loop.stop)

        try:
            loop.add_callback(shutdown)
        except RuntimeError:
            pass
        self._thread.join(timeout_s)


def _exact(path: str) -> str:
    """A tornado route pattern matching exactly ``path``."""
    import re
    return re.escape(path)
