"""The ``robosculpt`` command line: one :func:`main` over an explicit list of command groups.

Every command that takes a robot takes ``--urdf PATH`` (default: the committed
``urdf/robosculpt.urdf``). A user's mistake prints one line,
``robosculpt: error: ...``, on stderr and exits with status 2; a run that
stops early (singular, joint limit, divergence) writes what it computed,
prints the reason and exits with status 3. Only this subpackage prints or exits.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import RobosculptError
from . import analysis, ik, model, task, view
from ._common import EXIT_INTERRUPTED, EXIT_RUN_FAILED, EXIT_USAGE, Parser

__all__ = ["main", "build_parser", "COMMAND_GROUPS", "EXIT_USAGE", "EXIT_RUN_FAILED"]

#: The command groups, in the order ``robosculpt --help`` lists them.
COMMAND_GROUPS: tuple[Callable[[Any], None], ...] = (
    model.add_commands,  # model, dh2urdf, urdf edit
    task.add_commands,  # task
    ik.add_commands,  # ik
    analysis.add_commands,  # manipulability, placement, collisions
    view.add_commands,  # plot, view, report
)


def build_parser() -> Parser:
    """The argument parser of every command."""
    from .. import __version__

    parser = Parser(
        prog="robosculpt",
        description="Kinematics of RoBoSculpt: DH table -> URDF -> Pinocchio, task specification, "
        "closed-loop IK with the augmented Jacobian, manipulability, collisions and visualisation.",
    )
    parser.add_argument("--version", action="version", version="robosculpt " + __version__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for add_commands in COMMAND_GROUPS:
        add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit status (0 done, 2 bad input, 3 run stopped early, 4 safety margin violated,
    130 interrupted)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        status: int = args.func(args)
        return status
    except RobosculptError as exc:
        sys.stderr.write(f"robosculpt: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("robosculpt: interrupted\n")
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    raise SystemExit(main())
