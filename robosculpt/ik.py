"""Closed-loop inverse kinematics with the augmented Jacobian (chapter 5, appendix A).

* :func:`initial_configuration`: damped least squares on the 7-D augmented task
  (pose + q7) from a guess (default q_mid), optionally multi-start.
* :class:`OnlineIK`: holds q; :meth:`OnlineIK.step` takes one desired sample and
  returns the next q by (5.39). The batch integrators use the same kernel.
* :func:`solve` with ``integrator="thesis"``: forward Euler (5.39) over a
  sampled task, exactly as the thesis; ``integrator="accurate"``: classical
  Runge-Kutta 4 on qdot = f(t, q) of (5.38) with the continuous-time task
  (exact omega_d and q7dot_d).

Failure handling: the step stops at the first sample where sigma_min(J_aug)
< ``sigma_threshold`` (default :data:`SIGMA_THRESHOLD`), a value is
non-finite, q leaves the joint limits, or a task error exceeds its bound; the
result keeps the trajectory up to the last good sample and names the time and
cause. By default the matching :class:`~robosculpt.errors.RobosculptError` is
raised with the partial result attached as ``error.result``; pass
``on_failure="return"`` to get the result instead. ``fallback="dls"`` continues
through near-singularities with damped least squares, flagged per sample.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import _kernels as K
from ._validate import finite_number, finite_vector
from .clearance import prismatic_setpoint, prismatic_setpoint_rate
from .errors import (
    ConvergenceError,
    DivergenceError,
    InvalidInput,
    JointLimitViolation,
    RobosculptError,
    SingularConfiguration,
)
from .model import Q_MID, Robot
from .tasks import Task, TaskSpec

__all__ = [
    "Gains",
    "IKResult",
    "Failure",
    "OnlineIK",
    "StepResult",
    "initial_configuration",
    "solve",
    "solve_thesis",
    "solve_accurate",
    "SIGMA_THRESHOLD",
    "INTEGRATORS",
    "run_spec",
    "SpecRun",
]

#: sigma_min(J_aug) below this stops the integrator (or switches to DLS). J_aug
#: mixes m/rad (linear rows) and 1 (angular, prismatic rows); on Tasks 1 and 2
#: sigma_min stays above 0.03, and at q = 0 it is 0.
SIGMA_THRESHOLD = 1e-3
#: Default bounds on the task errors; past them the run is reported as diverging.
POSITION_ERROR_BOUND = 1e-3  # m
ORIENTATION_ERROR_BOUND = 1e-2  # rad
DLS_DAMPING = 1e-2
INTEGRATORS = ("thesis", "accurate")


@dataclass(frozen=True)
class Gains:
    """Diagonal gains of (5.36): K_p, K_o (1/s, 3 each) and K_q (1/s)."""

    position: np.ndarray = field(default_factory=lambda: np.ones(3))
    orientation: np.ndarray = field(default_factory=lambda: np.ones(3))
    prismatic: float = 1.0

    @classmethod
    def of(cls, kp=1.0, ko=1.0, kq=1.0) -> Gains:
        """Gains from scalars or 3-vectors (diagonals); all must be finite and >= 0."""

        def diag(v, name):
            arr = np.atleast_1d(np.asarray(v, dtype=float))
            if arr.shape == (1,):
                arr = np.repeat(arr, 3)
            arr = finite_vector(arr, name, 3)
            if np.any(arr < 0):
                raise InvalidInput("gains must not be negative", field=name, value=arr.tolist())
            return arr

        return cls(diag(kp, "gain_position"), diag(ko, "gain_orientation"), finite_number(kq, "gain_prismatic", nonneg=True))

    @classmethod
    def uniform(cls, k: float) -> Gains:
        return cls.of(k, k, k)


@dataclass(frozen=True)
class Failure:
    """Where and why a run stopped: kind, sample index, time (s) and message."""

    kind: str
    index: int
    time: float
    message: str


@dataclass(frozen=True)
class IKResult:
    """A joint trajectory and its diagnostics, one row per kept sample.

    Attributes:
        t: times (s), (N,).
        q: joint values (rad, m), (N, 7).
        qdot: joint rates of (5.38) at each sample, (N, 7).
        qddot: central finite difference of qdot (np.gradient), (N, 7).
        err_pos: e_p = p_d - p (m), (N, 3); err_ori: e_o of (A.27) (rad), (N, 3).
        err_pos_norm, err_ori_norm: their norms, (N,).
        err_prismatic: q7_d - q7 (m), (N,).
        sigma: singular values of J_aug, descending, (N, 7).
        manipulability: mu1 = prod(sigma) = |det J_aug|, (N,).
        condition: sigma_max / sigma_min, (N,).
        dls_active: samples where the DLS fallback was used, (N,).
        failure: None, or where and why the run stopped early.
        integrator, gains, rate: the settings of the run.
        step_time: median wall time of one integrator step (s).
        task: the task that was tracked.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_pos_norm: np.ndarray
    err_ori_norm: np.ndarray
    err_prismatic: np.ndarray
    sigma: np.ndarray
    manipulability: np.ndarray
    condition: np.ndarray
    dls_active: np.ndarray
    failure: Failure | None
    integrator: str
    gains: Gains
    rate: float
    step_time: float
    total_time: float
    task: Task

    @property
    def ok(self) -> bool:
        return self.failure is None

    @property
    def n(self) -> int:
        return self.t.shape[0]

    def max_errors(self) -> tuple[float, float, float]:
        """(max |e_p| m, max |e_o| rad, max |e_q| m) over the kept samples."""
        return (float(self.err_pos_norm.max()), float(self.err_ori_norm.max()), float(np.abs(self.err_prismatic).max()))

    def arrays(self) -> dict[str, np.ndarray]:
        """Named arrays of the ``robosculpt ik`` output file (task arrays prefixed ``task_`` where clashing)."""
        out = {
            "t": self.t,
            "q": self.q,
            "qdot": self.qdot,
            "qddot": self.qddot,
            "err_pos": self.err_pos,
            "err_ori": self.err_ori,
            "err_prismatic": self.err_prismatic,
            "sigma": self.sigma,
            "manipulability": self.manipulability,
            "condition": self.condition,
            "dls_active": self.dls_active,
        }
        for k, v in self.task.arrays().items():
            out[k if k not in out else f"task_{k}"] = v
        out["task_t"] = self.task.t
        out["gains"] = np.concatenate([self.gains.position, self.gains.orientation, [self.gains.prismatic]])
        out["integrator"] = np.array(self.integrator)
        out["step_time"] = np.array(self.step_time)  # task_name and the cone_* arrays come with the task's
        if self.failure is not None:
            out["failure_kind"] = np.array(self.failure.kind)
            out["failure_index"] = np.array(self.failure.index)
            out["failure_time"] = np.array(self.failure.time)
            out["failure_message"] = np.array(self.failure.message)
        return out

    def summary(self) -> dict:
        """Figures of the printed summary table."""
        ep, eo, eq = self.max_errors()
        k_ep = int(np.argmax(self.err_pos_norm))
        k_eo = int(np.argmax(self.err_ori_norm))
        return {
            "task": self.task.spec.name,
            "integrator": self.integrator,
            "rate_hz": self.rate,
            "samples": self.n,
            "max_err_pos_m": ep,
            "t_max_err_pos_s": float(self.t[k_ep]),
            "max_err_ori_rad": eo,
            "t_max_err_ori_s": float(self.t[k_eo]),
            "max_err_prismatic_m": eq,
            "q_min": self.q.min(axis=0),
            "q_max": self.q.max(axis=0),
            "max_abs_qdot": np.abs(self.qdot).max(axis=0),
            "max_abs_qddot": np.abs(self.qddot).max(axis=0),
            "min_sigma": float(self.sigma[:, -1].min()),
            "min_mu1": float(self.manipulability.min()),
            "step_time_us": self.step_time * 1e6,
            "total_time_s": self.total_time,
            "dls_samples": int(self.dls_active.sum()),
            "failure": None if self.failure is None else self.failure.message,
        }


_FAILURE_CLASS = {
    "singular": SingularConfiguration,
    "nonfinite": DivergenceError,
    "joint_limit": JointLimitViolation,
    "error_bound": DivergenceError,
}


def _failure_error(failure: Failure, result: IKResult) -> RobosculptError:
    cls = _FAILURE_CLASS.get(failure.kind, RobosculptError)
    err = cls(failure.message, time=failure.time, index=failure.index)
    err.result = result
    return err


def _params(
    robot: Robot,
    gains: Gains,
    sigma_threshold: float = SIGMA_THRESHOLD,
    position_error_bound: float = POSITION_ERROR_BOUND,
    orientation_error_bound: float = ORIENTATION_ERROR_BOUND,
    fallback: str | None = None,
    damping: float = DLS_DAMPING,
) -> np.ndarray:
    """The kernel parameter vector (layout in :mod:`robosculpt._kernels`)."""
    if robot.nq != 7 or not robot.is_prismatic[-1]:
        raise InvalidInput(
            "the augmented-Jacobian IK needs 7 joints, the last one prismatic", field="urdf", value=robot.nq, expected="7"
        )
    if fallback not in (None, "dls"):
        raise InvalidInput("unknown fallback", field="fallback", value=fallback, expected="None or 'dls'")
    P = np.zeros(K.P_SIZE)
    P[0:3] = gains.position
    P[3:6] = gains.orientation
    P[6] = gains.prismatic
    P[7:14] = robot.limits.lower
    P[14:21] = robot.limits.upper
    P[21] = finite_number(sigma_threshold, "sigma_threshold", nonneg=True)
    P[22] = finite_number(position_error_bound, "position_error_bound", positive=True)
    P[23] = finite_number(orientation_error_bound, "orientation_error_bound", positive=True)
    P[24] = finite_number(damping, "damping", positive=True)
    P[25] = 1.0 if fallback == "dls" else 0.0
    P[26] = 1e-9
    return P


_STATUS_KIND = {
    K.STATUS_SINGULAR: "singular",
    K.STATUS_NONFINITE: "nonfinite",
    K.STATUS_JOINT_LIMIT: "joint_limit",
    K.STATUS_ERROR_BOUND: "error_bound",
}


def _describe(
    status: int, k: int, t: np.ndarray, Q: np.ndarray, E: np.ndarray, SIG: np.ndarray, P: np.ndarray, robot: Robot
) -> Failure:
    """A Failure for kernel ``status`` at step k (the offending sample is k or k + 1)."""
    kind = _STATUS_KIND[status]
    if kind == "singular":
        msg = (
            f"J_aug is near-singular: sigma_min = {SIG[k]:.3g} < threshold {P[21]:.3g} "
            "(use fallback='dls' / --dls to continue with damped least squares)"
        )
        return Failure(kind, k, float(t[k]), msg)
    if kind == "error_bound":
        ep, eo = float(np.linalg.norm(E[k, :3])), float(np.linalg.norm(E[k, 3:6]))
        msg = (
            f"task error grew past its bound: |e_p| = {ep:.3g} m (bound {P[22]:.3g}), "
            f"|e_o| = {eo:.3g} rad (bound {P[23]:.3g}); the step is unstable or the pose unreachable"
        )
        return Failure(kind, k, float(t[k]), msg)
    k1 = min(k + 1, t.shape[0] - 1)
    if kind == "joint_limit":
        qn = Q[k1]
        bad = np.flatnonzero((qn < robot.limits.lower - P[26]) | (qn > robot.limits.upper + P[26]))
        j = int(bad[0]) if bad.size else 0
        msg = (
            f"joint {robot.joint_names[j]} leaves its limits: {qn[j]:.6g} outside "
            f"[{robot.limits.lower[j]:.6g}, {robot.limits.upper[j]:.6g}]"
        )
        return Failure(kind, k1, float(t[k1]), msg)
    return Failure(kind, k1, float(t[k1]), "a non-finite joint value or rate appeared")


def _warmup(robot: Robot) -> None:
    """Compile the kernels for the array layouts Pinocchio returns (see :func:`_kernels.warmup`)."""
    import pinocchio as pin

    q = 0.5 * (robot.limits.lower + robot.limits.upper)
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    M = robot.data.oMf[robot.tool_id]
    K.warmup(J, M.rotation, M.translation)


# --------------------------------------------------------------------------- initial configuration
def _pose_error(robot: Robot, q: np.ndarray, p_d, R_d, q7_d) -> np.ndarray:
    import pinocchio as pin

    T = robot.fk(q)
    e = np.empty(7)
    e[:3] = p_d - T[:3, 3]
    e[3:6] = pin.log3(R_d @ T[:3, :3].T)
    e[6] = q7_d - q[6]
    return e


def _dls_solve(robot: Robot, q0: np.ndarray, p_d, R_d, q7_d, tol: float, max_iter: int):
    q = np.array(q0, dtype=float)
    e = _pose_error(robot, q, p_d, R_d, q7_d)
    for it in range(max_iter):
        err = float(np.linalg.norm(e))
        if err < tol:
            return q, err, it
        Ja = robot.jacobian_augmented(q)
        lam2 = 1e-4 if err > 1e-4 else 1e-12
        dq = Ja.T @ np.linalg.solve(Ja @ Ja.T + lam2 * np.eye(7), e)
        norm = np.linalg.norm(dq)
        if norm > 0.5:
            dq *= 0.5 / norm
        q = q + dq
        q[6] = min(max(q[6], robot.limits.lower[6]), robot.limits.upper[6])
        e = _pose_error(robot, q, p_d, R_d, q7_d)
    return q, float(np.linalg.norm(e)), max_iter


@dataclass(frozen=True)
class InitialConfiguration:
    """Result of :func:`initial_configuration`: q, residual |e| and iterations."""

    q: np.ndarray
    residual: float
    iterations: int
    sigma_min: float
    starts: int


def initial_configuration(
    robot: Robot,
    task: Task,
    guess=None,
    *,
    tol: float = 1e-12,
    max_iter: int = 200,
    starts: int = 1,
    seed: int = 0,
) -> InitialConfiguration:
    """Configuration matching the task's first pose and q7_d (section 5.3).

    Damped least squares on the 7-D augmented task (pose error by the
    rotation logarithm, then the (A.27) error is ~0 too) from ``guess``
    (default q_mid of (6.3)) until |e| < ``tol``; revolute angles are wrapped
    into their limits and q7 is set to q7_d[0] exactly. With ``starts > 1``,
    also tries ``starts - 1`` seeded uniform guesses within the limits and
    keeps the converged solution with the largest sigma_min(J_aug).

    Raises:
        ConvergenceError: if no start converges (names the residual).
        JointLimitViolation: if the solution cannot be wrapped into the limits.
    """
    guess = Q_MID.copy() if guess is None else robot.check_q(guess, field="initial_guess")
    p_d, R_d, q7_d = task.p[0], task.R[0], float(task.q7[0])
    rng = np.random.default_rng(seed)
    guesses = [guess] + [rng.uniform(robot.limits.lower, robot.limits.upper) for _ in range(max(starts, 1) - 1)]
    best = None
    best_residual = np.inf
    for g in guesses:
        q, res, it = _dls_solve(robot, g, p_d, R_d, q7_d, tol, max_iter)
        best_residual = min(best_residual, res)
        if res >= tol:
            continue
        q = robot.wrap(q)
        q[6] = q7_d
        inside = np.all((q >= robot.limits.lower - 1e-12) & (q <= robot.limits.upper + 1e-12))
        if not inside:
            continue
        smin = float(np.linalg.svd(robot.jacobian_augmented(q), compute_uv=False)[-1])
        if best is None or smin > best.sigma_min:
            best = InitialConfiguration(q, res, it, smin, len(guesses))
    if best is None:
        raise ConvergenceError(
            f"the initial pose is not reached from the guess: residual {best_residual:.3g} > {tol:g} "
            f"after {max_iter} iterations from {len(guesses)} start(s) (try starts > 1, another guess, "
            "or move the cone into the workspace)",
            field="initial_configuration",
            time=0.0,
            index=0,
        )
    return best


# --------------------------------------------------------------------------- online stepping
@dataclass(frozen=True)
class StepResult:
    """Output of one :meth:`OnlineIK.step`: new q, the rate used, errors at the old q, status."""

    q: np.ndarray
    qdot: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_prismatic: float
    sigma_min_bound: float
    status: int


class OnlineIK:
    """Real-time stepping of (5.39): holds q; one desired sample in, next q out.

    All buffers are allocated once; a step calls Pinocchio once (FK + Jacobian)
    and the numba kernel once. The batch :func:`solve_thesis` uses the same
    kernel, so both give identical trajectories.

    Args:
        robot: The robot (7 joints, last prismatic).
        q0: Starting configuration.
        dt: Step (s).
        gains: :class:`Gains`.
        fallback, sigma_threshold, ...: as in :func:`solve`.
    """

    def __init__(
        self,
        robot: Robot,
        q0,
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
        self.P = _params(robot, self.gains, sigma_threshold, position_error_bound, orientation_error_bound, fallback, damping)
        self._Q = np.zeros((2, 7))
        self._Q[0] = robot.check_q(q0, within_limits=True, field="q0")
        self._QD = np.zeros((2, 7))
        self._E = np.zeros((2, 7))
        self._SIG = np.zeros(2)
        self._D = np.zeros((1, K.D_SIZE))
        self._work = np.zeros(128)
        self._cfj = pin.computeFrameJacobian
        self._args = (robot.model, robot.data)
        self._fid = robot.tool_id
        self._rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._oMf = robot.data.oMf
        _warmup(robot)

    @property
    def q(self) -> np.ndarray:
        """Current configuration (a copy)."""
        return self._Q[0].copy()

    def reset(self, q) -> None:
        self._Q[0] = self.robot.check_q(q, within_limits=True, field="q")

    def step(self, p_d, R_d, v_d, w_d, q7_d=None, q7dot_d=None, cone=None) -> StepResult:
        """Advance one step of (5.39) towards the desired sample.

        Args:
            p_d, R_d: desired tool position (m) and rotation.
            v_d, w_d: desired linear (m/s) and angular (rad/s) velocity, world axes.
            q7_d, q7dot_d: prismatic set-point (m) and rate (m/s); or
            cone: a :class:`~robosculpt.cavity.Cone` to derive them by (4.20) and its exact rate.

        Raises:
            SingularConfiguration, JointLimitViolation, DivergenceError: the step is refused and q kept.
        """
        D = self._D[0]
        D[0:3] = p_d
        D[3:12] = np.ravel(R_d)
        D[12:15] = v_d
        D[15:18] = w_d
        if q7_d is None:
            if cone is None:
                raise InvalidInput("give q7_d (and q7dot_d) or the cone to derive them", field="q7_d")
            z = np.asarray(R_d)[:, 2][None]
            p = np.asarray(p_d, dtype=float)[None]
            q7, _ = prismatic_setpoint(cone, p, z)
            q7_d = float(q7[0])
            q7dot_d = float(prismatic_setpoint_rate(cone, p, np.asarray(v_d, float)[None], z, np.asarray(w_d, float)[None])[0])
        D[18] = q7_d
        D[19] = 0.0 if q7dot_d is None else q7dot_d
        return self._advance()

    def _advance(self) -> StepResult:
        J = self._cfj(*self._args, self._Q[0], self._fid, self._rf)
        M = self._oMf[self._fid]
        status = K.euler_step(
            J, M.rotation, M.translation, 0, self.dt, self._D, self.P, self._Q, self._QD, self._E, self._SIG, self._work
        )
        E = self._E[0]
        if status not in (K.STATUS_OK, K.STATUS_DLS):
            t = np.array([0.0, self.dt])
            f = _describe(status, 0, t, self._Q, self._E, self._SIG, self.P, self.robot)
            raise _FAILURE_CLASS[f.kind](f.message)
        res = StepResult(
            self._Q[1].copy(), self._QD[0].copy(), E[:3].copy(), E[3:6].copy(), float(E[6]), float(self._SIG[0]), int(status)
        )
        self._Q[0] = self._Q[1]
        return res


# --------------------------------------------------------------------------- batch integrators
def _finish(
    robot: Robot,
    task: Task,
    integrator: str,
    gains: Gains,
    Q,
    QD,
    E,
    Jall,
    dls,
    n_kept: int,
    failure: Failure | None,
    step_times: np.ndarray,
    total: float,
) -> IKResult:
    n = n_kept
    t = task.t[:n]
    q, qdot, err = Q[:n].copy(), QD[:n].copy(), E[:n]
    if n >= 3:
        qddot = np.gradient(qdot, t, axis=0)
    elif n == 2:
        qddot = np.repeat((qdot[1:] - qdot[:1]) / (t[1] - t[0]), 2, axis=0)
    else:
        qddot = np.zeros_like(qdot)
    Ja = np.zeros((n, 7, 7))
    Ja[:, :6, :] = Jall[:n]
    Ja[:, 6, 6] = 1.0
    sigma = np.linalg.svd(Ja, compute_uv=False) if n else np.zeros((0, 7))
    mu1 = np.prod(sigma, axis=1)
    with np.errstate(divide="ignore"):
        cond = np.where(sigma[:, -1] > 0, sigma[:, 0] / np.where(sigma[:, -1] > 0, sigma[:, -1], 1.0), np.inf)
    return IKResult(
        t=t,
        q=q,
        qdot=qdot,
        qddot=qddot,
        err_pos=err[:, :3].copy(),
        err_ori=err[:, 3:6].copy(),
        err_pos_norm=np.linalg.norm(err[:, :3], axis=1),
        err_ori_norm=np.linalg.norm(err[:, 3:6], axis=1),
        err_prismatic=err[:, 6].copy(),
        sigma=sigma,
        manipulability=mu1,
        condition=cond,
        dls_active=dls[:n].copy(),
        failure=failure,
        integrator=integrator,
        gains=gains,
        rate=task.spec.rate,
        step_time=float(np.median(step_times)) if step_times.size else 0.0,
        total_time=total,
        task=task,
    )


def _raise_or_return(result: IKResult, on_failure: str) -> IKResult:
    if result.failure is not None and on_failure == "raise":
        raise _failure_error(result.failure, result)
    return result


def solve_thesis(
    robot: Robot,
    task: Task,
    q0=None,
    gains: Gains | None = None,
    *,
    on_failure: str = "raise",
    time_steps: bool = False,
    progress=None,
    **options,
) -> IKResult:
    """Forward-Euler integration of (5.39) over a sampled task, as in the thesis.

    Args:
        robot: The robot.
        task: The sampled task (uses v, w by (5.26), q7, q7dot forward difference).
        q0: Initial configuration; default :func:`initial_configuration` from q_mid.
        gains: :class:`Gains` (default unit gains; ``Gains.uniform(0)`` is open loop).
        on_failure: ``"raise"`` (error carries ``.result``) or ``"return"``.
        time_steps: Time every step (for the median step time); otherwise the
            median is the total loop time divided by the steps.
        progress: Optional callable ``progress(k, n)`` called every 1000 steps.
        **options: ``sigma_threshold``, ``fallback`` ("dls"), ``damping``,
            ``position_error_bound``, ``orientation_error_bound``.
    """
    import pinocchio as pin

    gains = gains or Gains()
    P = _params(robot, gains, **options)
    _warmup(robot)
    if q0 is None:
        q0 = initial_configuration(robot, task).q
    q0 = robot.check_q(q0, within_limits=True, field="q0")
    n = task.n
    D = K.pack_desired(task.p, task.R, task.v, task.w, task.q7, task.q7dot)
    Q = np.zeros((n, 7))
    QD = np.zeros((n, 7))
    E = np.zeros((n, 7))
    SIG = np.zeros(n)
    Jall = np.zeros((n, 6, 7))
    dls = np.zeros(n, dtype=bool)
    work = np.zeros(128)
    Q[0] = q0
    dt = task.dt
    model, data, fid = robot.model, robot.data, robot.tool_id
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    cfj, oMf, step = pin.computeFrameJacobian, data.oMf, K.euler_step
    failure = None
    kept = n
    times = np.zeros(n if time_steps else 0)
    clock = time.perf_counter
    t_start = clock()
    for k in range(n):
        if time_steps:
            t0 = clock()
        J = cfj(model, data, Q[k], fid, rf)
        M = oMf[fid]
        status = step(J, M.rotation, M.translation, k, dt, D, P, Q, QD, E, SIG, work)
        Jall[k] = J
        if time_steps:
            times[k] = clock() - t0
        if status:
            if status == K.STATUS_DLS:
                dls[k] = True
                continue
            failure = _describe(status, k, task.t, Q, E, SIG, P, robot)
            kept = k + 1 if status in (K.STATUS_JOINT_LIMIT, K.STATUS_NONFINITE) else k
            kept = max(kept, 1)
            break
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    total = clock() - t_start
    if not time_steps:
        times = np.array([total / max(kept, 1)])
    result = _finish(robot, task, "thesis", gains, Q, QD, E, Jall, dls, kept, failure, times, total)
    return _raise_or_return(result, on_failure)


def solve_accurate(
    robot: Robot, task: Task, q0=None, gains: Gains | None = None, *, on_failure: str = "raise", progress=None, **options
) -> IKResult:
    """Classical Runge-Kutta 4 on qdot = f(t, q) of (5.38) with the continuous-time task.

    The desired state at t_k, t_k + dt/2 and t_{k+1} comes from
    :meth:`TaskSpec.evaluate` (analytic p, v, R, exact omega_d and q7dot_d).
    Errors, rates and sigma are reported at the samples t_k.
    """
    import pinocchio as pin

    gains = gains or Gains()
    P = _params(robot, gains, **options)
    _warmup(robot)
    if q0 is None:
        q0 = initial_configuration(robot, task).q
    q0 = robot.check_q(q0, within_limits=True, field="q0")
    n = task.n
    dt = task.dt
    half = task.spec.evaluate(np.arange(2 * n - 1) * (0.5 * dt))
    D = K.pack_desired(half.p, half.R, half.v, half.w, half.q7, half.q7dot)
    Q = np.zeros((n, 7))
    QD = np.zeros((n, 7))
    E = np.zeros((n, 7))
    Jall = np.zeros((n, 6, 7))
    dls = np.zeros(n, dtype=bool)
    work = np.zeros(128)
    k1, k2, k3, k4 = (np.zeros(7) for _ in range(4))
    scratch = np.zeros(7)
    qs = np.zeros(7)
    Q[0] = q0
    model, data, fid = robot.model, robot.data, robot.tool_id
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    cfj, oMf, rate = pin.computeFrameJacobian, data.oMf, K.task_rate
    lower, upper = robot.limits.lower - 1e-9, robot.limits.upper + 1e-9
    failure = None
    kept = n
    t_start = time.perf_counter()

    def stage(q, row, out, err):
        J = cfj(model, data, q, fid, rf)
        M = oMf[fid]
        status, sig = rate(J, M.rotation, M.translation, q, D[row], P, out, err, work)
        return status, sig, J

    for k in range(n):
        status, sig, J = stage(Q[k], 2 * k, k1, E[k])
        Jall[k] = J
        QD[k] = k1
        ep, eo = np.linalg.norm(E[k, :3]), np.linalg.norm(E[k, 3:6])
        if status == K.STATUS_DLS:
            dls[k] = True
        elif status:
            failure = _describe(status, k, task.t, Q, E, np.full(n, sig), P, robot)
            kept = max(k, 1)
            break
        if not (ep <= P[22] and eo <= P[23]):
            failure = _describe(K.STATUS_ERROR_BOUND, k, task.t, Q, E, np.zeros(n), P, robot)
            kept = max(k, 1)
            break
        if k + 1 == n:
            break
        qs[:] = Q[k] + 0.5 * dt * k1
        s2, _, _ = stage(qs, 2 * k + 1, k2, scratch)
        qs[:] = Q[k] + 0.5 * dt * k2
        s3, _, _ = stage(qs, 2 * k + 1, k3, scratch)
        qs[:] = Q[k] + dt * k3
        s4, _, _ = stage(qs, 2 * k + 2, k4, scratch)
        Q[k + 1] = Q[k] + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(Q[k + 1])):
            failure = _describe(K.STATUS_NONFINITE, k, task.t, Q, E, np.zeros(n), P, robot)
            kept = k + 1
            break
        if np.any((Q[k + 1] < lower) | (Q[k + 1] > upper)):
            failure = _describe(K.STATUS_JOINT_LIMIT, k, task.t, Q, E, np.zeros(n), P, robot)
            kept = k + 1
            break
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    total = time.perf_counter() - t_start
    times = np.array([total / max(kept, 1)])
    result = _finish(robot, task, "accurate", gains, Q, QD, E, Jall, dls, kept, failure, times, total)
    return _raise_or_return(result, on_failure)


def solve(
    robot: Robot, task: Task | TaskSpec, q0=None, gains: Gains | None = None, *, integrator: str = "thesis", **kwargs
) -> IKResult:
    """Track a task with the thesis (Euler) or the accurate (RK4) integrator; see the module docstring."""
    if integrator not in INTEGRATORS:
        raise InvalidInput("unknown integrator", field="integrator", value=integrator, expected=" or ".join(INTEGRATORS))
    if isinstance(task, TaskSpec):
        task = task.sample()
    fn = solve_thesis if integrator == "thesis" else solve_accurate
    return fn(robot, task, q0, gains, **kwargs)


def gains_from_task(spec: TaskSpec) -> Gains:
    """Gains of a task file's ``[ik]`` table (default 1)."""
    ik = spec.ik
    return Gains.of(ik.get("gain_position", 1.0), ik.get("gain_orientation", 1.0), ik.get("gain_prismatic", 1.0))


def with_rate(spec: TaskSpec, rate: float) -> TaskSpec:
    """The same task sampled at another rate (Hz)."""
    return replace(spec, rate=finite_number(rate, "rate", positive=True))


@dataclass(frozen=True)
class SpecRun:
    """What :func:`run_spec` did: the initial configuration and the IK result."""

    initial: InitialConfiguration
    result: IKResult


def run_spec(
    robot: Robot,
    spec: TaskSpec,
    *,
    integrator: str | None = None,
    gains: Gains | None = None,
    guess=None,
    starts: int = 1,
    fallback: str | None = None,
    progress=None,
) -> SpecRun:
    """A task file end to end: sample, initial configuration (section 5.3), then :func:`solve`.

    Settings left as None come from the task's ``[ik]`` table (``integrator``,
    the three gains, ``initial_guess``), else the defaults (thesis integrator, K = 1,
    q_mid). A run that stops early is returned (``result.failure``), not raised.
    """
    integrator = integrator or spec.ik.get("integrator", "thesis")
    if integrator not in INTEGRATORS:
        raise InvalidInput("unknown integrator", field="integrator", value=integrator, expected=" or ".join(INTEGRATORS))
    gains = gains if gains is not None else gains_from_task(spec)
    task = spec.sample()
    guess = guess if guess is not None else spec.ik.get("initial_guess")
    init = initial_configuration(robot, task, guess, starts=starts)
    result = solve(robot, task, init.q, gains, integrator=integrator, on_failure="return", fallback=fallback, progress=progress)
    return SpecRun(init, result)
