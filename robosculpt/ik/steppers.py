"""The augmented formulation's steppers (chapter 5): the thesis's forward Euler (5.39) and RK4 on (5.38).

Both implement :class:`~robosculpt.ik.loop.Stepper` over a :class:`~robosculpt.ik.loop.Buffers`:

* :class:`EulerStepper`: one Pinocchio frame Jacobian and one call of the numba kernel
  :func:`~robosculpt.ik._kernels.euler_step` a sample, which writes row k and ``Q[k+1]`` itself;
  the thesis's integrator, bit for bit (the batch run over the packed task, :class:`~robosculpt.ik.OnlineIK`
  over a one-row desired buffer it fills);
* :class:`RK4Stepper`: classical Runge-Kutta 4 with the desired state at t_k, t_k + dt/2 and t_{k+1}
  (the continuous task, rows ``2k``, ``2k+1``, ``2k+2`` of its desired array); errors, rates and
  sigma are reported at the samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..model.robot import Robot
from . import _kernels as K
from . import _layout as L
from .failure import Failure, describe
from .loop import Buffers, step_each
from .settings import KernelParams, Status

__all__ = ["EulerStepper", "RK4Stepper"]


class _Augmented:
    """What both steppers share: the robot's Pinocchio handles, the kernel parameters, the failure's words."""

    jacobian = "augmented"

    def __init__(
        self, robot: Robot, params: KernelParams, D: np.ndarray, buf: Buffers, dt: float, times: np.ndarray | None
    ) -> None:
        import pinocchio as pin

        self.robot = robot
        self.params = params
        self.P = params.pack()
        self.D = D
        self.buf = buf
        self.dt = dt
        self.times = times
        self.work = np.zeros(L.WORK_SIZE)
        self.model, self.data, self.fid = robot.model, robot.data, robot.tool_id
        self.rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self.cfj, self.oMf = pin.computeFrameJacobian, robot.data.oMf
        self.sigma = 0.0  # sigma_min (bound) of the last step, for its failure's message
        self.last = buf.cap - 1

    def finished(self, k: int) -> bool:
        return k >= self.last

    def run(self, k: int, stop: int, times: np.ndarray | None = None) -> tuple[int, int]:
        return step_each(self, k, stop, times)  # type: ignore[arg-type]

    def reset(self) -> None:
        """Nothing to restart: the step holds no state besides its buffers."""

    def load(self, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike, q7: float, q7dot: float) -> bool:
        """The desired sample of the next online step into row 0 of ``D``; False when it is not finite."""
        D = self.D[0]
        D[L.D_P : L.D_P + 3] = p
        D[L.D_R : L.D_R + 9] = np.ravel(R)
        D[L.D_V : L.D_V + 3] = v
        D[L.D_W : L.D_W + 3] = w
        D[L.D_Q7] = q7
        D[L.D_Q7DOT] = q7dot
        return bool(np.all(np.isfinite(D)))

    def position(self, k: int) -> int:
        return k

    def failed_sample(self, status: Status, k: int) -> int:
        return k

    def _time(self, index: int) -> float:
        return float(self.times[index]) if self.times is not None else index * self.dt

    def describe(self, status: Status, index: int, k: int) -> Failure:
        buf = self.buf
        return self._failure(status, index, k, buf.Q[k + 1] if status.at_next_sample and k + 1 < buf.cap else buf.Q[k])

    def _failure(self, status: Status, index: int, k: int, q_bad: np.ndarray) -> Failure:
        return describe(
            status,
            index,
            self._time(index),
            self.params,
            self.robot.joint_names,
            sigma_min=self.sigma,
            error=self.buf.E[k],
            q_bad=q_bad,
        )


class EulerStepper(_Augmented):
    """Forward Euler (5.39) with the numba kernel (module docstring).

    Args:
        robot: The robot (7 joints, last prismatic).
        params: The kernel parameters (gains, limits, bounds, fallback).
        D: Packed desired rows (:func:`~robosculpt.ik._kernels.pack_desired`), one a sample (``D[k]`` at step k).
        buf: The buffers (``Q[0]`` = q_0); the run ends at its last row.
        dt: The step (s).
        times: The samples' times (s) for the failure's record, or None (index * dt).
    """

    integrator = "thesis"

    def step(self, k: int) -> int:
        b = self.buf
        J = self.cfj(self.model, self.data, b.Q[k], self.fid, self.rf)
        M = self.oMf[self.fid]
        status: int = K.euler_step(J, M.rotation, M.translation, k, self.dt, self.D, self.P, b.Q, b.QD, b.E, b.SIG, self.work)
        b.J[k] = J
        self.sigma = b.SIG[k]
        if status == L.STATUS_DLS:
            b.dls[k] = True
        return status


class RK4Stepper(_Augmented):
    """Classical Runge-Kutta 4 on (5.38) (module docstring); arguments as :class:`EulerStepper`, with ``D`` of
    2n - 1 rows (the desired state every dt/2) for buffers of n rows."""

    integrator = "accurate"

    def __init__(
        self, robot: Robot, params: KernelParams, D: np.ndarray, buf: Buffers, dt: float, times: np.ndarray | None
    ) -> None:
        super().__init__(robot, params, D, buf, dt, times)
        self.k1, self.k2, self.k3, self.k4 = (np.zeros(7) for _ in range(4))
        self.scratch = np.zeros(7)
        self.qs = np.zeros(7)
        self.stage_failed = False

    def _stage(self, q: np.ndarray, row: int, out: np.ndarray, err: np.ndarray) -> tuple[int, float, np.ndarray]:
        J = self.cfj(self.model, self.data, q, self.fid, self.rf)
        M = self.oMf[self.fid]
        status, sig = K.task_rate(J, M.rotation, M.translation, q, self.D[row], self.P, out, err, self.work)
        return status, sig, J

    def failed_sample(self, status: Status, k: int) -> int:
        """A singular intermediate stage stops the run at k+1 (q_{k+1} cannot be computed)."""
        return k + 1 if self.stage_failed and status is Status.SINGULAR else k

    def step(self, k: int) -> int:
        b, dt, params = self.buf, self.dt, self.params
        k1, k2, k3, k4, qs, scratch = self.k1, self.k2, self.k3, self.k4, self.qs, self.scratch
        Q = b.Q
        self.stage_failed = False
        status, sig, J = self._stage(Q[k], 2 * k, k1, b.E[k])
        b.J[k] = J
        b.QD[k] = k1
        self.sigma = sig
        ep, eo = np.linalg.norm(b.E[k, :3]), np.linalg.norm(b.E[k, 3:6])
        if status == L.STATUS_DLS:
            b.dls[k] = True
        elif status:
            return status
        if not (ep <= params.position_error_bound and eo <= params.orientation_error_bound):
            return L.STATUS_ERROR_BOUND
        if k >= self.last:
            return status
        qs[:] = Q[k] + 0.5 * dt * k1
        s2, g2, _ = self._stage(qs, 2 * k + 1, k2, scratch)
        qs[:] = Q[k] + 0.5 * dt * k2
        s3, g3, _ = self._stage(qs, 2 * k + 1, k3, scratch)
        qs[:] = Q[k] + dt * k3
        s4, g4, _ = self._stage(qs, 2 * k + 2, k4, scratch)
        bad = [(s, g) for s, g in ((s2, g2), (s3, g3), (s4, g4)) if s and s != L.STATUS_DLS]
        if bad:  # an intermediate stage between t_k and t_k+1 failed: q_k+1 cannot be computed
            self.stage_failed = True
            self.sigma = bad[0][1]
            return L.STATUS_NONFINITE_NEXT if bad[0][0] == L.STATUS_NONFINITE else bad[0][0]
        Q[k + 1] = Q[k] + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(Q[k + 1])):
            return L.STATUS_NONFINITE_NEXT
        if params.outside_limits(Q[k + 1]).size:
            return L.STATUS_JOINT_LIMIT
        return status

    def describe(self, status: Status, index: int, k: int) -> Failure:
        if self.stage_failed:  # the stage's sigma; the configuration kept is q_k
            return self._failure(status, index, k, self.buf.Q[k])
        return super().describe(status, index, k)
