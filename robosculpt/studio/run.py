"""The studio's runs: a task rerun in a background thread, with progress, cancel and the saved RUN.npz.

A run is :func:`robosculpt.ik.run_spec` (task sampling, initial configuration of section 5.3,
the thesis's IK of chapter 5 or the constrained formulation) followed by the collision
distances of :func:`robosculpt.analysis.collision_report`, exactly as ``robosculpt ik
--check-collisions`` computes them, so the saved file is the one ``ik`` writes: every other
command (``view RUN.npz``, ``plot``, ``collisions``) opens it, and it records the robot
(URDF, sha256, tool frame, version) and the patient.

Cancel: the IK loops call ``progress(k, n)`` every 1000 steps; the worker's callback raises
:class:`Cancelled` there once :meth:`RunWorker.cancel` was called, and between the stages.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from ..analysis.collisions import CollisionReport, collision_report
from ..errors import RobosculptError
from ..ik import ConstrainedSettings
from ..ik.integrators import SpecRun, run_spec
from ..io import check_output_file
from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec

__all__ = ["RunRequest", "StudioRun", "RunWorker", "Cancelled", "FORMULATIONS"]

#: The formulations the run panel offers (``--formulation`` of ``ik``).
FORMULATIONS = ("augmented", "constrained")

#: ``on_progress(fraction, stage)``: fraction in [0, 1] and the stage's name.
ProgressHook = Callable[[float, str], None]


class Cancelled(Exception):
    """The run was cancelled from the panel."""


@dataclass(frozen=True)
class RunRequest:
    """What to run: the task (its cavity placed), the rate (Hz) and the formulation.

    Attributes:
        spec: The task, with the cavity where the placement gizmo put it.
        rate: Sampling rate (Hz) of the run (:meth:`TaskSpec.with_rate`).
        formulation: ``augmented`` (the thesis's J_aug, (5.32)-(5.39)) or ``constrained``.
        collisions: Compute the distances along the run (every 8th sample).
    """

    spec: AnyTaskSpec
    rate: float
    formulation: str = "augmented"
    collisions: bool = True

    def settings(self) -> dict[str, Any]:
        """Keywords of :func:`run_spec` (the constrained settings from the task's ``[ik]`` table)."""
        if self.formulation == "constrained":
            return {"formulation": "constrained", "constrained": ConstrainedSettings.from_table(self.spec.ik)}
        return {"formulation": self.formulation}


@dataclass(frozen=True)
class StudioRun:
    """A finished run: the IK run, its collision distances and the wall time (s).

    Attributes:
        run: Initial configuration and :class:`~robosculpt.ik.IKResult`.
        collisions: Distances along the run, or None.
        seconds: Wall time from start to finish (s).
        request: What was run.
    """

    run: SpecRun
    collisions: CollisionReport | None
    seconds: float
    request: RunRequest

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of ``robosculpt ik --check-collisions -o RUN.npz`` (with provenance)."""
        arrays = self.run.result.arrays()
        arrays[schema.Q0] = self.run.initial.q
        if self.collisions is not None:
            arrays.update(self.collisions.arrays())
        return arrays

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the run as a RUN.npz, atomically."""
        out = check_output_file(path, "save as")
        schema.save(out, self.arrays())
        return out


def execute(robot: Robot, request: RunRequest, cancel: threading.Event, hook: ProgressHook | None = None) -> StudioRun:
    """Run ``request`` with ``robot`` (in the calling thread); raise :class:`Cancelled` once ``cancel`` is set.

    Raises:
        Cancelled: ``cancel`` was set.
        RobosculptError: bad settings or an infeasible task (a run that stops early is returned).
    """
    say = hook or (lambda fraction, stage: None)
    start = time.perf_counter()
    spec = request.spec.with_rate(request.rate)

    def progress(done: int, total: int) -> None:
        if cancel.is_set():
            raise Cancelled
        say(0.05 + 0.85 * done / max(total, 1), "IK")

    say(0.0, "task and initial configuration")
    run = run_spec(robot, spec, progress=progress, **request.settings())
    if cancel.is_set():
        raise Cancelled
    report = None
    if request.collisions:
        say(0.9, "collisions")
        report = collision_report(robot, run.result)
    say(1.0, "done")
    return StudioRun(run, report, time.perf_counter() - start, request)


class RunWorker:
    """One background run at a time, in a daemon thread (it dies with the studio's process).

    Args:
        on_progress: Called from the worker thread with (fraction, stage).
        on_done: Called from the worker thread with the finished :class:`StudioRun`.
        on_error: Called with a one-line message when the run failed or was cancelled.
    """

    def __init__(
        self,
        on_progress: ProgressHook,
        on_done: Callable[[StudioRun], None],
        on_error: Callable[[str, bool], None],
    ) -> None:
        self._on_progress, self._on_done, self._on_error = on_progress, on_done, on_error
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._thread is not None and self._thread.is_alive()

    def start(self, robot: Robot, request: RunRequest) -> bool:
        """Start a run (the robot copied from its URDF: the worker shares no Pinocchio data); False when busy."""
        with self._lock:
            if self._thread is not None and self._thread.is_alive():
                return False
            own = Robot.from_urdf_string(str(robot.urdf_text), robot.tool_frame, str(robot.source), robot.package_dirs)
            self._cancel = threading.Event()
            self._thread = threading.Thread(target=self._work, args=(own, request, self._cancel), daemon=True)
            self._thread.start()
            return True

    def cancel(self) -> None:
        """Ask the running run to stop (at its next progress call)."""
        self._cancel.set()

    def join(self, timeout: float | None = None) -> None:
        """Wait for the running run (tests, shutdown)."""
        thread = self._thread
        if thread is not None:
            thread.join(timeout)

    def _work(self, robot: Robot, request: RunRequest, cancel: threading.Event) -> None:
        try:
            done = execute(robot, request, cancel, self._on_progress)
        except Cancelled:
            self._on_error("run cancelled", True)
            return
        except RobosculptError as exc:
            self._on_error("robosculpt: error: " + " ".join(str(exc).split()), False)
            return
        except Exception as exc:  # a bug: reported in the panel, never a traceback in the terminal
            self._on_error(f"robosculpt: internal error (please report it): {type(exc).__name__}: {exc}", False)
            return
        self._on_done(done)
