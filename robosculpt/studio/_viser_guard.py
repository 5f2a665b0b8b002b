"""The one place that reaches into viser: its websockets server gets robosculpt's gate and logger.

viser 1.1 offers no seam for the HTTP handshake: ``viser.infra.WebsockServer`` calls
``websockets.asyncio.server.serve(ws_handler, host, port, process_request=viser_http_server, ...)``
from its thread while ``viser.ViserServer(...)`` waits for it to bind. :func:`guarded_viser`
replaces that public ``websockets`` function for the span of the constructor by one that adds

* ``process_request``: the :class:`~robosculpt.view.loopback.Gate` first (403 for a foreign Host
  or Origin and for a missing or wrong token, page and websocket alike), then viser's own
  handler; the page answered to a URL with the right token sets the token's cookie;
* ``logger``: the studio's log (``robosculpt.studio``), whose filter turns each
  record into one line without a traceback ("connection handler failed" is what a malformed
  websocket message makes of viser's consumer; the connection is dropped, the server serves on).

The event loop's exception handler is set too (asyncio's public ``set_exception_handler``): a
message that decodes but that viser's GUI handler chokes on is one line, not a traceback; and
viser's two-line warning about a message of the wrong types (the failure that follows is the line) is off.

If viser stops calling ``websockets.asyncio.server.serve`` this way, :func:`guarded_viser` stops
the server and raises (tests/view/test_studio_guard.py checks it against the installed viser):
the studio never serves unguarded.
"""

from __future__ import annotations

import logging
import threading
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ..errors import ViewerError
from ..view.loopback import Gate
from .io import LOG

__all__ = ["guarded_viser"]

_PATCH_LOCK = threading.Lock()


#: websockets' messages for a client that closed or spoke no HTTP before its handshake (a browser's
#: speculative connection does): nothing reached the studio, nothing to say (viser silences them too).
_QUIET = ("opening handshake failed", "connection rejected (200 OK)")


class _OneLine(logging.Filter):
    """Every record becomes one line: the message and, when it carries one, the exception's type and text."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if message in _QUIET:
            return False
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            detail = " ".join(f"{type(exc).__name__}: {exc}".split())
            if message == "connection handler failed":  # websockets' words when viser's consumer raised
                message = f"dropped a websocket connection after a malformed message ({detail})"
            else:
                message = f"{message}: {detail}"
        record.msg, record.args = " ".join(message.split()), None
        record.exc_info = record.exc_text = record.stack_info = None
        return True


LOG.addFilter(_OneLine())


def _loop_exception(loop: Any, context: dict[str, Any]) -> None:  # noqa: ARG001 - asyncio's signature
    exc = context.get("exception")
    detail = f"{type(exc).__name__}: {exc}" if exc is not None else str(context.get("message", "?"))
    LOG.warning("ignored a websocket message the server could not handle (%s)", " ".join(detail.split()))


def _guarded_process_request(gate: Gate, inner: Callable[..., Any] | None) -> Callable[..., Any]:
    from http import HTTPStatus

    def process_request(connection: Any, request: Any) -> Any:
        headers = request.headers
        port = int(connection.local_address[1])
        websocket = headers.get("Upgrade", "").lower() == "websocket"
        verdict = gate.check(port, headers.get("Host"), headers.get("Origin"), request.path, headers.get("Cookie"), websocket)
        if verdict.refusal is not None:
            what = "websocket" if websocket else f"request for {request.path.split('?')[0]!r}"
            LOG.warning("refused a %s: %s (403)", what, verdict.refusal)
            return connection.respond(HTTPStatus.FORBIDDEN, f"403 Forbidden: {verdict.refusal}\n")
        response = inner(connection, request) if inner is not None else None
        if response is not None and hasattr(response, "headers"):
            response.headers["Cache-Control"] = "no-store"
            response.headers["Referrer-Policy"] = "no-referrer"
            if verdict.set_cookie is not None:
                response.headers["Set-Cookie"] = verdict.set_cookie
        return response

    return process_request


@contextmanager
def _serve_patched(gate: Gate, calls: list[int]) -> Iterator[None]:
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(*args: Any, process_request: Callable[..., Any] | None = None, **kwargs: Any) -> Any:
        calls.append(1)
        kwargs.setdefault("logger", LOG)
        return original(*args, process_request=_guarded_process_request(gate, process_request), **kwargs)

    with _PATCH_LOCK:
        ws_server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]


def guarded_viser(gate: Gate, **kwargs: Any) -> Any:
    """``viser.ViserServer(**kwargs)`` whose every request passes ``gate`` first.

    Raises:
        ViewerError: the installed viser did not build its server through ``websockets.asyncio.server.serve``
            (the gate could not be installed; the server is stopped).
    """
    import viser

    calls: list[int] = []
    with _serve_patched(gate, calls):
        server = viser.ViserServer(**kwargs)
    if not calls:
        server.stop()
        raise ViewerError(
            f"viser {viser.__version__} no longer starts its server through websockets.asyncio.server.serve: "
            "the studio's Host/Origin/token check cannot be installed, so it does not serve",
            field="viser",
        )
    server.get_event_loop().call_soon_threadsafe(server.get_event_loop().set_exception_handler, _loop_exception)
    # viser warns (two lines on stderr) before it fails on a message of the wrong types: the failure is the one line
    warnings.filterwarnings("ignore", message=r"\[viser\] .* does not match annotation", category=UserWarning)
    return server
