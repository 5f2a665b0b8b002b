"""What every command shares: the parser class, exit codes, robot loading, progress bars, the IK runner."""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NoReturn

from .. import _signals
from ..errors import RobosculptError

#: The constrained formulation's options: the library names the argument, the CLI the flag.
CONSTRAINED_FLAGS = {"rows": "--rows", "clearance": "--clearance", "lock": "--lock"}

#: What ``build_parser`` hands each command group: the subcommands' registry.
SubParsers = argparse._SubParsersAction  # the standard library's own name (typeshed types it so)

if TYPE_CHECKING:
    from types import FrameType

    from ..ik.integrators import SpecRun
    from ..model.robot import Robot
    from ..task.arrays import AnyTaskSpec


#: Exit codes (the README's table): done, bad input, a run that stopped early, a safety margin violated.
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_RUN_FAILED = 3
EXIT_SAFETY = 4
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130

Handler = Callable[[argparse.Namespace], int]
Progress = Callable[[int, int], None]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), reading ``-1e-3`` as a number, not an option."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")  # Python 3.13's: before it, only -0.001 was a number

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"robosculpt: error: {message} (see robosculpt --help)\n")
        raise SystemExit(EXIT_USAGE)


def add_urdf(p: argparse.ArgumentParser, *, reads_result: bool = False) -> None:
    """The robot options of every command that takes a robot: ``--urdf | --robot``, ``--tool-frame``.

    A command that reads a result file (``reads_result``) judges it with the robot named here (default:
    the committed RoBoSculpt) and refuses a file that records another one, unless ``--override-robot``.
    """
    which = p.add_mutually_exclusive_group()
    default = "the committed urdf/robosculpt.urdf"
    which.add_argument("--urdf", metavar="PATH", help=f"robot URDF (default: {default})")
    which.add_argument("--robot", metavar="NAME", help="a model of example-robot-data instead: ur5, panda, ur10, ...")
    p.add_argument(
        "--tool-frame", metavar="NAME", help="end-effector frame (default: 'tool' when the URDF has one, else its last frame)"
    )
    if reads_result:
        p.add_argument(
            "--override-robot",
            action="store_true",
            help="judge the file with --urdf/--robot (default RoBoSculpt) although it records another robot or "
            "patient (the output says so)",
        )


def add_quiet(p: argparse.ArgumentParser) -> None:
    """The ``--quiet`` option of every command with a progress bar."""
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def load_robot(args: argparse.Namespace) -> Robot:
    """The robot of ``--urdf`` or ``--robot`` (with ``--tool-frame``), or the committed RoBoSculpt model."""
    from .._resources import default_urdf_path
    from ..model.robot import Robot

    tool = getattr(args, "tool_frame", None)
    if getattr(args, "robot", None) is not None:  # "" too: a name, not an unset option
        return Robot.from_example_robot_data(args.robot, tool)
    urdf = getattr(args, "urdf", None)
    return Robot.from_urdf(default_urdf_path() if urdf is None else urdf, tool)


def robot_for_result(args: argparse.Namespace, data: Mapping[str, Any], source: str) -> Robot:
    """The robot to judge a result file with (:func:`_named_robot`), and it fits the file's q when it has one.

    Raises:
        InvalidInput: as :func:`_named_robot`, or the file's q has another number of joints than the robot.
    """
    from .. import schema
    from ..errors import InvalidInput

    robot = _named_robot(args, data, source)
    if schema.Q in data and data[schema.Q].shape[1] != robot.nq:
        joints = data[schema.Q].shape[1]
        raise InvalidInput(
            "the run's q does not fit the robot", field=f"{source}: q", value=joints, expected=f"{robot.nq} joints"
        )
    return robot


def _named_robot(args: argparse.Namespace, data: Mapping[str, Any], source: str) -> Robot:
    """The robot to judge a result file with: the one the user names (``--urdf``/``--robot``, default the
    committed RoBoSculpt), never the one the file records.

    The file's record is compared with it (URDF text by sha256, then the tool frame): a hash proves that
    the record is intact, not that it is the robot the user means, so a record that differs is refused
    unless ``--override-robot`` (then the named robot is used, and the output says so).

    Raises:
        InvalidInput: the recorded robot (or tool frame) differs from the named one, naming the field and both.
    """
    from .. import schema
    from ..errors import InvalidInput
    from ..model.provenance import RobotRecord

    record = RobotRecord.from_arrays(data, source)
    robot = load_robot(args)
    if record is None:
        sys.stderr.write(f"robosculpt: note: {source} records no robot; judged with {robot.source}\n")
        return robot
    if (robot.sha256, robot.tool_frame) == (record.sha256, record.tool_frame):
        return robot
    if robot.sha256 != record.sha256:
        field, value, expected = schema.ROBOT_SHA256, record.sha256[:12], robot.sha256[:12]
    else:
        field, value, expected = schema.ROBOT_TOOL_FRAME, record.tool_frame, robot.tool_frame
    if not getattr(args, "override_robot", False):
        raise InvalidInput(
            f"the file was computed with another robot than the one it is judged with ({robot.source}, "
            "from --urdf/--robot, default the committed RoBoSculpt): name its robot, or add --override-robot "
            "to judge it with this one",
            field=f"{source}: {field}",
            value=value,
            expected=expected,
        )
    print(
        f"robot overridden: judged with {robot.source} (sha256 {robot.sha256[:12]}, tool frame {robot.tool_frame}), "
        f"not the recorded {record.source} (sha256 {record.sha256[:12]}, tool frame {record.tool_frame})"
    )
    return robot


def add_formulation(p: argparse.ArgumentParser) -> None:
    """The IK formulation's options (``ik``, ``view`` and ``report`` of a task)."""
    p.add_argument(
        "--formulation", help="augmented (the thesis's J_aug, default) or constrained (a QP a step: limits, collisions)"
    )
    p.add_argument("--rows", help="constrained: task rows full (the pose), axis (the burr's spin free) or position")
    p.add_argument("--clearance", help="constrained: clearance row equality (4.20), inequality (outside s_cl) or off")
    p.add_argument("--lock", nargs="+", metavar="JOINT[=VALUE]", help="constrained: joints held at q0 or at a value")


def formulation_settings(args: argparse.Namespace, spec: AnyTaskSpec) -> dict[str, Any]:
    """``formulation`` and ``constrained`` keywords of :func:`robosculpt.ik.run_spec` from the options and ``[ik]``."""
    from ..errors import InvalidInput

    formulation = getattr(args, "formulation", None)
    rows, clearance, lock = (getattr(args, k, None) for k in ("rows", "clearance", "lock"))
    if (formulation or spec.ik.get("formulation")) == "constrained":
        from ..ik.qp import ConstrainedSettings

        with flags(**CONSTRAINED_FLAGS):
            constrained = ConstrainedSettings.from_table(spec.ik, rows=rows, clearance=clearance, lock=lock)
        return {"formulation": formulation, "constrained": constrained}
    if rows is not None or clearance is not None or lock is not None:
        raise InvalidInput("--rows, --clearance and --lock need --formulation constrained", field="--formulation")
    return {"formulation": formulation}


def load_task_spec(source: str, rate: float | None = None) -> AnyTaskSpec:
    """A task file or preset, optionally resampled at ``rate`` (Hz); its ``[ik]`` table checked before any work; a mesh
    task with ``[tool] max_engagement`` timed by the adaptive feed (:func:`robosculpt.analysis.feed.adapt_feed`)."""
    from ..ik.table import read_ik
    from ..task.files import load_spec
    from ..task.mesh.spec import MeshTaskSpec

    spec = load_spec(source)
    read_ik(spec.ik)
    if isinstance(spec, MeshTaskSpec) and spec.tool.max_engagement is not None:
        from ..analysis.feed import adapt_feed

        spec = adapt_feed(spec)
    return spec if rate is None else spec.with_rate(rate)


def progress_bar(args: argparse.Namespace, total: int, desc: str) -> tuple[Any, Progress | None]:
    """(bar, callback): a tqdm bar on a terminal and its ``callback(done, total)``; (None, None) when
    stderr is not a terminal or with --quiet."""
    if getattr(args, "quiet", False) or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", leave=False, mininterval=0.2)

    def callback(done: int, _total: int) -> None:
        bar.n = done
        bar.refresh()

    return bar, callback


def run_spec_with_progress(args: argparse.Namespace, robot: Robot, spec: AnyTaskSpec, **settings: Any) -> SpecRun:
    """:func:`robosculpt.ik.run_spec` with a progress bar on a terminal (see :func:`progress_bar`)."""
    from ..ik.integrators import run_spec

    bar, progress = progress_bar(args, spec.samples, f"IK {spec.name}")
    try:
        with flags(**CONSTRAINED_FLAGS):  # a locked joint the robot lacks is found when the run starts
            return run_spec(robot, spec, progress=progress, **settings)
    finally:
        if bar is not None:
            bar.close()


def vector(a: Any) -> str:
    """:func:`robosculpt.view.format_vector`, imported when used (the CLI starts without numpy)."""
    from ..view.text import format_vector

    return format_vector(a)


def print_table(rows: list[tuple[str, str]]) -> None:
    """Print (label, value) rows as the CLI's two-column table."""
    from ..view.text import table

    print(table(rows))


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output path of the command before it starts its work (``output_kind`` set per command)."""
    from ..io import check_output_dir, check_output_file

    kind = getattr(args, "output_kind", None)
    if getattr(args, "output", None):
        if kind == "dir":
            check_output_dir(args.output, "--output")
        elif kind == "file":
            check_output_file(args.output, "--output")
    for option in ("html", "screenshot", "csv"):
        value = getattr(args, option, None)
        if isinstance(value, str) and value:  # report's --screenshot is a switch (its PNG goes into the folder)
            check_output_file(value, f"--{option}")


def stopped(message: str) -> None:
    """The one-line stderr note of a run that stopped early."""
    sys.stderr.write(f"robosculpt: run stopped: {message}\n")


class Stops:
    """What :func:`sigterm_as_interrupt` gives its block: the stop signal that arrived (if any), and :meth:`hold`."""

    def __init__(self, mark: int) -> None:
        self.mark = mark
        self.raising = True

    @property
    def signum(self) -> int | None:
        """The first stop signal that arrived in the block (even one whose KeyboardInterrupt a library swallowed), or None."""
        return _signals.received_since(self.mark)

    def hold(self) -> None:
        """From now on the block's stop signals are only noted, not raised (its last words are written whole)."""
        self.raising = False


_depth = [0]


@contextmanager
def flags(**names: str) -> Iterator[None]:
    """A library error naming an argument (``field="resume"``) re-raised naming its option (``--resume``).

    The library names its arguments, the CLI its options: ``names`` maps an argument to its option; the
    error's field is replaced, and every backquoted argument (```resume```) of its message and expected.
    """

    try:
        yield
    except RobosculptError as exc:

        def said(text: str | None) -> str | None:
            if text is None:
                return None
            for name, option in names.items():
                text = text.replace(f"`{name}`", option)
            return text

        field = names.get(exc.field, exc.field) if exc.field is not None else None
        if field == exc.field and said(exc.message) == exc.message and said(exc.expected) == exc.expected:
            raise
        raise exc.named(field, message=said(exc.message), expected=said(exc.expected)) from None


@contextmanager
def sigterm_as_interrupt() -> Iterator[Stops]:
    """SIGINT, SIGTERM, SIGHUP and SIGQUIT raise KeyboardInterrupt, so that ``finally`` blocks remove temporaries
    and stop servers; each is also noted (:mod:`robosculpt._signals`), so that a KeyboardInterrupt a library
    swallows still ends the command with status 130 and no result file.

    A signal the process was started ignoring (``nohup``, a background job of a non-interactive shell) stays
    ignored. Nested (a server that stops on Ctrl-C by design), the inner block consumes the signals it received.
    Outside the main thread, nothing is installed.
    """
    stops = Stops(_signals.count())

    def handler(signum: int, frame: FrameType | None) -> None:
        _signals.note(signum)
        if stops.raising and not _signals.deferring():
            raise KeyboardInterrupt

    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _signals.STOP_SIGNALS:
            current = signal.getsignal(sig)
            if current != signal.SIG_IGN:
                previous[sig] = signal.signal(sig, handler)
    hook = sys.unraisablehook

    def unraisable(
        info: sys.UnraisableHookArgs,
    ) -> None:  # "Exception ignored in ...": the signal is noted, its traceback not printed
        if not issubclass(info.exc_type, KeyboardInterrupt):
            hook(info)

    sys.unraisablehook = unraisable
    _depth[0] += 1
    try:
        yield stops
    finally:
        _depth[0] -= 1
        sys.unraisablehook = hook
        for signum, old in previous.items():
            signal.signal(signum, signal.SIG_DFL if old is None else old)
        if _depth[0]:
            _signals.forget_since(stops.mark)
