"""What the kernel says of processes and sockets (/proc), for the tests that leave nothing behind, and the studio they start."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple


def gone(pid: int) -> bool:
    """True when no live process has this pid (a zombie counts as gone: it runs nothing)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def listeners(port: int) -> list[str]:
    """Local addresses (hex, as /proc/net/tcp writes them) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as fh:
            for line in fh.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                if state == "0A" and int(local.rsplit(":", 1)[1], 16) == port:
                    out.append(local.rsplit(":", 1)[0])
    return out


class StartedStudio(NamedTuple):
    """A ``robosculpt studio`` process and what its first line says: port, pid and the session's token."""

    proc: subprocess.Popen[str]
    port: int
    pid: int
    token: str

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/?token={self.token}"


def start_studio(*args: str, stderr: Any = subprocess.PIPE, cwd: Any = None) -> StartedStudio:
    """``robosculpt studio ARGS`` in a new process, and what the line it prints first says.

    Args:
        stderr: Where its stderr goes (a pipe, or an open file a test reads while it serves).
        cwd: Its current folder.
    """
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosculpt", "studio", *args], stdout=subprocess.PIPE, stderr=stderr, text=True, cwd=cwd
    )
    line = proc.stdout.readline() if proc.stdout else ""
    match = re.search(r"serving http://127\.0\.0\.1:(\d+)/\?token=([0-9a-f]{48}) \(studio pid (\d+), 127\.0\.0\.1 only\)", line)
    assert match, line + (proc.stderr.read() if proc.stderr and proc.poll() is not None else "")
    return StartedStudio(proc, int(match.group(1)), int(match.group(3)), match.group(2))


@contextmanager
def small_tmpfs(folder: Path, size: str = "8m") -> Iterator[Path]:
    """``folder`` as a tmpfs of ``size`` (a full disk on demand), unmounted afterwards; the test skips where
    this machine cannot mount one."""
    import shutil

    import pytest

    folder.mkdir(parents=True, exist_ok=True)
    mount = shutil.which("mount")
    if mount is None or subprocess.run([mount, "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)]).returncode:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)
