"""The ``robosculpt`` command line: one :func:`main` over an explicit list of command groups.

Every command that takes a robot takes ``--urdf PATH`` (default: the committed
``urdf/robosculpt.urdf``). A user's mistake prints one line,
``robosculpt: error: ...``, on stderr and exits with status 2; a run that
stops early (singular, joint limit, divergence) writes what it computed,
prints the reason and exits with status 3. Only this subpackage prints or exits.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from .. import _signals
from ..errors import RobosculptError
from . import analysis, export, ik, model, optimize, simulate, studio, task, view
from ._common import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    EXIT_USAGE,
    Parser,
    Stops,
    SubParsers,
    check_outputs,
    sigterm_as_interrupt,
)

__all__ = ["main", "run", "build_parser", "COMMAND_GROUPS", "EXIT_USAGE", "EXIT_RUN_FAILED"]

#: The command groups, in the order ``robosculpt --help`` lists them.
COMMAND_GROUPS: tuple[Callable[[SubParsers[Parser]], None], ...] = (
    model.add_commands,  # model, dh2urdf, dh edit, urdf edit
    task.add_commands,  # task
    ik.add_commands,  # ik
    analysis.add_commands,  # manipulability, placement, collisions
    simulate.add_commands,  # simulate
    export.add_commands,  # export
    optimize.add_commands,  # optimize
    view.add_commands,  # plot, view, report
    studio.add_commands,  # studio
)


def build_parser() -> Parser:
    """The argument parser of every command."""
    from .._version import __version__

    parser = Parser(
        prog="robosculpt",
        description="Kinematics of RoBoSculpt: DH table -> URDF -> Pinocchio, task specification, "
        "closed-loop IK with the augmented Jacobian, manipulability, collisions and visualisation.",
        epilog="Task files, DH tables, result files and exit codes: `robosculpt formats` (docs/FORMATS.md).",
    )
    parser.add_argument("--version", action="version", version="robosculpt " + __version__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for add_commands in COMMAND_GROUPS:
        add_commands(sub)
    p = sub.add_parser("formats", help="the file formats: task files, DH tables, result files, exit codes")
    p.set_defaults(func=cmd_formats)
    for command in sub.choices.values():
        command.epilog = command.epilog or parser.epilog
    return parser


def cmd_formats(args: argparse.Namespace) -> int:
    """Print the file-format reference (docs/FORMATS.md)."""
    from .._resources import formats_path
    from .._validate import read_text

    print(read_text(formats_path(), "formats", 1 << 20, "format reference"), end="")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit status (0 done, 2 bad input, 3 run stopped early, 4 safety margin violated,
    70 internal error, 130 interrupted: SIGINT, SIGTERM, SIGHUP or SIGQUIT).

    Whatever happens, at most one line goes to stderr for the outcome: an error or ``robosculpt: interrupted``.
    """
    if not _signals.noting():  # called in-process (not by run()): an earlier command's signals are not this one's
        _signals.forget_since(0)
    parser = build_parser()
    args = parser.parse_args(argv)
    if _signals.received_since(0) is not None:  # noted since the process started (run()): stop before any work
        _say("robosculpt: interrupted\n")
        return EXIT_INTERRUPTED
    if not getattr(args, "func", None):  # no command: the help on stdout, the mistake in one line on stderr
        parser.print_help()
        return _error("no command (see robosculpt --help)")
    with sigterm_as_interrupt() as stops:
        status, line = _outcome(args, stops)
    if stops.signum is not None:  # even a KeyboardInterrupt that a library swallowed (trimesh's except BaseException)
        status, line = EXIT_INTERRUPTED, "robosculpt: interrupted\n"
    _say(line)
    return status


def _outcome(args: argparse.Namespace, stops: Stops) -> tuple[int, str]:
    """(status, the stderr line or "") of the command; its stop signals are only noted once it has returned."""
    try:
        try:
            check_outputs(args)
            status: int = args.func(args)
            return status, ""
        finally:
            stops.hold()
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED, "robosculpt: interrupted\n"
    except RobosculptError as exc:
        return EXIT_USAGE, _error_line(str(exc))
    except OSError as exc:  # a file the user named cannot be read or written
        where = f"{exc.filename}: " if exc.filename else ""
        return EXIT_USAGE, _error_line(f"{where}{exc.strerror or exc}")
    except Exception as exc:  # a bug: still one line, never a traceback (set ROBOSCULPT_DEBUG=1 to see it)
        if os.environ.get("ROBOSCULPT_DEBUG"):
            raise
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return EXIT_INTERNAL, f"robosculpt: internal error (please report it): {type(exc).__name__}: {first}\n"


def run() -> NoReturn:
    """The console script and ``python -m robosculpt``: :func:`main`, then exit with its status.

    From start to exit the stop signals are noted, never raised outside the command (no traceback
    from the imports, the exit or a second Ctrl-C); one that arrives after the command returned
    still makes the status 130, with its one line. The objects alive at exit are frozen first
    (:func:`gc.freeze`), so that the interpreter's last collections do not walk them all (numba's
    alone cost 0.2-0.3 s here); files, servers and pools have been closed by then, and exit handlers still run.
    """
    import gc

    _signals.note_from_now()  # again: the console script enters here, python -m robosculpt in robosculpt.__main__
    status = main()
    gc.freeze()
    if status != EXIT_INTERRUPTED and _signals.received_since(0) is not None:  # after the command returned
        _say("robosculpt: interrupted\n")
        status = EXIT_INTERRUPTED
    raise SystemExit(status)


def _say(line: str) -> None:
    """Write the outcome's line on stderr; a closed terminal (SIGHUP) cannot turn it into a traceback."""
    if line:
        with contextlib.suppress(OSError, ValueError):
            sys.stderr.write(line)
            sys.stderr.flush()


def _error_line(message: str) -> str:
    return "robosculpt: error: " + " ".join(message.split()) + "\n"


def _error(message: str) -> int:
    _say(_error_line(message))
    return EXIT_USAGE


if __name__ == "__main__":
    run()
