"""``robosculpt studio``: the live redesign studio in the browser (viser, 127.0.0.1 only)."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING

from ._common import EXIT_OK, Parser, SubParsers, flags, load_robot, sigterm_as_interrupt

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..studio.design import DesignState
    from ..task.arrays import AnyTaskSpec


def _robot_and_design(args: argparse.Namespace) -> tuple[Robot, DesignState | None]:
    """The DH table of ``--dh`` (default: the committed one) as an editable design, or the robot of
    ``--urdf`` / ``--robot`` (shown, not edited)."""
    from .._resources import default_table_path
    from ..model.dh import DHTable
    from ..studio.design import DesignState

    if args.urdf is not None or args.robot is not None:
        return load_robot(args), None
    state = DesignState(DHTable.load(args.dh if args.dh is not None else default_table_path()))
    robot = state.robot
    if args.tool_frame is not None:
        from ..model.robot import Robot

        robot = Robot.from_urdf_string(str(robot.urdf_text), args.tool_frame, str(robot.source))
    return robot, state


class _Tasks(Mapping[str, "AnyTaskSpec"]):
    """The task given first, then the presets, each read when first asked for: the task given is read (and
    checked) at start; a preset (the patient's segmentations take seconds) only when the page selects it."""

    def __init__(self, source: str) -> None:
        from .._resources import preset_names
        from ..task.files import load_spec

        self._load = load_spec
        self._names = [source, *(n for n in preset_names() if n != source)]
        self._loaded: dict[str, AnyTaskSpec] = {source: load_spec(source)}

    def __getitem__(self, name: str) -> AnyTaskSpec:
        if name not in self._loaded:
            if name not in self._names:
                raise KeyError(name)
            self._loaded[name] = self._load(name)
        return self._loaded[name]

    def __contains__(self, name: object) -> bool:  # Mapping's would read the task
        return name in self._names

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


@contextlib.contextmanager
def _log_on_stderr(log: logging.Logger) -> Iterator[None]:
    """The studio's log on stderr, one ``robosculpt: studio: ...`` line a record, while it serves."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("robosculpt: studio: %(message)s"))
    log.addHandler(handler)
    log.propagate = False
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.propagate = True


@flags(port="--port", seconds="--seconds")
def cmd_studio(args: argparse.Namespace) -> int:
    """Serve the studio on 127.0.0.1 until Ctrl-C, SIGTERM, ``--seconds`` or the parent's death."""
    from .._validate import MAX_TOML_BYTES, finite_number, regular_file
    from ..io import check_output_file
    from ..studio.app import Studio
    from ..studio.server import LOG, StudioServer, die_with_parent

    if args.seconds is not None:
        finite_number(args.seconds, "--seconds", positive=True)
    finite_number(args.rate, "--rate", positive=True)
    if args.dh is not None:
        regular_file(args.dh, "--dh", MAX_TOML_BYTES, "DH table")
    check_output_file(f"{args.save_as}.toml", "--save-as")
    robot, design = _robot_and_design(args)
    tasks = _Tasks(args.source)
    from ..studio.run import RunRequest

    RunRequest(tasks[args.source], args.rate, args.formulation).settings()  # refuse a bad formulation before serving
    tasks[args.source].with_rate(args.rate)
    with sigterm_as_interrupt(), _log_on_stderr(LOG):
        die_with_parent()
        server = StudioServer(args.port)
        try:
            server.start()
            studio = Studio(server.server, robot, tasks, design, args.save_as, args.rate, args.formulation)
            print(f"serving {server.url} (studio pid {server.pid}, 127.0.0.1 only); Ctrl-C to stop", flush=True)
            try:
                server.wait(args.seconds)
            finally:
                studio.close()
        except KeyboardInterrupt:
            pass
        finally:
            server.stop()
    print("studio stopped", flush=True)
    return EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``studio``."""
    p = sub.add_parser(
        "studio",
        help="live redesign studio in the browser: edit the DH table, move the patient, rerun the task",
        description="Serve a page on 127.0.0.1 (viser) with the arm, the cavity and the head: a design panel "
        "(the DH rows and the base pose, checked as `dh edit` checks them, with undo, redo, Save DH table and "
        "Save URDF), a placement gizmo, joint sliders, and a run panel (Run in the background with a progress "
        "bar and Cancel, a time scrubber, Play, the plots, Save run). It stops on Ctrl-C, SIGTERM, --seconds "
        "or when its parent process dies. The URL it prints carries a secret token (?token=...): open that URL; "
        "a request without it, from another web page (Origin) or under another host name (Host) is refused. "
        "Names typed in the page are saved in the folder of --save-as (an absolute path typed there is saved "
        "where it says). From another machine, forward the same port (ssh -L PORT:127.0.0.1:PORT).",
    )
    p.add_argument("source", nargs="?", default="task1", metavar="FILE_OR_PRESET", help="task file or preset (default task1)")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--dh", metavar="TABLE", help="DH table TOML to edit (default: urdf/robosculpt_dh.toml)")
    which.add_argument("--urdf", metavar="PATH", help="a URDF to show and run (no design panel)")
    which.add_argument("--robot", metavar="NAME", help="a model of example-robot-data (no design panel)")
    p.add_argument("--tool-frame", metavar="NAME", help="end-effector frame (default: 'tool' when the URDF has one)")
    p.add_argument("--port", type=int, default=8080, help="first port tried (default 8080; the next free one is used)")
    p.add_argument("--seconds", type=float, help="stop serving after this many seconds (default: Ctrl-C)")
    p.add_argument(
        "--save-as",
        default="studio",
        metavar="STEM",
        help="file stem of the saved STEM.toml, STEM.urdf, STEM_run.npz (default: studio, in the current folder); "
        "its folder is where the page's saves go",
    )
    p.add_argument("--rate", type=float, default=100.0, help="the run panel's rate at start (Hz, default 100)")
    p.add_argument(
        "--formulation", default="augmented", choices=("augmented", "constrained"), help="the run panel's formulation at start"
    )
    p.set_defaults(func=cmd_studio)
