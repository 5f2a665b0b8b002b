"""Real-time stepping of (5.39): :class:`OnlineIK` holds q; one desired sample in, the next q out."""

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
from .failure import describe, failure_error, stopping_point
from .settings import DLS_DAMPING, ORIENTATION_ERROR_BOUND, POSITION_ERROR_BOUND, SIGMA_THRESHOLD, Gains, KernelParams, Status

if TYPE_CHECKING:
    from ..task.cone.cavity import Cone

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
    """Output of one :meth:`OnlineIK.step`: new q, the rate used, errors at the old q, status."""

    q: np.ndarray
    qdot: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_prismatic: float
    sigma_min_bound: float
    status: Status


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
    """Real-time stepping of (5.39): holds q; one desired sample in, next q out.

    All buffers are allocated once; a step calls Pinocchio once (FK + Jacobian)
    and the numba kernel once. The batch :func:`~robosculpt.ik.solve_thesis` uses
    the same kernel and the same stopping rule, so both give identical trajectories.

    Args:
        robot: The robot (7 joints, last prismatic).
        q0: Starting configuration.
        dt: Step (s).
        gains: :class:`~robosculpt.ik.Gains`.
        sigma_threshold, fallback, damping, position_error_bound, orientation_error_bound:
            as in :func:`~robosculpt.ik.solve` (:class:`~robosculpt.ik.KernelParams`).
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
    ) -> None:
        import pinocchio as pin

        self.robot = robot
        self.dt = finite_number(dt, "dt", positive=True)
        self.gains = gains or Gains()
        self.params = KernelParams.for_robot(
            robot,
            self.gains,
            sigma_threshold=sigma_threshold,
            position_error_bound=position_error_bound,
            orientation_error_bound=orientation_error_bound,
            fallback=fallback,
            damping=damping,
        )
        self.P = self.params.pack()
        self._Q = np.zeros((2, 7))
        self._Q[0] = robot.check_q(q0, within_limits=True, field="q0")
        self._QD = np.zeros((2, 7))
        self._E = np.zeros((2, 7))
        self._SIG = np.zeros(2)
        self._D = np.zeros((1, L.D_SIZE))
        self._work = np.zeros(L.WORK_SIZE)
        self._steps = 0
        self._cfj = pin.computeFrameJacobian
        self._args = (robot.model, robot.data)
        self._fid = robot.tool_id
        self._rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._oMf = robot.data.oMf
        warmup(robot)

    @property
    def q(self) -> np.ndarray:
        """Current configuration (a copy)."""
        return self._Q[0].copy()

    @property
    def steps(self) -> int:
        """Steps taken since the start or the last :meth:`reset`."""
        return self._steps

    def reset(self, q: ArrayLike) -> None:
        """Start again from configuration q (the step count restarts at 0)."""
        self._Q[0] = self.robot.check_q(q, within_limits=True, field="q")
        self._steps = 0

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
        """Advance one step of (5.39) towards the desired sample.

        Args:
            p_d, R_d: desired tool position (m) and rotation.
            v_d, w_d: desired linear (m/s) and angular (rad/s) velocity, world axes.
            q7_d, q7dot_d: prismatic set-point (m) and rate (m/s); or
            cone: a :class:`~robosculpt.task.Cone` to derive them by (4.20) and its exact rate.

        Raises:
            SingularConfiguration, JointLimitViolation, DivergenceError: the step is refused
            and q kept; the error carries ``time``, ``index`` and ``state`` (:class:`StepState`).
        """
        D = self._D[0]
        D[L.D_P : L.D_P + 3] = p_d
        D[L.D_R : L.D_R + 9] = np.ravel(R_d)
        D[L.D_V : L.D_V + 3] = v_d
        D[L.D_W : L.D_W + 3] = w_d
        if q7_d is None:
            if cone is None:
                raise InvalidInput("give q7_d (and q7dot_d) or the cone to derive them", field="q7_d")
            z = np.asarray(R_d)[:, 2][None]
            p = np.asarray(p_d, dtype=float)[None]
            q7, _ = prismatic_setpoint(cone, p, z)
            q7_d = float(q7[0])
            q7dot_d = float(prismatic_setpoint_rate(cone, p, np.asarray(v_d, float)[None], z, np.asarray(w_d, float)[None])[0])
        D[L.D_Q7] = q7_d
        D[L.D_Q7DOT] = 0.0 if q7dot_d is None else q7dot_d
        if not np.all(np.isfinite(D)):
            raise InvalidInput("the desired sample holds NaN or inf", field="desired", index=self._steps)
        return self._advance()

    def _advance(self) -> StepResult:
        J = self._cfj(*self._args, self._Q[0], self._fid, self._rf)
        M = self._oMf[self._fid]
        status = Status(
            K.euler_step(
                J, M.rotation, M.translation, 0, self.dt, self._D, self.P, self._Q, self._QD, self._E, self._SIG, self._work
            )
        )
        E = self._E[0]
        if status.failed:
            self._refuse(status)
        res = StepResult(
            self._Q[1].copy(), self._QD[0].copy(), E[:3].copy(), E[3:6].copy(), float(E[6]), float(self._SIG[0]), status
        )
        self._Q[0] = self._Q[1]
        self._steps += 1
        return res

    def _refuse(self, status: Status) -> None:
        index, _ = stopping_point(status, self._steps)
        time = index * self.dt
        failure = describe(
            status,
            index,
            time,
            self.params,
            self.robot.joint_names,
            sigma_min=float(self._SIG[0]),
            error=self._E[0],
            q_bad=self._Q[1],
        )
        q_next = self._Q[1] if status.at_next_sample else self._Q[0]
        state = StepState(
            index, time, self._Q[0].copy(), q_next.copy(), self._QD[0].copy(), self._E[0].copy(), float(self._SIG[0]), status
        )
        raise failure_error(failure, state=state)
