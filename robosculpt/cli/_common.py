"""What every command shares: the parser class, exit codes, robot loading, progress bars, the IK runner."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from ..ik.integrators import SpecRun
    from ..model.robot import Robot
    from ..task.spec import TaskSpec

#: Exit codes (the README's table): done, bad input, a run that stopped early.
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_RUN_FAILED = 3
EXIT_INTERRUPTED = 130

Handler = Callable[[argparse.Namespace], int]
Progress = Callable[[int, int], None]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"robosculpt: error: {message} (see robosculpt --help)\n")
        raise SystemExit(EXIT_USAGE)


def add_urdf(p: argparse.ArgumentParser) -> None:
    """The ``--urdf PATH`` option of every command that takes a robot."""
    p.add_argument("--urdf", metavar="PATH", help="robot URDF (default: the committed urdf/robosculpt.urdf)")


def add_quiet(p: argparse.ArgumentParser) -> None:
    """The ``--quiet`` option of every command with a progress bar."""
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def load_robot(args: argparse.Namespace) -> Robot:
    """The robot of ``--urdf``, or the committed RoBoSculpt model."""
    from ..model.robot import Robot

    return Robot.from_urdf(args.urdf) if args.urdf else Robot.default()


def load_task_spec(source: str, rate: float | None = None) -> TaskSpec:
    """A task file or preset, optionally resampled at ``rate`` (Hz)."""
    from ..task.spec import TaskSpec

    spec = TaskSpec.load(source)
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


def run_spec_with_progress(args: argparse.Namespace, robot: Robot, spec: TaskSpec, **settings: Any) -> SpecRun:
    """:func:`robosculpt.ik.run_spec` with a progress bar on a terminal (see :func:`progress_bar`)."""
    from ..ik.integrators import run_spec

    bar, progress = progress_bar(args, spec.samples, f"IK {spec.name}")
    try:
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


def stopped(message: str) -> None:
    """The one-line stderr note of a run that stopped early."""
    sys.stderr.write(f"robosculpt: run stopped: {message}\n")


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt, so that ``finally`` blocks stop servers."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
