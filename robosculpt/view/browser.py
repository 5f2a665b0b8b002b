"""Screenshots of a page in headless Chromium (the browser test, ``robosculpt view --screenshot``).

Chromium runs with a fresh profile in a temporary folder, in its own session,
and the whole session is killed when the screenshot is taken or the time is up,
so no browser process outlives :func:`screenshot`. WebGL renders on the CPU
(SwiftShader), so this works on a machine without a GPU or display.

The page is driven over the DevTools pipe (:mod:`.devtools`) and runs in real time: Chromium's
``--screenshot --virtual-time-budget`` was used before, and its virtual clock stalled on animated WebGL
pages (seen once in ten shots idle, three times in a row on a loaded CI machine).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .._validate import finite_number, positive_int
from ..errors import InvalidInput, ViewerError
from ..io import atomic_writer
from .devtools import DevToolsError, DevToolsTimeout, capture

__all__ = ["find_chromium", "screenshot", "Screenshot", "CHROMIUM_FLAGS", "session_processes"]

#: The flags of the headless run (issue 6), plus a fresh --user-data-dir per call.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--hide-scrollbars",
    "--mute-audio",
)
_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) executable on PATH, else None (``$ROBOSCULPT_CHROMIUM`` wins)."""
    env = os.environ.get("ROBOSCULPT_CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for name in _NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


@dataclass(frozen=True)
class Screenshot:
    """A finished screenshot: the PNG, the browser's process id, the wall time (s), every attempt's pid."""

    path: Path
    pid: int
    seconds: float
    pids: tuple[int, ...] = ()


def session_processes(sid: int) -> list[int]:
    """Process ids (Linux /proc) whose session id is ``sid``: what is left of a browser or server."""
    pids: list[int] = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if len(fields) > 3 and int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


def _kill_session(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=5)
    deadline = time.monotonic() + 5
    while session_processes(proc.pid) and time.monotonic() < deadline:
        for pid in session_processes(proc.pid):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.05)


def _last_message(log: Path) -> str:
    noise = ("GL Driver Message", "dbus", "Fontconfig")
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip() and not any(n in ln for n in noise)]
    return lines[-1] if lines else "no output"


def screenshot(
    url: str | os.PathLike,
    output: str | os.PathLike,
    *,
    width: int = 1000,
    height: int = 750,
    wait_ms: int = 2500,
    frames: int = 3,
    timeout: float = 60.0,
    attempts: int = 2,
    chromium: str | None = None,
) -> Screenshot:
    """Load ``url`` (a URL, or a path to an HTML file) in headless Chromium and save a PNG.

    Args:
        url: http(s) URL or local HTML file.
        output: PNG file to write.
        width, height: window size (px).
        wait_ms: real time the page runs after its load event before the shot (ms), for WebGL and scripts.
        frames: animation frames the page must have drawn by then (WebGL draws in them).
        timeout: wall-clock limit (s) of one attempt; the browser is killed past it.
        attempts: tries before giving up (a fresh browser each).
        chromium: executable; default :func:`find_chromium`.

    Raises:
        ViewerError: no Chromium, or it failed or timed out (with its last message).
    """
    exe = chromium or find_chromium()
    if exe is None:
        raise ViewerError("no Chromium found on PATH", field="chromium", expected="apt-get install -y chromium")
    width, height = positive_int(width, "width"), positive_int(height, "height")
    wait_ms = positive_int(wait_ms, "wait_ms")
    frames = positive_int(frames, "frames")
    timeout = finite_number(timeout, "timeout", positive=True)
    attempts = positive_int(attempts, "attempts")
    target = str(url)
    if "://" not in target:
        page = Path(target)
        if not page.is_file():
            raise InvalidInput("no such page", field="url", value=target)
        target = page.resolve().as_uri()
    output = Path(output).resolve()
    if not output.parent.is_dir():
        raise InvalidInput("output folder does not exist", field="output", value=str(output.parent))
    start = time.perf_counter()
    pids: list[int] = []
    for attempt in range(1, attempts + 1):
        try:
            _one_shot(exe, target, output, (width, height), (wait_ms, frames), timeout, pids)
            break
        except _Hung as hung:
            if attempt == attempts:
                raise ViewerError(
                    f"Chromium did not finish within {timeout:g} s in {attempts} attempt(s); last message: {hung}",
                    field="chromium",
                    value=target,
                ) from None
    return Screenshot(output, pids[-1], time.perf_counter() - start, tuple(pids))


class _Hung(Exception):
    """One attempt timed out (message: Chromium's last line)."""


def _one_shot(
    exe: str, target: str, output: Path, size: tuple[int, int], settle: tuple[int, int], timeout: float, pids: list[int]
) -> None:
    (width, height), (wait_ms, frames) = size, settle
    with tempfile.TemporaryDirectory(prefix="robosculpt-chromium-") as profile:
        command = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}/user-data", f"--window-size={width},{height}"]
        log = Path(profile) / "log.txt"
        started: list[subprocess.Popen[bytes]] = []
        with open(log, "wb") as err:
            try:
                png = capture(
                    command,
                    target,
                    width=width,
                    height=height,
                    wait_ms=wait_ms,
                    frames=frames,
                    timeout=timeout,
                    log=err,
                    started=started,
                )
            except DevToolsTimeout as late:
                raise _Hung(f"{late}; {_last_message(log)}") from None
            except DevToolsError as exc:
                raise ViewerError(f"Chromium failed: {exc}; {_last_message(log)}", field="chromium") from None
            finally:
                for proc in started:
                    pids.append(proc.pid)
                    _kill_session(proc)
        with atomic_writer(output, "wb") as fh:
            fh.write(png)
