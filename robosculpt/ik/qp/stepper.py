"""The constrained formulation as a :class:`~robosculpt.ik.loop.Stepper`: the QP step over the path time.

Each step solves the QP of :class:`~robosculpt.ik.qp.step.ConstrainedStep` at the desired sample of
the path time tau (:func:`desired_at`: the sampled task where tau is a sample, interpolated between
samples when the path was slowed), then q += qdot dt and tau += alpha dt. The steps run in compiled
code (:func:`~robosculpt.ik.qp.batch.advance`), as many as :meth:`QPStepper.run` is asked for in one call.
Batch runs read the desired sample from the task; :class:`~robosculpt.ik.OnlineIK` hands one in a step
(:meth:`QPStepper.load`) and reads the path time back: the same kernel steps both, so both give the same q(t).

A step stops the run (:mod:`robosculpt.ik.failure`) when no rate meets the constraints
(``INFEASIBLE``), when the path's speed stayed below 1 % for ``stuck_after`` s, or when a batch
run's path did not end within :data:`MAX_STEP_FACTOR` times its samples (``STUCK``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ... import schema
from ...errors import InvalidInput
from ...model.collision import GROUPS
from ...model.robot import Robot
from ...task.arrays import Task
from ...task.cone.cavity import Cone
from ...task.patient import PatientModel
from .. import _layout as L
from ..failure import Failure
from ..loop import Buffers
from ..settings import Gains, Status
from . import batch as B
from . import compiled as C
from .path import ON_SAMPLE, TRACK_COLUMNS, desired_into, pack_track
from .settings import ConstrainedSettings
from .step import ConstrainedStep, Desired

__all__ = ["QPStepper", "desired_at", "MAX_STEP_FACTOR", "SLOW"]

#: Most steps a run may take, in task samples (a slowed path takes more steps than samples).
MAX_STEP_FACTOR = 20
#: The path's speed scaling alpha below which the run counts as slowed to a halt (for ``stuck_after``).
SLOW = B.SLOW
_NO_TIMES = np.zeros(0)


def desired_at(task: Task, tau: float) -> Desired:
    """The desired sample at path time tau: the task's sample where tau is one, else interpolated.

    Between samples k and k+1 (fraction f): positions, rates and q7 linearly, the rotation as
    R_k exp(f log(R_k^T R_k+1)) (the same rotation rate over the interval as (5.26) assumes); the
    kernel of the compiled run (:func:`~robosculpt.ik.qp.path.desired_into`) on those two samples.
    """
    rate = float(task.spec.rate)
    i = min(int(np.floor(max(tau * rate, 0.0) + ON_SAMPLE)), task.n - 1)  # the kernel's sample, and the next
    j = min(i + 2, task.n)
    rows = pack_track(task.p[i:j], task.R[i:j], task.v[i:j], task.w[i:j], task.q7[i:j], task.q7dot[i:j])
    d = np.empty(TRACK_COLUMNS)
    desired_into(rows, i, task.n, rate, tau, d)
    return Desired(d[0:3], d[3:12].reshape(3, 3), d[12:15], d[15:18], float(d[18]), float(d[19]))


def run_extras(record: np.ndarray, mins: np.ndarray) -> dict[str, np.ndarray]:
    """The constrained run's own arrays (module docstring of :mod:`robosculpt.ik.qp.run`) as the rows the kernel
    writes: of ``record`` (4, cap) alpha, tau, the axis error, the task residual; of ``mins`` the groups' distances."""
    names = (schema.SPEED_SCALE, schema.PATH_TIME, schema.ERR_AXIS, schema.TASK_RESIDUAL)
    return {
        **dict(zip(names, record, strict=True)),
        schema.ACTIVE: np.zeros(record.shape[1], dtype=np.int64),
        **{schema.min_distance(g): mins[i] for i, g in enumerate(GROUPS)},
    }


class QPStepper:
    """The QP step of the constrained formulation over the path time (module docstring).

    Args:
        robot: The robot (any joints).
        cone: The cavity (the clearance sphere and the q7 set-point), or None.
        patient: The patient the collision dampers keep the arm from, or None.
        gains: The task rows' gains.
        settings: The step's settings.
        q0: The start (also the posture term's q_ref).
        dt: The step (s).
        task: The task of a batch run (the desired samples, the path's end); None for online use.
        cap: The rows of the buffers (default: :data:`MAX_STEP_FACTOR` x the task's samples; 2 online).
        compiled_kinematics: False: Pinocchio's kinematics each step (:class:`~robosculpt.ik.qp.step.ConstrainedStep`).
    """

    integrator = "constrained"

    def __init__(
        self,
        robot: Robot,
        cone: Cone | None,
        patient: PatientModel | None,
        gains: Gains,
        settings: ConstrainedSettings,
        q0: np.ndarray,
        dt: float,
        task: Task | None = None,
        cap: int | None = None,
        *,
        compiled_kinematics: bool = True,
    ) -> None:
        self.robot = robot
        self.settings = settings
        self.patient = patient
        self.core = ConstrainedStep(robot, cone, patient, gains, settings, q0, compiled_kinematics=compiled_kinematics)
        self.dt = dt
        self.task = task
        self.end = float(task.t[-1]) if task is not None else np.inf
        if cap is None:
            cap = MAX_STEP_FACTOR * task.n if task is not None else 2
        self._record, self._mins = np.zeros((4, cap)), np.full((len(GROUPS), cap), np.inf)
        extras = run_extras(self._record, self._mins)
        self.buf = Buffers.allocate(cap, robot.nq, t=np.arange(cap) * dt, extras=extras)
        self.buf.Q[0] = q0
        self.jacobian = "augmented" if robot.is_robosculpt else "geometric"
        if task is not None:
            self.track, rate = pack_track(task.p, task.R, task.v, task.w, task.q7, task.q7dot), float(task.spec.rate)
        else:
            self.track, rate = np.full((1, TRACK_COLUMNS), np.nan), 0.0
        c = self.core.collisions
        groups = [GROUPS.index(str(g)) for g in c.group_of] if c is not None else []
        self._pair_group = np.array(groups or [0], dtype=np.int64)
        self._rate = rate
        self.reset()

    def reset(self) -> None:
        """Start the clock, the path time and the stuck timer again, and forget the last step's distances and warm
        starts (:meth:`~robosculpt.ik.qp.step.ConstrainedStep.restart`; online: after :meth:`OnlineIK.reset`)."""
        self.core.restart()
        self.loop = B.new_loop(
            self.dt, self.end, self.settings.stuck_after, self.core.has_clearance_joint, self._rate, self.task is not None
        )
        self.done = False
        self.message = ""

    @property
    def tau(self) -> float:
        """The path time (s) the next step starts from."""
        return float(self.loop[B.LP_TAU])

    @property
    def count(self) -> int:
        """The steps taken: the next step's time is count * dt."""
        return int(self.loop[B.LP_COUNT])

    def load(self, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike, q7: float, q7dot: float) -> bool:
        """The desired sample of the next online step; False (and nothing loaded) when it is not finite.

        Raises:
            InvalidInput: The stepper runs a task (it reads its desired samples from the task at the path time).
        """
        if self.task is not None:
            raise InvalidInput("a batch stepper reads its task: it takes no desired sample", field="desired")
        p1, R1, v1, w1 = (
            np.reshape(np.asarray(x, dtype=float), (1, *s)) for x, s in ((p, (3,)), (R, (3, 3)), (v, (3,)), (w, (3,)))
        )
        row = pack_track(p1, R1, v1, w1, np.array([q7], dtype=float), np.array([q7dot], dtype=float))
        finite = bool(np.all(np.isfinite(row)))
        self.track[:] = row if finite else np.nan
        return finite

    @property
    def alpha(self) -> float:
        """The path's speed scaling of the last step (1 before any)."""
        return float(self.loop[B.LP_ALPHA])

    def step(self, k: int) -> int:
        return self.run(k, k + 1)[1]

    def run(self, k: int, stop: int, times: np.ndarray | None = None) -> tuple[int, int]:
        """Steps k, k+1, ... before ``stop`` in compiled code, until the path ends or a step fails: (the last step
        taken, its status); ``times`` (s) each step's time, when given."""
        if self.task is None and not np.all(np.isfinite(self.track)):
            raise InvalidInput("an online step needs its desired sample first", field="desired", index=self.count)
        self._check_steps(k, stop, times)
        b, core, phase = self.buf, self.core, B.START
        core.arena["state"][C.ST_WARM] = 1 if core.warm_start else 0
        F, I, S = core.arena.F, core.arena.I, core.arena.S
        python, fk = core.python, core.compiled_kinematics
        while True:
            k, code = B.advance(
                F=F,
                I=I,
                S=S,
                values=core.values,
                track=self.track,
                loop=self.loop,
                Q=b.Q,
                QD=b.QD,
                E=b.E,
                J=b.J,
                SIG=b.SIG,
                record=self._record,
                active=b.extras[schema.ACTIVE],
                mins=self._mins,
                pair_group=self._pair_group,
                times=_NO_TIMES if times is None else times,
                k=k,
                stop=stop,
                phase=phase,
                fk=fk,
                python=python,
            )
            if code == B.NEED_FK:
                core.pinocchio_kinematics(b.Q[k])
                phase = B.AFTER_FK
            elif code == B.NEED_PYTHON:
                d = self.loop[B.LP_DESIRED :]
                desired = Desired(d[0:3], d[3:12].reshape(3, 3), d[12:15], d[15:18], float(d[18]), float(d[19]))
                core.python_part(b.Q[k].copy(), self.dt, self.count * self.dt, desired, True)
                phase = B.AFTER_QP
            else:
                break
        core.read_sphere()
        return k, self._status(code)

    def _check_steps(self, k: int, stop: int, times: np.ndarray | None) -> None:
        """The kernel writes rows k..stop-1 (and Q[stop] but on the buffers' last row): refuse what lies outside."""
        cap = self.buf.cap
        last = cap if self.task is not None else cap - 1  # a batch run stops at its last row; an online step writes k+1
        if not 0 <= k < stop <= last:
            raise InvalidInput(
                "steps outside the stepper's buffers",
                field="steps",
                value=f"{k}..{stop - 1}",
                expected=f"0 <= k < stop <= {last}",
            )
        if times is not None and (times.ndim != 1 or times.shape[0] < stop or times.dtype != np.float64):
            raise InvalidInput(
                "the step times' array is too short", field="times", value=times.shape, expected=f"({stop},) float64 or more"
            )

    def _status(self, code: int) -> int:
        """The status of the kernel's code, and the failure's message."""
        if code == B.ENDED:
            self.done = True
        if code in (B.DONE, B.ENDED):
            return L.STATUS_OK
        names = self.core.active_names()
        active = ", ".join(names) or "none"
        if code == B.INFEASIBLE:
            flag = int(self.core.arena["state"][C.ST_EXIT])
            self.message = f"no step meets the constraints (QP exit {flag}); active: {active}"
            return L.STATUS_INFEASIBLE
        if code == B.STUCK:
            stuck_after = self.settings.stuck_after
            self.message = (
                f"stuck: the path's speed stayed below 1 % for {stuck_after:g} s at path time {self.tau:.6g} s; active: {active}"
            )
            hint = self.settings.stuck_hint(names)
            self.message += f"; {hint}" if hint else ""
            return L.STATUS_STUCK
        self.message = f"the path did not end within {MAX_STEP_FACTOR} x its samples"
        return L.STATUS_STUCK

    def finished(self, k: int) -> bool:
        return self.done

    def failed_sample(self, status: Status, k: int) -> int:
        return k

    def describe(self, status: Status, index: int, k: int) -> Failure:
        return Failure(status.kind, index, self.count * self.dt, self.message, status)

    def position(self, k: int) -> int:
        return 0 if self.task is None else min(int(self.tau * self.task.spec.rate), self.task.n)
