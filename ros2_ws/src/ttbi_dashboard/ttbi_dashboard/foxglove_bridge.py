"""The twin's topics over the Foxglove WebSocket protocol, with the ``foxglove-sdk`` package (no ROS import).

The dashboard node hands every serialized (CDR) message it receives to ``FoxgloveBridge.log``;
the bridge forwards the bytes unchanged on a Foxglove channel of the same topic name, with
message encoding ``cdr`` and the type's full ``ros2msg`` definition as schema (from
ttbi_io.msg_definitions.find_message_definition: the same text a rosbag2 MCAP file stores), so
Foxglove decodes them as it would a ROS 2 bag. Log times are the messages' simulation time
(header.stamp, or the clock for /clock), so plots share the twin's time axis.

foxglove-sdk 0.30 serves only the subprotocol ``foxglove.sdk.v1``, the same protocol as
``foxglove.websocket.v1`` under a new name; it listens on a free local port behind a
:class:`~ttbi_dashboard.ws_subprotocol.SubprotocolFront` on the public port, which accepts both
names, so current Foxglove apps, older ones and Lichtblick connect. Open the app, "Open
connection", ``ws://127.0.0.1:8766``, and import the layout foxglove/ttbi_accelerometers.json.
"""

from __future__ import annotations

import logging
import threading

from .ws_subprotocol import LEGACY_SUBPROTOCOL, SDK_SUBPROTOCOL, SubprotocolFront

__all__ = ["FoxgloveBridge", "SUBPROTOCOL", "SUBPROTOCOLS"]

SUBPROTOCOL = SDK_SUBPROTOCOL
SUBPROTOCOLS = (SDK_SUBPROTOCOL, LEGACY_SUBPROTOCOL)

log = logging.getLogger("ttbi_dashboard.foxglove")


class FoxgloveBridge:
    """A foxglove-sdk WebSocket server with one CDR channel per forwarded ROS topic."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8766, name: str = "ttbi_dashboard"):
        import foxglove                        # optional dependency: imported only when used

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels: dict = {}
        self._lock = threading.Lock()
        self.server = foxglove.start_server(name=name, host=host, port=0, context=self._context)
        self.host = host
        try:
            self.front = SubprotocolFront(host, port, self.server.port)
        except OSError:
            self.server.stop()
            raise
        self.port = self.front.port

    @staticmethod
    def _definition(msg_type: str) -> bytes:
        from ttbi_io.msg_definitions import find_message_definition
        return find_message_definition(msg_type).encode("utf-8")

    def add_topic(self, topic: str, msg_type: str) -> bool:
        """Advertise a channel for ``topic`` (type 'pkg/msg/Name'); False if its definition is unknown."""
        with self._lock:
            if topic in self._channels:
                return True
            try:
                data = self._definition(msg_type)
            except Exception as exc:             # no .msg file found for that type
                log.warning("foxglove: not forwarding %s (%s): %s", topic, msg_type, exc)
                return False
            schema = self._foxglove.Schema(name=msg_type, encoding="ros2msg", data=data)
            self._channels[topic] = self._foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                           context=self._context)
            return True

    def log(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        channel = self._channels.get(topic)
        if channel is not None:
            channel.log(bytes(data), log_time=log_time_ns)

    @property
    def topics(self) -> list:
        return sorted(self._channels)

    def stop(self) -> None:
        self.front.stop()
        try:
            self.server.stop()
        except Exception as exc:                 # pragma: no cover - best effort at shutdown
            log.warning("foxglove: stopping the server: %s", exc)
