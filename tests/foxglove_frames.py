"""Reading the frames of a Foxglove WebSocket server (the dashboard's bridge) in the tests.

The protocol (foxglove.sdk.v1 / foxglove.websocket.v1): text frames are JSON operations
(serverInfo, advertise, ...); a binary frame with opcode 0x01 is messageData: opcode (1 byte),
subscription id (uint32 LE), log time (uint64 LE, ns), then the message's CDR bytes."""

import asyncio
import json

MESSAGE_DATA = 0x01


async def read_frame(conn, wait_s: float = 0.5):
    """The next frame of ``conn`` (a tornado WebSocket client connection), decoded:
    ("json", operation dict), ("data", subscription id, log time ns, payload bytes),
    ("other", raw frame) or ("timeout",) if none came within ``wait_s``; None once the server
    closed the connection."""
    try:
        msg = await asyncio.wait_for(conn.read_message(), wait_s)
    except asyncio.TimeoutError:
        return ("timeout",)
    if msg is None:
        return None
    if isinstance(msg, str):
        return ("json", json.loads(msg))
    if msg[0] == MESSAGE_DATA:
        return ("data", int.from_bytes(msg[1:5], "little"), int.from_bytes(msg[5:13], "little"), bytes(msg[13:]))
    return ("other", msg)
