"""A meshcat server bound to 127.0.0.1 only: ``python -m robosculpt.view._meshcat_bridge``.

meshcat's own ``meshcat-server`` binds its ZeroMQ socket to 127.0.0.1 but its
web server to every interface (``Application.listen(port)`` with no address).
This entry point is the same bridge with the web server on the loopback
interface, plus one page of robosculpt's: ``/robosculpt/`` shows meshcat's viewer
full-window with the legend read from the file named by ``--legend`` (written by
the parent once the scene is built). It prints ``zmq_url=...`` and ``web_url=...`` on stdout, then sends
its stdout and stderr to /dev/null so that a parent that stops reading can never
block it. :class:`robosculpt.view.MeshcatServer` starts and stops it.
"""

from __future__ import annotations

import os
import sys
from typing import Any

LOOPBACK = "127.0.0.1"


_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>robosculpt (live)</title>
<style>html, body {{ margin: 0; height: 100%; overflow: hidden; }}
iframe {{ border: 0; width: 100vw; height: 100vh; }}</style></head>
<body><iframe src="/static/" title="meshcat"></iframe>{legend}</body></html>
"""


def _bridge_class(legend_file: str | None) -> Any:
    import tornado.web
    from meshcat.servers import zmqserver

    class LegendPage(tornado.web.RequestHandler):
        def get(self) -> None:
            legend = ""
            if legend_file and os.path.exists(legend_file):
                with open(legend_file, encoding="utf-8") as fh:
                    legend = fh.read()
            self.set_header("Cache-Control", "no-store")
            self.write(_PAGE.format(legend=legend))

    class LoopbackApplication(tornado.web.Application):
        def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:  # noqa: ARG002 - address forced
            return super().listen(port, address=LOOPBACK, **kwargs)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self) -> Any:
            static = {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}
            return LoopbackApplication(
                [
                    (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache, static),
                    (r"/robosculpt/?", LegendPage),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

    return LoopbackBridge


def main() -> None:
    legend = sys.argv[sys.argv.index("--legend") + 1] if "--legend" in sys.argv else None
    bridge = _bridge_class(legend)(host=LOOPBACK)
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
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
