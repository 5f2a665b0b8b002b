"""Clients of the local servers written from the protocols, not from the servers' code.

* :func:`status`: one raw HTTP/1.1 request over a socket, any ``Host``, ``Origin`` and
  ``Cookie``, optionally a websocket upgrade (RFC 6455 headers): the status code the server answers.
* :class:`ViserPage`: what viser's browser client does on the wire, with the ``websockets``
  client: the handshake (subprotocol ``viser-v<version>``), the server's frames decoded
  (16-byte header, zstd, msgpack: viser's documented wire format), and GUI updates sent back.
"""

from __future__ import annotations

import asyncio
import base64
import os
import socket
from typing import Any


def status(
    port: int,
    target: str = "/",
    host: str | None = None,
    origin: str | None = None,
    cookie: str | None = None,
    websocket: bool = False,
    subprotocol: str | None = None,
) -> int:
    """The status code of one request to 127.0.0.1:``port`` (``host`` None: ``127.0.0.1:port``)."""
    lines = [f"GET {target} HTTP/1.1", f"Host: {host if host is not None else f'127.0.0.1:{port}'}"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    if cookie is not None:
        lines.append(f"Cookie: {cookie}")
    if websocket:
        key = base64.b64encode(os.urandom(16)).decode()
        lines += ["Upgrade: websocket", "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
        if subprotocol is not None:
            lines.append(f"Sec-WebSocket-Protocol: {subprotocol}")
    else:
        lines.append("Connection: close")
    with socket.create_connection(("127.0.0.1", port), timeout=20) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = b""
        while b"\r\n" not in head:
            chunk = sock.recv(4096)
            if not chunk:
                break
            head += chunk
    return int(head.split(b" ", 2)[1])


def _msgpack(value: Any) -> bytes:
    import msgspec

    return bytes(msgspec.msgpack.encode(value))


#: Frames no page of viser's sends and that viser's server cannot decode (each ends its connection).
MALFORMED = [
    "a text frame",
    b"\xff\xfe not msgpack",
    _msgpack([1, 2, 3]),
    _msgpack({"no": "type"}),
    _msgpack({"type": "NoSuchMessage"}),
    _msgpack({"type": "GuiUpdateMessage"}),
    _msgpack({"type": "ViewerCameraMessage", "wxyz": "x"}),
]


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one frame from viser's server: [8 B size][8 B compressed size][zstd msgpack]..."""
    import msgspec
    import zstandard

    size, compressed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + compressed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


#: The camera message a page sends once its view is set up.
CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [1.0, 1.0, 1.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}


class ViserPage:
    """A websocket to the studio that speaks as viser's page does.

    Args:
        port, token: The studio's (the token goes in the URL, as the printed URL carries it).
        origin: The ``Origin`` sent (default the server's own).
    """

    def __init__(self, port: int, token: str, origin: str | None = None) -> None:
        self.port, self.token = port, token
        self.origin = origin if origin is not None else f"http://127.0.0.1:{port}"
        self.messages: list[dict[str, Any]] = []
        self.ws: Any = None

    async def __aenter__(self) -> ViserPage:
        import viser
        from websockets.asyncio.client import connect

        self.ws = await connect(
            f"ws://127.0.0.1:{self.port}/?token={self.token}",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            origin=self.origin,  # type: ignore[arg-type]
            max_size=None,
        )
        await self.read(until="ReplayDoneMessage")
        await self.send(CAMERA)  # viser counts a page as connected from its first camera message on
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.ws.close()

    async def read(self, until: str | None = None, seconds: float = 30.0) -> list[dict[str, Any]]:
        """Frames for ``seconds``, until a message of type ``until`` or until the server closes; the new messages."""
        from websockets.exceptions import ConnectionClosed

        new: list[dict[str, Any]] = []
        loop = asyncio.get_running_loop()
        deadline = loop.time() + seconds
        while loop.time() < deadline:
            try:
                frame = await asyncio.wait_for(self.ws.recv(), max(0.01, deadline - loop.time()))
            except (asyncio.TimeoutError, ConnectionClosed):
                break
            new += decode_frame(frame)
            if until is not None and any(m["type"] == until for m in new):
                break
        self.messages += new
        return new

    def uuid(self, label: str) -> str:
        """The GUI element labelled ``label``."""
        found = [m["uuid"] for m in self.messages if m["type"].startswith("Gui") and m.get("props", {}).get("label") == label]
        assert len(found) == 1, (label, found)
        return str(found[0])

    async def send(self, message: dict[str, Any]) -> None:
        """One message, msgpack-encoded, as the page sends them."""
        import msgspec

        await self.ws.send(msgspec.msgpack.encode(message))

    async def update(self, label: str, value: Any) -> None:
        """What the page sends when the user types ``value`` into, or presses, the element ``label``."""
        await self.send({"type": "GuiUpdateMessage", "uuid": self.uuid(label), "updates": {"value": value}})

    async def notification(self, seconds: float = 30.0) -> tuple[str, str]:
        """(title, body) of the next notification the studio shows."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + seconds
        while loop.time() < deadline:
            for m in await self.read(until="NotificationShowMessage", seconds=deadline - loop.time()):
                if m["type"] == "NotificationShowMessage":
                    props = m.get("props", m)
                    return str(props.get("title")), str(props.get("body"))
        raise AssertionError("no notification")
