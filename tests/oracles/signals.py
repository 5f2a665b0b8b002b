"""robosculpt in a child process that a test stops with real signals, as a terminal would.

The suite may itself run with SIGINT ignored (a background job of a non-interactive shell, some CI
runners): ignored dispositions are inherited, and Python would then never raise KeyboardInterrupt.
So each child starts with the stop signals at their defaults and unblocked, in its own process
group (``os.killpg`` then reaches it and the processes it starts, as a terminal's Ctrl-C does).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def _defaults() -> None:
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    os.setpgrp()


def start(*args: str, code: str | None = None, cwd: Path | None = None) -> subprocess.Popen[str]:
    """``python -m robosculpt ARGS`` (or ``python -c CODE ARGS``) with the stop signals at their defaults."""
    head = ["-c", code] if code is not None else ["-m", "robosculpt"]
    return subprocess.Popen(
        [sys.executable, *head, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_defaults,
        cwd=cwd,
    )


def wait_until(condition: Callable[[], bool], proc: subprocess.Popen[str], timeout: float = 180.0) -> bool:
    """Poll ``condition`` until it holds (True) or ``proc`` ends or ``timeout`` s pass (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    return False


def group_gone(pgid: int, timeout: float = 60.0) -> bool:
    """True once no process is left in the process group ``pgid`` (the child and everything it started)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def finish(proc: subprocess.Popen[str], timeout: float = 180.0) -> tuple[int, str, str]:
    """(status, stdout, stderr) of ``proc``; killed (its group) if it does not end in ``timeout`` s."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"still running after {timeout:g} s; stderr: {err[-2000:]}") from None
    return proc.returncode, out, err
