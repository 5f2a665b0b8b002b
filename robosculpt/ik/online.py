"""Real-time stepping over any stepper: :class:`OnlineIK` holds q; one desired sample in, the next q out.

The thesis's Euler step (5.39) by default; :meth:`OnlineIK.constrained` steps the constrained formulation's
QP (:class:`~robosculpt.ik.qp.stepper.QPStepper`) sample by sample, with the batch run's q(t).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import finite_number
from ..errors import InvalidInput
from ..model.robot import Robot
from ..task.cone.clearance import prismatic_setpoint, prismatic_setpoint_rate
from . import _kernels as K
from . import _layout as L
from .failure import failure_error, stopping_point
from .loop import Buffers
from .settings import DLS_DAMPING, ORIENTATION_ERROR_BOUND, POSITION_ERROR_BOUND, SIGMA_THRESHOLD, Gains, KernelParams, Status
from .steppers import EulerStepper

if TYPE_CHECKING:
    from ..task.cone.cavity import Cone
    from ..task.patient import PatientModel
    from .qp.settings import ConstrainedSettings
    from .qp.stepper import QPStepper

__all__ = ["OnlineIK", "StepResult", "StepState", "warmup"]


def warmup(robot: Robot) -> None:
    """Compile the kernels for the array layouts Pinocchio returns (see :func:`_kernels.warmup`)."""
    import pinocchio as pin

    q = 0.5 * (robot.limits.lower + robot.limits.upper)
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    M = robot.data.oMf[robot.tool_id]
    K.warmup(J, M.rotation, M.translation)


@dataclass(frozen=True)
class StepResult:
    """Output of one :meth:`OnlineIK.step`: new q, the rate used, errors at the old q, status.

    ``sigma_min_bound`` is sigma_min(J_aug) or its lower bound (nan for the constrained step, which does
    not compute it); ``alpha`` the path's speed scaling the step used (1 but for the constrained step).
    """

    q: np.ndarray
    qdot: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_prismatic: float
    sigma_min_bound: float
    status: Status
    alpha: float = 1.0


@dataclass(frozen=True)
class StepState:
    """The state of a refused step, carried by its error as ``error.state``.

    Attributes:
        index: Steps taken since the start (or :meth:`OnlineIK.reset`) when it failed.
        time: index * dt (s).
        q: The configuration kept (the step is refused, q does not move).
        q_next: What the step would have moved to (``JOINT_LIMIT``, ``NONFINITE_NEXT``), else q.
        qdot: The rate computed (0 where none could be).
        error: The task errors (e_p, e_o, e_q) at q.
        sigma_min: sigma_min(J_aug) or its lower bound at q.
        status: The step's status.
    """

    index: int
    time: float
    q: np.ndarray
    q_next: np.ndarray
    qdot: np.ndarray
    error: np.ndarray
    sigma_min: float
    status: Status


class OnlineIK:
    """Real-time stepping: holds q; one desired sample in, next q out, by any stepper.

    All buffers are allocated once (two rows). By default the stepper is the thesis's
    :class:`~robosculpt.ik.steppers.EulerStepper`: a step calls Pinocchio once (FK + Jacobian) and the
    numba kernel once, as the batch :func:`~robosculpt.ik.solve_thesis` does, with the same stopping
    rule, so both give identical trajectories. :meth:`constrained` builds one over the constrained
    formulation's QP step.

    Args:
        robot: The robot (7 joints, last prismatic, for the default stepper).
        q0: Starting configuration.
        dt: Step (s).
        gains: :class:`~robosculpt.ik.Gains`.
        sigma_threshold, fallback, damping, position_error_bound, orientation_error_bound:
            as in :func:`~robosculpt.ik.solve` (:class:`~robosculpt.ik.KernelParams`).
        stepper: Another stepper with two-row buffers and a ``load`` of the desired sample (e.g.
            :class:`~robosculpt.ik.qp.stepper.QPStepper` with ``task=None``, of the same dt); the
            kernel options are then unused.
    """

    def __init__(
        self,
        robot: Robot,
        q0: ArrayLike,
        dt: float,
        gains: Gains | None = None,
        *,
        sigma_threshold: float = SIGMA_THRESHOLD,
        fallback: str | None = None,
        damping: float = DLS_DAMPING,
        position_error_bound: float = POSITION_ERROR_BOUND,
        orientation_error_bound: float = ORIENTATION_ERROR_BOUND,
        stepper: EulerStepper | QPStepper | None = None,
    ) -> None:
        self.robot = robot
        self.dt = finite_number(dt, "dt", positive=True)
        self.gains = gains or Gains()
        if stepper is None:
            self.params = KernelParams.for_robot(
                robot,
                self.gains,
                sigma_threshold=sigma_threshold,
                position_error_bound=position_error_bound,
                orientation_error_bound=orientation_error_bound,
                fallback=fallback,
                damping=damping,
            )
            warmup(robot)
            stepper = EulerStepper(robot, self.params, np.zeros((1, L.D_SIZE)), Buffers.allocate(2, 7), self.dt, None)
        elif stepper.buf.cap != 2 or stepper.dt != self.dt:
            raise InvalidInput(
                "an online stepper steps on two rows at the same dt",
                field="stepper",
                value=f"{stepper.buf.cap} rows, dt = {stepper.dt:g} s",
                expected=f"2 rows, dt = {self.dt:g} s",
            )
        self.stepper = stepper
        self.buf = stepper.buf
        self.buf.Q[0] = robot.check_q(q0, within_limits=True, field="q0")
        self._steps = 0

    @classmethod
    def constrained(
        cls,
        robot: Robot,
        q0: ArrayLike,
        dt: float,
        gains: Gains | None = None,
        settings: ConstrainedSettings | None = None,
        *,
        cone: Cone | None = None,
        patient: PatientModel | None = None,
    ) -> OnlineIK:
        """Online stepping of the constrained formulation (:mod:`robosculpt.ik.qp`): the QP step a sample.

        Args:
            robot: The robot (any joints).
            q0: Starting configuration (also the posture term's q_ref, as in the batch run).
            dt: Step (s).
            gains: The task rows' gains.
            settings: The step's settings (default :class:`~robosculpt.ik.ConstrainedSettings`).
            cone: The cavity (the clearance sphere), or None.
            patient: The patient the dampers keep the arm from (with ``settings.collisions``), or None.

        Feed each step the desired sample at :attr:`path_time` (the constrained step may slow the path).
        """
        from .qp.settings import ConstrainedSettings
        from .qp.stepper import QPStepper

        dt = finite_number(dt, "dt", positive=True)
        gains = gains or Gains()
        settings = settings or ConstrainedSettings()
        q = robot.check_q(q0, within_limits=True, field="q0")
        stepper = QPStepper(robot, cone, patient if settings.collisions else None, gains, settings, q, dt)
        return cls(robot, q, dt, gains, stepper=stepper)

    @property
    def q(self) -> np.ndarray:
        """Current configuration (a copy)."""
        return self.buf.Q[0].copy()

    @property
    def steps(self) -> int:
        """Steps taken since the start or the last :meth:`reset`."""
        return self._steps

    @property
    def path_time(self) -> float:
        """The path time (s) the next desired sample is of: steps * dt, or the constrained step's tau."""
        tau = getattr(self.stepper, "tau", None)
        return self._steps * self.dt if tau is None else float(tau)

    def reset(self, q: ArrayLike) -> None:
        """Start again from configuration q (the step count restarts at 0)."""
        self.buf.Q[0] = self.robot.check_q(q, within_limits=True, field="q")
        self._steps = 0
        self.stepper.reset()

    def step(
        self,
        p_d: ArrayLike,
        R_d: ArrayLike,
        v_d: ArrayLike,
        w_d: ArrayLike,
        q7_d: float | None = None,
        q7dot_d: float | None = None,
        cone: Cone | None = None,
    ) -> StepResult:
        """Advance one step towards the desired sample.

        Args:
            p_d, R_d: desired tool position (m) and rotation.
            v_d, w_d: desired linear (m/s) and angular (rad/s) velocity, world axes.
            q7_d, q7dot_d: prismatic set-point (m) and rate (m/s); or
            cone: a :class:`~robosculpt.task.Cone` to derive them by (4.20) and its exact rate.

        Raises:
            SingularConfiguration, JointLimitViolation, DivergenceError, ConstraintError: the step is
            refused and q kept; the error carries ``time``, ``index`` and ``state`` (:class:`StepState`).
        """
        if q7_d is None:
            if cone is None:
                raise InvalidInput("give q7_d (and q7dot_d) or the cone to derive them", field="q7_d")
            z = np.asarray(R_d)[:, 2][None]
            p = np.asarray(p_d, dtype=float)[None]
            q7, _ = prismatic_setpoint(cone, p, z)
            q7_d = float(q7[0])
            q7dot_d = float(prismatic_setpoint_rate(cone, p, np.asarray(v_d, float)[None], z, np.asarray(w_d, float)[None])[0])
        if not self.stepper.load(p_d, R_d, v_d, w_d, q7_d, 0.0 if q7dot_d is None else q7dot_d):
            raise InvalidInput("the desired sample holds NaN or inf", field="desired", index=self._steps)
        return self._advance()

    def _advance(self) -> StepResult:
        b = self.buf
        status = Status(self.stepper.step(0))
        E = b.E[0]
        if status.failed:
            self._refuse(status)
        alpha = float(getattr(self.stepper, "alpha", 1.0))
        res = StepResult(b.Q[1].copy(), b.QD[0].copy(), E[:3].copy(), E[3:6].copy(), float(E[6]), float(b.SIG[0]), status, alpha)
        b.Q[0] = b.Q[1]
        self._steps += 1
        return res

    def _refuse(self, status: Status) -> None:
        b = self.buf
        index, _ = stopping_point(status, self._steps)
        failure = self.stepper.describe(status, index, 0)
        q_next = b.Q[1] if status.at_next_sample else b.Q[0]
        state = StepState(
            index, failure.time, b.Q[0].copy(), q_next.copy(), b.QD[0].copy(), b.E[0].copy(), float(b.SIG[0]), status
        )
        raise failure_error(failure, state=state)
