"""A meshcat server bound to 127.0.0.1 only: ``python -m robosculpt.view._meshcat_bridge``.

meshcat's own ``meshcat-server`` binds its ZeroMQ socket to 127.0.0.1 but its
web server to every interface (``Application.listen(port)`` with no address).
This entry point is the same bridge with the web server on the loopback
interface, plus one page of robosculpt's: ``/robosculpt/`` shows meshcat's viewer
full-window with the legend read from the file named by ``--legend`` (written by
the parent once the scene is built). It prints ``zmq_url=...``, ``web_url=...`` and ``token=...`` on stdout,
then sends its stdout and stderr to /dev/null so that a parent that stops reading can never
block it. :class:`robosculpt.view.MeshcatServer` starts and stops it.

Every page, static file and websocket passes a :class:`~robosculpt.view.loopback.Gate` first
(loopback ``Host``, the server's own ``Origin``, the session's token from ``?token=`` or its
cookie): anything else gets 403. The token is made here and printed once on stdout, for the parent only.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from .loopback import Gate, new_token, origin_allowed

LOOPBACK = "127.0.0.1"


_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>robosculpt (live)</title>
<style>html, body {{ margin: 0; height: 100%; overflow: hidden; }}
iframe {{ border: 0; width: 100vw; height: 100vh; }}</style></head>
<body><iframe src="/static/" title="meshcat"></iframe>{legend}</body></html>
"""


def _bridge_class(legend_file: str | None, gate: Gate) -> Any:
    import tornado.web
    from meshcat.servers import zmqserver

    def check(handler: Any) -> None:
        """The gate, before any handler's own method (tornado's ``prepare``): 403 when refused."""
        request = handler.request
        port = handler.application.port
        headers = request.headers
        websocket = headers.get("Upgrade", "").lower() == "websocket"
        verdict = gate.check(port, headers.get("Host"), headers.get("Origin"), request.uri, headers.get("Cookie"), websocket)
        if verdict.refusal is not None:
            raise tornado.web.HTTPError(403, reason="Forbidden", log_message=verdict.refusal)
        handler.set_header("Cache-Control", "no-store")
        handler.set_header("Referrer-Policy", "no-referrer")
        if verdict.set_cookie is not None:
            handler.add_header("Set-Cookie", verdict.set_cookie)

    class StaticFiles(zmqserver.StaticFileHandlerNoCache):
        def prepare(self) -> None:
            check(self)

    class Socket(zmqserver.WebSocketHandler):
        def prepare(self) -> None:
            check(self)

        def check_origin(self, origin: str) -> bool:
            return origin_allowed(origin, self.application.port)

    class LegendPage(tornado.web.RequestHandler):
        def prepare(self) -> None:
            check(self)

        def get(self) -> None:
            legend = ""
            if legend_file and os.path.exists(legend_file):
                with open(legend_file, encoding="utf-8") as fh:
                    legend = fh.read()
            self.set_header("Cache-Control", "no-store")
            self.write(_PAGE.format(legend=legend))

    class LoopbackApplication(tornado.web.Application):
        port = 0

        def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:  # noqa: ARG002 - address forced
            server = super().listen(port, address=LOOPBACK, **kwargs)
            self.port = port
            return server

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self) -> Any:
            static = {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}
            return LoopbackApplication(
                [
                    (r"/static/(.*)", StaticFiles, static),
                    (r"/robosculpt/?", LegendPage),
                    (r"/", Socket, {"bridge": self}),
                ]
            )

    return LoopbackBridge


def main() -> None:
    legend = sys.argv[sys.argv.index("--legend") + 1] if "--legend" in sys.argv else None
    gate = Gate(new_token(), "meshcat")
    bridge = _bridge_class(legend, gate)(host=LOOPBACK)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\ntoken={gate.token}\n")
    sys.stdout.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
