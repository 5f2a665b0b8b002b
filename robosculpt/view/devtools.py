"""A minimal Chrome DevTools Protocol client over ``--remote-debugging-pipe`` (stdlib only).

Chromium reads commands from its fd 3 and writes replies and events to its fd 4, each a JSON object ended by
a NUL byte. :func:`capture` loads a page, lets it run in real time for a while and a number of animation
frames, and returns the PNG the compositor shows: unlike ``--virtual-time-budget`` (whose clock stalls now and
then on an animated WebGL page, and for good while a request is pending), nothing here waits on a clock the
page can stop.
"""

from __future__ import annotations

import base64
import json
import os
import select
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any

__all__ = ["capture", "DevToolsTimeout", "DevToolsError"]


class DevToolsTimeout(Exception):
    """No reply came before the deadline (message: what was awaited)."""


class DevToolsError(Exception):
    """Chromium answered a command with an error, or closed the pipe."""


#: The page has run ``wait_ms`` of real time after its load event and drawn ``frames`` animation frames.
_SETTLED = (
    "new Promise(done => {{ const t0 = performance.now(); let n = 0;"
    " const tick = () => (++n >= {frames} && performance.now() - t0 >= {wait_ms}) ? done(n) : requestAnimationFrame(tick);"
    " requestAnimationFrame(tick); }})"
)


class _Pipe:
    def __init__(self, commands: int, replies: int, deadline: float) -> None:
        self._commands, self._replies, self._deadline = commands, replies, deadline
        self._buffer = b""
        self._next_id = 0

    def call(self, method: str, params: Mapping[str, object] | None = None, session: str | None = None) -> dict[str, Any]:
        self._next_id += 1
        message: dict[str, object] = {"id": self._next_id, "method": method, "params": dict(params or {})}
        if session is not None:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        reply = self._until(lambda m: m.get("id") == self._next_id, method)
        if "error" in reply:
            raise DevToolsError(f"{method}: {reply['error']}")
        result = reply.get("result", {})
        return result if isinstance(result, dict) else {}

    def event(self, method: str) -> dict[str, Any]:
        return self._until(lambda m: m.get("method") == method, method)

    def _until(self, wanted: Callable[[dict[str, Any]], bool], what: str) -> dict[str, Any]:
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                try:
                    message = json.loads(raw)  # a JSON object: the protocol's messages are untyped
                except ValueError:
                    raise DevToolsError(f"not a DevTools message: {raw[:80]!r}") from None
                if isinstance(message, dict) and wanted(message):
                    return message
            left = self._deadline - time.monotonic()
            if left <= 0:
                raise DevToolsTimeout(f"waiting for {what}")
            ready, _, _ = select.select([self._replies], [], [], left)
            if ready:
                chunk = os.read(self._replies, 1 << 20)
                if not chunk:
                    raise DevToolsError(f"Chromium closed its DevTools pipe while waiting for {what}")
                self._buffer += chunk


def capture(
    command: Sequence[str],
    url: str,
    *,
    width: int,
    height: int,
    wait_ms: int,
    frames: int,
    timeout: float,
    log: IO[bytes],
    started: list[subprocess.Popen[bytes]],
) -> bytes:
    """Start ``command`` (a Chromium with its flags, without a URL), load ``url`` and return the PNG it shows.

    Args:
        command: The browser's argv; ``--remote-debugging-pipe about:blank`` is appended.
        url: The page to load.
        width, height: Viewport (px).
        wait_ms: Real time the page runs after its load event before the shot (ms).
        frames: Animation frames it must have drawn by then (WebGL draws in them).
        timeout: Wall-clock limit of the whole exchange (s).
        log: Where the browser's stdout and stderr go.
        started: The started process is appended: the caller kills its session, whatever happens.

    Returns:
        The PNG bytes.

    Raises:
        DevToolsTimeout: the page did not load or settle within ``timeout``.
        DevToolsError: Chromium refused a command or exited.
    """
    to_browser_r, to_browser_w = os.pipe()
    from_browser_r, from_browser_w = os.pipe()

    # a small trampoline gives the browser our pipe ends as its fd 3 (commands) and fd 4 (replies), then becomes
    # it (exec: the process is the browser's); a shell cannot, dash's redirections take one-digit fds only
    trampoline = (
        "import fcntl, os, sys; ends = [int(a) for a in sys.argv[1:3]];"
        " high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in ends]; [os.close(fd) for fd in ends];"
        " os.dup2(high[0], 3); os.dup2(high[1], 4); [os.close(fd) for fd in high]; os.execvp(sys.argv[3], sys.argv[3:])"
    )
    wiring = [sys.executable, "-I", "-S", "-c", trampoline, str(to_browser_r), str(from_browser_w)]
    try:
        proc = subprocess.Popen(
            [*wiring, *command, "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,
            pass_fds=(to_browser_r, from_browser_w),
        )
    finally:
        os.close(to_browser_r)
        os.close(from_browser_w)
    started.append(proc)
    pipe = _Pipe(to_browser_w, from_browser_r, time.monotonic() + timeout)
    try:
        targets = pipe.call("Target.getTargets")["targetInfos"]
        page = next((t for t in targets if isinstance(t, dict) and t.get("type") == "page"), None)
        if page is None:
            raise DevToolsError("Chromium opened no page")
        session = str(pipe.call("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"])
        pipe.call("Page.enable", session=session)
        metrics = {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}
        pipe.call("Emulation.setDeviceMetricsOverride", metrics, session=session)
        pipe.call("Page.navigate", {"url": url}, session=session)
        pipe.event("Page.loadEventFired")
        settled = _SETTLED.format(frames=frames, wait_ms=wait_ms)
        pipe.call("Runtime.evaluate", {"expression": settled, "awaitPromise": True}, session=session)
        shot = pipe.call("Page.captureScreenshot", {"format": "png"}, session=session)
        return base64.b64decode(str(shot["data"]))
    finally:
        os.close(to_browser_w)
        os.close(from_browser_r)
