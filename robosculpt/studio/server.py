"""The studio's process lifecycle: a viser server on 127.0.0.1 only, always stopped.

The studio serves from the process that runs ``robosculpt studio`` (viser's web server
is a thread of it; runs are threads of it too), so stopping the process stops everything:

* the server binds the loopback interface only (``host="127.0.0.1"``); when the port is
  taken viser tries the next ones (port fallback), and :attr:`StudioServer.url` names the
  port it bound and carries the session's secret (``?token=...``);
* every request passes a :class:`~robosculpt.view.loopback.Gate` (loopback ``Host``, the
  server's own ``Origin`` on the websocket, the token or its cookie), installed by
  :mod:`robosculpt.studio._viser_guard`; refusals and malformed messages are one line each
  on the logger ``robosculpt.studio``;
* :func:`die_with_parent` asks Linux to send this process SIGTERM when its parent dies
  (``PR_SET_PDEATHSIG``), as the meshcat server of ``view --open`` does;
* :meth:`StudioServer.wait` returns after ``seconds`` (or never); Ctrl-C and SIGTERM
  (turned into KeyboardInterrupt by the CLI) leave it, and the ``with`` block stops the server.

viser's own console messages are silenced: only the CLI prints.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
import time
from typing import Any

from .._validate import finite_number
from ..errors import InvalidInput, ViewerError
from ..view.loopback import Gate, new_token
from ._viser_guard import guarded_viser
from .io import LOG

__all__ = ["StudioServer", "die_with_parent", "HOST", "DEFAULT_PORT", "LOG"]

#: The only interface the studio listens on.
HOST = "127.0.0.1"
#: viser's default port; the next free one is taken when it is busy.
DEFAULT_PORT = 8080


def die_with_parent() -> None:
    """Get SIGTERM when the parent process dies (Linux; elsewhere nothing). If the parent is already
    gone (reparented to init), raise KeyboardInterrupt at once."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    parent = os.getppid()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if parent == 1:
        raise KeyboardInterrupt


class StudioServer:
    """A ``viser.ViserServer`` on 127.0.0.1, as a context manager that always stops it.

    Args:
        port: The first port tried (1-65535; 0: any free port).
    """

    def __init__(self, port: int = DEFAULT_PORT) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidInput("not a TCP port", field="port", value=port, expected="an integer in 0..65535")
        self.requested_port = port
        self.server: Any = None  # a viser.ViserServer once started
        #: The session's secret: in :attr:`url`, required of every request.
        self.token = new_token()
        self.gate = Gate(self.token, "studio")

    def start(self) -> StudioServer:
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                self.server = guarded_viser(self.gate, host=HOST, port=self.requested_port, verbose=False)
        except OSError as exc:
            raise ViewerError(f"cannot start the studio's server: {exc}", field="port", value=self.requested_port) from None
        return self

    @property
    def port(self) -> int:
        if self.server is None:
            raise ViewerError("the studio's server is not running", field="server")
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        """The page's address (loopback only), with the session's token."""
        return f"http://{HOST}:{self.port}/{self.gate.url_query()}"

    @property
    def pid(self) -> int:
        """The process that serves (this one)."""
        return os.getpid()

    def wait(self, seconds: float | None = None) -> None:
        """Serve for ``seconds`` (None: until interrupted)."""
        if seconds is not None:
            seconds = finite_number(seconds, "seconds", positive=True)
        deadline = None if seconds is None else time.monotonic() + seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))

    def stop(self) -> None:
        """Stop the server and its threads; safe to call twice."""
        server, self.server = self.server, None
        if server is not None:
            with contextlib.redirect_stdout(io.StringIO()):
                server.stop()

    def __enter__(self) -> StudioServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
