"""Every stop ends in one line: real SIGINT, SIGTERM, SIGHUP and SIGQUIT sent to real robosculpt processes at
several moments, and ``--scheduler`` at a port that accepts and never answers (issue 21, section 4)."""

from __future__ import annotations

import os
import signal
import socket
import threading
from pathlib import Path

import pytest
from oracles.signals import finish, group_gone, start, wait_until
from oracles.study import SHORT_TASK, write_study

INTERRUPTED = "robosculpt: interrupted\n"
pytestmark = pytest.mark.subprocess


class SilentServer:
    """A socket on 127.0.0.1 that accepts every connection and never sends a byte."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.accepted: list[socket.socket] = []
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted.append(conn)

    def close(self) -> None:
        self.sock.close()
        for conn in self.accepted:
            conn.close()


@pytest.fixture
def silent():
    server = SilentServer()
    yield server
    server.close()


def _scheduler_argv(command: str, tmp_path: Path, address: str) -> list[str]:
    if command == "optimize":
        return ["optimize", str(write_study(tmp_path)), "-o", str(tmp_path / "study"), "--scheduler", address]
    if command == "manipulability":
        return ["manipulability", "--samples", "1000", "-o", str(tmp_path / "m.npz"), "--scheduler", address]
    return ["placement", "--origins", "-0.15", "0", "0.15", "--scheduler", address, "-o", str(tmp_path / "p.npz")]


@pytest.mark.parametrize("command", ["optimize", "manipulability", "placement"])
def test_a_scheduler_that_never_answers_is_one_error_line(tmp_path, silent, command):
    """Before: each waited for ever. Now: exit 2 once the 5 s timeout is out, naming --scheduler and the address."""
    argv = _scheduler_argv(command, tmp_path, silent.address)
    before = set(tmp_path.iterdir())
    status, _, err = finish(start(*argv), timeout=120)
    assert status == 2, err
    assert err.count("\n") == 1 and err.startswith("robosculpt: error: --scheduler: ")
    assert "did not answer within 5 s" in err and silent.address in err
    assert silent.accepted, "the command never connected"
    assert set(tmp_path.iterdir()) - before == set()  # no output, no study folder


def test_ctrl_c_stops_the_wait_for_a_scheduler(tmp_path, silent):
    proc = start(*_scheduler_argv("optimize", tmp_path, silent.address))
    assert wait_until(lambda: bool(silent.accepted), proc), proc.stderr.read() if proc.stderr else ""
    os.killpg(proc.pid, signal.SIGINT)
    status, _, err = finish(proc, timeout=60)
    assert (status, err) == (130, INTERRUPTED)


# ---------------------------------------------------------------- task mastoid: trimesh's except BaseException
@pytest.mark.parametrize("moments", [(0.5,), (1.8,), (2.0,), (2.2,), (4.0,), (6.0,), (3.0, 3.05)], ids=str)
def test_task_mastoid_interrupted_at_any_moment_is_one_line_and_no_file(tmp_path, moments):
    """Ctrl-C during the imports, the mesh load and the sampling; a quick second Ctrl-C too: always 130, one line."""
    import time

    out = tmp_path / "t.npz"
    proc = start("task", "mastoid", "-o", str(out), "--csv", str(tmp_path / "t.csv"))
    t0 = time.monotonic()
    for moment in moments:
        time.sleep(max(0.0, moment - (time.monotonic() - t0)))
        if proc.poll() is not None:
            break
        os.killpg(proc.pid, signal.SIGINT)
    status, _, err = finish(proc)
    if status == 0:  # a machine fast enough to finish first: nothing was interrupted
        pytest.skip(f"task mastoid finished before {moments[-1]} s")
    if status == -signal.SIGINT and moments[0] < 1.0:
        # killed by SIGINT itself: the interrupt came before the interpreter ran robosculpt's first line (a loaded
        # machine starts Python slower than 0.5 s); once robosculpt.__main__ runs, every Ctrl-C ends in 130
        pytest.skip(f"the interpreter had not reached robosculpt by {moments[0]} s")
    assert (status, err) == (130, INTERRUPTED)
    assert list(tmp_path.iterdir()) == []


SWALLOWING = """
import os, signal, sys, time
import robosculpt.cli.task as task
from robosculpt.io import atomic_write_text

class Finalized:
    def __del__(self):  # a signal here is "Exception ignored in ...": printed, and lost
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)

def swallowing(args):
    if sys.argv[1] == "except":
        try:  # as trimesh wraps its imports and some calls
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
        except BaseException:
            pass
    else:
        Finalized()
    atomic_write_text(args.output, "computed after the interrupt")
    return 0

task.cmd_task = swallowing
sys.argv = ["robosculpt", "task", "task1", "-o", sys.argv[2]]
from robosculpt.cli import run
run()
"""


@pytest.mark.parametrize("where", ["except", "finalizer"])
def test_a_swallowed_interrupt_still_stops_the_command(tmp_path, where):
    """Before: exit 0 and the file written (and a traceback from the finalizer). Now: 130, one line, no file."""
    out = tmp_path / "out.txt"
    status, _, err = finish(start(where, str(out), code=SWALLOWING))
    assert (status, err) == (130, INTERRUPTED)
    assert not out.exists() and list(tmp_path.iterdir()) == []


AT_EXIT = """
import atexit, os, signal, sys, threading, time
import robosculpt.cli.task as task

def finished(args):
    if sys.argv[1] == "atexit":
        atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))
    else:  # a second Ctrl-C while the interpreter is exiting (after gc.freeze)
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
    return 0

task.cmd_task = finished
sys.argv = ["robosculpt", "task", "task1", "-o", sys.argv[2]]
from robosculpt.cli import run
run()
"""


@pytest.mark.parametrize("when", ["atexit", "shutdown"])
def test_a_signal_while_exiting_prints_no_traceback(tmp_path, when):
    status, _, err = finish(start(when, str(tmp_path / "unused.npz"), code=AT_EXIT))
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert status in (0, 130) and err in ("", INTERRUPTED)


# ---------------------------------------------------------------- SIGHUP, SIGQUIT like SIGINT and SIGTERM
@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT, signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_every_stop_signal_removes_the_maps_temporary(tmp_path, sig):
    """Before: SIGHUP (a closed terminal) and SIGQUIT killed the process and left a 480 MB .tmp."""
    out = tmp_path / "m.npz"
    proc = start("manipulability", "--samples", "20000000", "-o", str(out), "--quiet")
    assert wait_until(lambda: any(tmp_path.iterdir()), proc)  # the temporary appears once sampling starts
    os.kill(proc.pid, sig)
    status, _, err = finish(proc)
    assert (status, err) == (130, INTERRUPTED)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- optimize: Dask workers in the terminal's group
def _evaluations(folder: Path) -> int:
    path = folder / "evaluations.csv"
    return path.read_text().count("\n") - 1 if path.exists() else -1


@pytest.mark.slow
@pytest.mark.parametrize("moment", ["cluster start", "evaluations", "resumed"])
def test_ctrl_c_on_optimize_is_one_line_and_stops_every_worker(tmp_path, moment):
    """Ctrl-C reaches the whole process group, the LocalCluster's workers too. Before: ~50 lines of worker
    tracebacks (and a heartbeat traceback on a resumed study). Now: one line, 130, no process left."""
    study, folder = write_study(tmp_path, budget=40), tmp_path / "study"
    argv = ["optimize", str(study), "-o", str(folder), "--workers", "2", "--quiet", "--no-report"]
    if moment == "resumed":
        first = start(*argv)
        assert wait_until(lambda: _evaluations(folder) >= 2, first)
        os.killpg(first.pid, signal.SIGINT)
        assert finish(first)[0] == 130 and group_gone(first.pid)
        argv.append("--resume")
    proc = start(*argv)
    if moment == "cluster start":  # the folder is made just before the cluster starts
        assert wait_until(lambda: folder.exists(), proc)
    else:
        done = max(_evaluations(folder), 0)
        assert wait_until(lambda: _evaluations(folder) >= done + 2, proc)
    os.killpg(proc.pid, signal.SIGINT)
    status, _, err = finish(proc)
    assert (status, err) == (130, INTERRUPTED)
    assert group_gone(proc.pid)


# ---------------------------------------------------------------- leftovers: /dev/shm, report, task --csv
def _dead_pid() -> int:
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_killed_maps_scratch_folder_is_removed_by_the_next_map(tmp_path):
    """SIGKILL a pinocchio-engine filtered map (its rows in /dev/shm); the next such map removes the folder."""
    import glob
    import tempfile

    from robosculpt.analysis.shared_arrays import remove_stale_scratch

    base = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else tempfile.gettempdir()
    before = set(glob.glob(os.path.join(base, "robosculpt-*")))
    argv = ["manipulability", "--engine", "pinocchio", "--thesis-filter", "--workers", "2", "--quiet"]
    proc = start(*argv, "--samples", "4000000", "-o", str(tmp_path / "big.npz"))
    assert wait_until(lambda: bool(set(glob.glob(os.path.join(base, f"robosculpt-{proc.pid}-*"))) - before), proc)
    os.kill(proc.pid, signal.SIGKILL)  # the map only: its pool and multiprocessing's resource tracker see it die
    proc.communicate()
    if not group_gone(proc.pid, 30):
        os.killpg(proc.pid, signal.SIGKILL)
    left = glob.glob(os.path.join(base, f"robosculpt-{proc.pid}-*"))
    assert left and all(os.path.getsize(os.path.join(d, "arrays")) > 10**8 for d in left)  # ~480 MB of rows
    live = tempfile.mkdtemp(prefix=f"robosculpt-{os.getpid()}-", dir=tmp_path)  # a live owner: kept
    dead = tempfile.mkdtemp(prefix=f"robosculpt-{_dead_pid()}-", dir=tmp_path)
    assert remove_stale_scratch(str(tmp_path)) == [dead] and os.path.isdir(live)
    status, _, err = finish(start(*argv, "--samples", "200000", "-o", str(tmp_path / "small.npz")))  # two chunks: shared
    assert status == 0, err
    assert not any(os.path.exists(d) for d in left)


def test_an_interrupted_report_leaves_no_folder(tmp_path):
    """Before: a report folder without index.html. Now: the staged folder is removed, no report folder appears."""
    task = tmp_path / "short.toml"
    task.write_text(SHORT_TASK)
    proc = start("report", str(task), "-o", str(tmp_path / "rep"), "--quiet")
    staged = lambda: [p for p in tmp_path.glob(".rep.*.tmp") if (p / "run.npz").exists()]  # noqa: E731
    assert wait_until(lambda: bool(staged()), proc)  # the IK is done, figures and scene under way
    os.killpg(proc.pid, signal.SIGINT)
    status, _, err = finish(proc)
    assert (status, err) == (130, INTERRUPTED)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]


def test_task_csv_is_written_with_its_npz_or_not_at_all(tmp_path):
    """An 8 MB file system: the 5 MB CSV fits, the npz does not. Before: the CSV stayed. Now: neither file."""
    from oracles.processes import small_tmpfs

    with small_tmpfs(tmp_path / "small") as folder:
        status, _, err = finish(start("task", "task1", "-o", str(folder / "t.npz"), "--csv", str(folder / "t.csv")))
        assert status == 2 and err.count("\n") == 1, err
        assert list(folder.iterdir()) == []
