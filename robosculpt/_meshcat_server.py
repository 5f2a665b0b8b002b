"""A meshcat server bound to 127.0.0.1 only: ``python -m robosculpt._meshcat_server``.

meshcat's own ``meshcat-server`` binds its ZeroMQ socket to 127.0.0.1 but its
web server to every interface (``Application.listen(port)`` with no address).
This entry point is the same bridge with the web server on the loopback
interface. It prints ``zmq_url=...`` and ``web_url=...`` on stdout, then sends
its stdout and stderr to /dev/null so that a parent that stops reading can never
block it. :class:`robosculpt.viz.MeshcatServer` starts and stops it.
"""

from __future__ import annotations

import os
import sys

LOOPBACK = "127.0.0.1"


def _bridge_class():
    import tornado.web
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        def listen(self, port, address="", **kwargs):  # noqa: ARG002 - the address is forced
            return super().listen(port, address=LOOPBACK, **kwargs)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            static = {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}
            return LoopbackApplication(
                [
                    (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache, static),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

    return LoopbackBridge


def main() -> None:
    bridge = _bridge_class()(host=LOOPBACK)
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
