"""A meshcat server on 127.0.0.1 only, started and always stopped (process group, parent death).

The server process is :mod:`robosculpt.view._meshcat_bridge`: meshcat's ZeroMQ-websocket
bridge with its web server bound to the loopback interface and one extra page,
``/robosculpt/``, the viewer full-window with a legend.
"""

from __future__ import annotations

import contextlib
import io
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from typing import IO, Any

from .._validate import finite_number
from ..errors import ViewerError
from ..io import atomic_write_text

__all__ = ["MeshcatServer"]


def _set_parent_death_signal() -> None:  # runs in the child before exec (Linux): die with the parent
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class MeshcatServer:
    """A meshcat server on 127.0.0.1, as a context manager that always stops it.

    Attributes:
        pid: the server's process id (its own session, so it can be checked and killed as a group).
        zmq_url, web_url: where it listens (loopback only); web_url is meshcat's viewer, with the token.
        page_url: the viewer full-window with the legend of :meth:`set_legend`, with the token.
        token: the session's secret, without which the web server answers 403 (``?token=`` in the URLs).
    """

    def __init__(self, timeout: float = 20.0) -> None:
        self.timeout = finite_number(timeout, "timeout", positive=True)
        self.proc: subprocess.Popen[bytes] | None = None
        self.zmq_url = self.web_url = self.page_url = self.token = ""
        self._visualizer: Any = None
        self._legend: str | None = None

    def set_legend(self, html_fragment: str) -> None:
        """HTML shown over the viewer at :attr:`page_url` (e.g. ``Scene.legend_html()`` in a div)."""
        if self._legend is None:
            raise ViewerError("the meshcat server is not running", field="server")
        atomic_write_text(self._legend, html_fragment)

    @property
    def pid(self) -> int:
        if self.proc is None:
            raise ViewerError("the meshcat server is not running", field="server")
        return self.proc.pid

    def start(self) -> MeshcatServer:
        errlog = tempfile.TemporaryFile()
        fd, self._legend = tempfile.mkstemp(prefix="robosculpt-legend-", suffix=".html")
        os.close(fd)
        try:
            self.proc = self._spawn(errlog)
        except OSError as exc:
            errlog.close()
            self.stop()
            raise ViewerError(f"cannot start the meshcat server: {exc}", field="server") from None
        try:
            self.zmq_url = self._read_line("zmq_url=")
            web_url = self._read_line("web_url=")
            self.token = self._read_line("token=")
            self.web_url = f"{web_url}?token={self.token}"
            self.page_url = f"{web_url.replace('/static/', '/robosculpt/')}?token={self.token}"
        except BaseException:
            errlog.seek(0)
            tail = errlog.read().decode(errors="replace").strip().splitlines()[-1:]
            self.stop()
            if tail:
                raise ViewerError(f"the meshcat server did not start: {tail[0]}", field="server") from None
            raise
        finally:
            errlog.close()
        return self

    def _spawn(self, errlog: IO[bytes]) -> subprocess.Popen[bytes]:
        return subprocess.Popen(
            [sys.executable, "-u", "-m", "robosculpt.view._meshcat_bridge", "--legend", str(self._legend)],
            bufsize=0,  # unbuffered: select() on the pipe then sees every line not yet read
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=errlog,
            start_new_session=True,
            preexec_fn=_set_parent_death_signal,
        )

    def _read_line(self, prefix: str) -> str:
        deadline = time.monotonic() + self.timeout
        proc = self.proc
        if proc is None or proc.stdout is None:
            raise ViewerError("the meshcat server is not running", field="server")
        out = proc.stdout
        while time.monotonic() < deadline:
            ready, _, _ = select.select([out], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            line = out.readline().decode(errors="replace").strip()
            if line.startswith(prefix):
                return line[len(prefix) :]
            if not line and proc.poll() is not None:
                raise ViewerError("the meshcat server exited while starting", field="server", value=proc.returncode)
        raise ViewerError(f"the meshcat server did not start within {self.timeout:g} s", field="server")

    def visualizer(self) -> Any:
        """A ``meshcat.Visualizer`` connected to this server (meshcat's banner silenced)."""
        import meshcat

        if self._visualizer is None:
            _own_zmq_context()
            with contextlib.redirect_stdout(io.StringIO()):
                self._visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        return self._visualizer

    def stop(self) -> None:
        """Stop the server and anything in its session; safe to call twice."""
        if self._visualizer is not None:
            with contextlib.suppress(Exception):
                self._visualizer.window.zmq_socket.close(linger=0)
            self._visualizer = None
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
        if self._legend is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._legend)
            self._legend = None

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _own_zmq_context() -> None:
    """Give this process its own zmq context for meshcat's visualizers.

    meshcat's ``ViewerWindow`` shares one context made when meshcat is imported. A zmq context does
    not survive ``fork``: a forked process that inherits one the parent has used lacks its I/O threads,
    and its first request hangs. So each process makes its own before its first visualizer.
    """
    import zmq
    from meshcat.visualizer import ViewerWindow

    if getattr(ViewerWindow, "_robosculpt_pid", None) != os.getpid():
        ViewerWindow.context = zmq.Context()
        ViewerWindow._robosculpt_pid = os.getpid()
