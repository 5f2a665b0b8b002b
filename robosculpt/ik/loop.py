"""One IK loop over steppers: :class:`Stepper`, :class:`Buffers` and :func:`integrate` with the one stopping rule.

A stepper advances the run by one sample: at sample k it reads ``Q[k]`` of its :class:`Buffers`, writes
row k of the rates, errors, Jacobians (and its own extra arrays) and ``Q[k+1]``, and returns a
:class:`~robosculpt.ik.settings.Status` code. The steppers:

* :class:`~robosculpt.ik.steppers.EulerStepper`: the thesis's forward Euler (5.39), the numba kernel;
* :class:`~robosculpt.ik.steppers.RK4Stepper`: classical Runge-Kutta 4 on (5.38) with the exact rates;
* :class:`~robosculpt.ik.qp.stepper.QPStepper`: the constrained formulation's QP step over the path time.

:meth:`Stepper.run` takes many steps a call: the QP stepper's in compiled code, the others one
:meth:`~Stepper.step` at a time (:func:`step_each`). :func:`integrate` is the one loop: it runs the
stepper in runs of :data:`PROGRESS_EVERY` steps until the stepper says its path ended, and when a step
fails it cuts the run by the one rule of :func:`~robosculpt.ik.failure.stopping_point` (which sample
was bad, how many are kept) and lets the stepper word the failure. :class:`~robosculpt.ik.OnlineIK`
drives the same steppers one sample at a time on a two-row buffer.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..model.provenance import RobotRecord
from ..model.robot import Robot
from ..task.arrays import Task
from . import _layout as L
from .failure import Failure, stopping_point
from .result import IKResult, build_result
from .settings import Gains, Status

__all__ = ["Buffers", "Stepper", "integrate", "step_each", "Progress"]

#: Steps between two calls of a run's ``progress`` (and a compiled stepper's returns to Python).
PROGRESS_EVERY = 1000

Progress = Callable[[int, int], None]


@dataclass
class Buffers:
    """The trajectory a stepper writes, one row per step (``cap`` rows).

    Attributes:
        Q: joint values (rad, m), (cap, nq); QD: joint rates, (cap, nq).
        E: task errors e_p (m), e_o (rad), e_q (m), (cap, 7).
        SIG: sigma_min(J_aug) or its lower bound where the stepper computes it, (cap,).
        J: the tool's geometric Jacobians, (cap, 6, nq).
        dls: samples where damped least squares was used, (cap,).
        t: the rows' times (s), or None for the task's sample times.
        extras: the stepper's own arrays, one row per step (written to the run file as they are).
    """

    Q: np.ndarray
    QD: np.ndarray
    E: np.ndarray
    SIG: np.ndarray
    J: np.ndarray
    dls: np.ndarray
    t: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def allocate(cls, cap: int, nq: int, *, t: np.ndarray | None = None, extras: dict[str, np.ndarray] | None = None) -> Buffers:
        """Zeroed buffers of ``cap`` rows for a robot of ``nq`` joints."""
        return cls(
            np.zeros((cap, nq)),
            np.zeros((cap, nq)),
            np.zeros((cap, 7)),
            np.zeros(cap),
            np.zeros((cap, 6, nq)),
            np.zeros(cap, dtype=bool),
            t,
            dict(extras or {}),
        )

    @property
    def cap(self) -> int:
        return int(self.Q.shape[0])


class Stepper(Protocol):
    """One step of an IK formulation at sample k of its :attr:`buf` (module docstring).

    Attributes:
        integrator: The name written to the run file (``thesis``, ``accurate``, ``constrained``).
        jacobian: Which Jacobian the run's sigma, mu1 and condition number are of (``augmented``, ``geometric``).
        buf: The buffers it reads ``Q[k]`` from and writes row k (and ``Q[k+1]``) of.
    """

    integrator: str
    jacobian: str
    buf: Buffers

    def step(self, k: int) -> int:
        """Advance from ``Q[k]``: the status code (``Status.OK``, ``Status.DLS`` or a failure)."""
        ...

    def run(self, k: int, stop: int, times: np.ndarray | None = None) -> tuple[int, int]:
        """Steps k, k+1, ... before ``stop``, until one fails or the path ends (:func:`step_each`, or compiled):
        (the last step taken, its status); ``times[k]`` (s) each step's time when given."""
        ...

    def finished(self, k: int) -> bool:
        """Whether the path ended with the good step at sample k (no sample follows)."""
        ...

    def failed_sample(self, status: Status, k: int) -> int:
        """The sample the failed step at k reports ``status`` about, for :func:`stopping_point` (k, or k+1)."""
        ...

    def describe(self, status: Status, index: int, k: int) -> Failure:
        """The :class:`Failure` of the step at k that failed with ``status``, the bad sample being ``index``."""
        ...

    def position(self, k: int) -> int:
        """The task sample the run has reached after step k (for progress)."""
        ...


def integrate(
    stepper: Stepper,
    task: Task,
    gains: Gains,
    robot: Robot,
    *,
    time_steps: bool = False,
    progress: Progress | None = None,
) -> IKResult:
    """Step ``stepper`` over its buffers until its path ends or a step fails; the result of the kept samples.

    The one stopping rule: a failed step at sample k keeps the samples :func:`stopping_point` says
    (of the sample :meth:`Stepper.failed_sample` names) and records the stepper's :class:`Failure`; a
    stepper whose path has not ended when its buffers are full reports that itself (a failure).

    Args:
        stepper: The stepper (its buffers hold q_0 in row 0).
        task: The tracked task (the result's times and desired arrays).
        gains: The run's gains (recorded).
        robot: The robot (its record goes to the result).
        time_steps: Time every step (the median step time); otherwise the median is the loop's
            wall time divided by the kept steps.
        progress: Optional ``progress(sample, n)``, called every 1000 steps.

    Returns:
        The :class:`IKResult` (``result.failure`` set when a step failed; nothing is raised).
    """
    buf = stepper.buf
    cap = buf.cap
    failure: Failure | None = None
    kept = cap
    times = np.zeros(cap if time_steps else 0)
    clock = time.perf_counter
    run = getattr(stepper, "run", None) or functools.partial(step_each, stepper)  # a stepper of step() alone
    t_start = clock()
    k = 0
    while k < cap:  # in runs of steps between two progress reports (after step 0, 1000, ...): Ctrl-C is seen between
        stop = min(cap, -(-k // PROGRESS_EVERY) * PROGRESS_EVERY + 1)
        k, status = run(k, stop, times if time_steps else None)
        if status and status != L.STATUS_DLS:
            st = Status(status)
            index, kept = stopping_point(st, stepper.failed_sample(st, k))
            failure = stepper.describe(st, index, k)
            break
        if stepper.finished(k):
            kept = k + 1
            break
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(stepper.position(k), task.n)
        k += 1
    total = clock() - t_start
    if time_steps:
        times = times[:kept]
    else:
        times = np.array([total / max(kept, 1)])
    return build_result(
        task,
        stepper.integrator,
        gains,
        (buf.Q, buf.QD, buf.E, buf.J, buf.dls),
        kept,
        failure,
        times,
        total,
        RobotRecord.of(robot),
        t=buf.t,
        jacobian=stepper.jacobian,
        extras=buf.extras,
    )


def step_each(stepper: Stepper, k: int, stop: int, times: np.ndarray | None = None) -> tuple[int, int]:
    """:meth:`Stepper.run` by its :meth:`~Stepper.step`, one Python call a step, each timed by ``perf_counter``."""
    clock = time.perf_counter
    status, last = L.STATUS_OK, k
    for last in range(k, stop):
        t0 = clock()
        status = stepper.step(last)
        if times is not None:
            times[last] = clock() - t0
        if (status and status != L.STATUS_DLS) or stepper.finished(last):
            break
    return last, status
