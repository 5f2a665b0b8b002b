"""The constrained formulation as a :class:`~robosculpt.ik.loop.Stepper`: the QP step over the path time.

Each step solves the QP of :class:`~robosculpt.ik.qp.step.ConstrainedStep` at the desired sample of
the path time tau (:func:`desired_at`: the sampled task where tau is a sample, interpolated between
samples when the path was slowed), then q += qdot dt and tau += alpha dt. Batch runs read the
desired sample from the task; :class:`~robosculpt.ik.OnlineIK` hands one in a step (:meth:`QPStepper.load`)
and reads the path time back, so that both give the same q(t).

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
from .settings import ConstrainedSettings
from .step import ConstrainedStep, Desired, StepOutcome

__all__ = ["QPStepper", "desired_at", "MAX_STEP_FACTOR", "SLOW"]

#: Most steps a run may take, in task samples (a slowed path takes more steps than samples).
MAX_STEP_FACTOR = 20
#: The path's speed scaling alpha below which the run counts as slowed to a halt (for ``stuck_after``).
SLOW = 0.01


def desired_at(task: Task, tau: float) -> Desired:
    """The desired sample at path time tau: the task's sample where tau is one, else interpolated.

    Between samples k and k+1 (fraction f): positions, rates and q7 linearly, the rotation as
    R_k exp(f log(R_k^T R_k+1)) (the same rotation rate over the interval as (5.26) assumes).
    """
    x = tau * task.spec.rate
    i = int(np.floor(x + 1e-9))
    f = x - i
    if i >= task.n - 1 or f < 1e-9:
        i = min(i, task.n - 1)
        return Desired(task.p[i], task.R[i], task.v[i], task.w[i], float(task.q7[i]), float(task.q7dot[i]))
    import pinocchio as pin

    R = task.R[i] @ pin.exp3(f * pin.log3(task.R[i].T @ task.R[i + 1]))

    def lerp(a: np.ndarray) -> np.ndarray:
        return (1.0 - f) * a[i] + f * a[i + 1]

    return Desired(lerp(task.p), R, lerp(task.v), lerp(task.w), float(lerp(task.q7)), float(lerp(task.q7dot)))


def run_extras(cap: int) -> dict[str, np.ndarray]:
    """The constrained run's own arrays (module docstring of :mod:`robosculpt.ik.qp.run`), ``cap`` rows."""
    return {
        schema.SPEED_SCALE: np.zeros(cap),
        schema.PATH_TIME: np.zeros(cap),
        schema.ERR_AXIS: np.zeros(cap),
        schema.TASK_RESIDUAL: np.zeros(cap),
        schema.ACTIVE: np.zeros(cap, dtype=np.int64),
        **{schema.min_distance(g): np.full(cap, np.inf) for g in GROUPS},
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
    ) -> None:
        self.robot = robot
        self.settings = settings
        self.patient = patient
        self.core = ConstrainedStep(robot, cone, patient, gains, settings, q0)
        self.dt = dt
        self.task = task
        self.end = float(task.t[-1]) if task is not None else np.inf
        if cap is None:
            cap = MAX_STEP_FACTOR * task.n if task is not None else 2
        self.buf = Buffers.allocate(cap, robot.nq, t=np.arange(cap) * dt, extras=run_extras(cap))
        self.buf.Q[0] = q0
        self.jacobian = "augmented" if robot.is_robosculpt else "geometric"
        self.loaded: Desired | None = None
        self.reset()

    def reset(self) -> None:
        """Start the clock, the path time and the stuck timer again (online: after :meth:`OnlineIK.reset`)."""
        self.count = 0  # steps taken: the step's time is count * dt
        self.tau = 0.0
        self.slow_since: float | None = None
        self.done = False
        self.out: StepOutcome | None = None
        self.message = ""

    def load(self, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike, q7: float, q7dot: float) -> bool:
        """The desired sample of the next online step (a batch run reads its task at the path time); False
        (and nothing loaded) when it is not finite."""
        d = Desired(
            np.array(p, dtype=float), np.array(R, dtype=float), np.array(v, dtype=float), np.array(w, dtype=float), q7, q7dot
        )
        finite = all(np.all(np.isfinite(x)) for x in d)
        self.loaded = d if finite else None
        return finite

    @property
    def alpha(self) -> float:
        """The path's speed scaling of the last step (1 before any)."""
        return 1.0 if self.out is None else float(self.out.alpha)

    def step(self, k: int) -> int:
        b, dt, tau = self.buf, self.dt, self.tau
        t_k = self.count * dt
        d = self.loaded if self.task is None else desired_at(self.task, tau)
        if d is None:
            raise InvalidInput("an online step needs its desired sample first", field="desired", index=self.count)
        q = b.Q[k].copy()
        out = self.core.step(q, dt, t_k, d)
        self.out = out
        b.QD[k], b.J[k], b.SIG[k] = out.qdot, out.J, np.nan  # sigma: from the Jacobians, after the run
        b.E[k, :3], b.E[k, 3:6], b.E[k, 6] = out.rows.err_pos, out.rows.err_ori, out.err_prismatic
        x = b.extras
        x[schema.SPEED_SCALE][k], x[schema.PATH_TIME][k], x[schema.ERR_AXIS][k] = out.alpha, tau, out.rows.err_axis
        x[schema.ACTIVE][k], x[schema.TASK_RESIDUAL][k] = out.active, out.residual
        collisions = self.core.collisions
        if collisions is not None:
            for g, v in collisions.group_minimum(t_k).items():
                x[schema.min_distance(g)][k] = v
        active = ", ".join(out.active_names) or "none"
        if not out.ok:
            self.message = f"no step meets the constraints (QP exit {out.exitflag}); active: {active}"
            return L.STATUS_INFEASIBLE
        stuck_after = self.settings.stuck_after
        self.slow_since = (self.slow_since if self.slow_since is not None else t_k) if out.alpha < SLOW else None
        if self.slow_since is not None and t_k - self.slow_since >= stuck_after:
            self.message = (
                f"stuck: the path's speed stayed below 1 % for {stuck_after:g} s at path time {tau:.6g} s; active: {active}"
            )
            hint = self.settings.stuck_hint(out.active_names)
            self.message += f"; {hint}" if hint else ""
            return L.STATUS_STUCK
        if tau >= self.end - 1e-12:
            self.done = True
            return L.STATUS_OK
        if self.task is not None and k + 1 >= b.cap:
            self.message = f"the path did not end within {MAX_STEP_FACTOR} x its samples"
            return L.STATUS_STUCK
        b.Q[k + 1] = q + out.qdot * dt
        on_grid = abs(tau - self.count * dt) < 1e-12  # no slowing so far: tau stays exactly on the task's samples
        self.tau = (self.count + 1) * dt if (out.alpha == 1.0 and on_grid) else min(tau + out.alpha * dt, self.end)
        self.count += 1
        return L.STATUS_OK

    def finished(self, k: int) -> bool:
        return self.done

    def failed_sample(self, status: Status, k: int) -> int:
        return k

    def describe(self, status: Status, index: int, k: int) -> Failure:
        return Failure(status.kind, index, self.count * self.dt, self.message, status)

    def position(self, k: int) -> int:
        return 0 if self.task is None else min(int(self.tau * self.task.spec.rate), self.task.n)
