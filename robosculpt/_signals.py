"""The record of the signals that stop a command: SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal closed), SIGQUIT (Ctrl-\\).

The CLI's handler (:func:`robosculpt.cli.sigterm_as_interrupt`) notes each such signal here before it
raises :class:`KeyboardInterrupt`, so that a library that swallows the KeyboardInterrupt (trimesh
wraps many imports and calls in ``except BaseException``) can neither let a result be committed
(:func:`robosculpt.io.atomic_writer` calls :func:`check` before its rename) nor let the command exit 0.
Nothing here installs a handler: without the CLI, nothing is ever noted and :func:`check` never raises.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from typing import Any

__all__ = [
    "STOP_SIGNALS",
    "note",
    "note_from_now",
    "received_since",
    "check",
    "forget_since",
    "count",
    "deferred",
    "deferring",
    "noting",
]

#: The signals that stop a command as Ctrl-C does (its ``finally`` blocks clean up; exit status 130).
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)

_received: list[int] = []


def note(signum: int) -> None:
    """Record that the stop signal ``signum`` arrived (called from a signal handler)."""
    _received.append(signum)


def count() -> int:
    """How many stop signals were noted so far (a mark for :func:`forget_since`)."""
    return len(_received)


def received_since(mark: int = 0) -> int | None:
    """The first stop signal noted after ``mark`` (see :func:`count`), or None."""
    return _received[mark] if len(_received) > mark else None


def _note_only(signum: int, frame: Any) -> None:
    note(signum)


def note_from_now() -> None:
    """Only note the stop signals from now on (the process's start and its exit: nothing there may print a traceback).

    A signal the process was started ignoring stays ignored. Call it from the main thread.
    """
    if not _at_exit:
        import atexit

        atexit.register(_ignore_from_now)  # the first registered runs last: after every other exit handler
        _at_exit.append(True)
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) != signal.SIG_IGN:
            signal.signal(sig, _note_only)


_at_exit: list[bool] = []


def noting() -> bool:
    """True once :func:`note_from_now` ran: this process is the command line, noting from its start."""
    return bool(_at_exit)


def _ignore_from_now() -> None:
    """The interpreter's last steps: it would restore the default handlers (a signal then kills the process)."""
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is _note_only:
            signal.signal(sig, signal.SIG_IGN)
    _forget_unhandled_interrupt()


def _forget_unhandled_interrupt() -> None:
    """CPython 3.11 remembers a KeyboardInterrupt raised in code that C ran through ``PyRun_String`` (an extension's
    binding code) even once it was caught, and then ends the process by SIGINT (status -2, not the command's 130):
    the command has handled it, so the flag is cleared (a later CPython keeps it elsewhere: nothing to do)."""
    import ctypes

    try:
        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
    except (ValueError, AttributeError):
        pass


def forget_since(mark: int) -> None:
    """Forget the signals noted after ``mark``: a block that ends on a signal by design (a server) consumed them."""
    del _received[mark:]


def check() -> None:
    """Raise KeyboardInterrupt if a stop signal was noted (even one whose KeyboardInterrupt a library swallowed)."""
    if _received:
        raise KeyboardInterrupt


_deferring = [0]


def deferring() -> bool:
    """True inside :func:`deferred`: the CLI's handler then notes a stop signal without raising."""
    return _deferring[0] > 0


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A block that a stop signal must not cut in two (the renames that put a set of files in place).

    A stop signal that arrives inside is noted and raised as KeyboardInterrupt once the block is done.
    """
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1
    check()
