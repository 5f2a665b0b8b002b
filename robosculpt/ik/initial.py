"""The initial configuration (section 5.3): the first desired pose and q7_d, reached by damped least squares."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConvergenceError
from ..model.robot import Robot
from ..task.arrays import Task
from .settings import check_robot_and_task, require_augmented

__all__ = ["InitialConfiguration", "initial_configuration"]


def _pose_error(robot: Robot, q: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, q7_d: float) -> np.ndarray:
    import pinocchio as pin

    T = robot.fk(q)
    e = np.empty(7)
    e[:3] = p_d - T[:3, 3]
    e[3:6] = pin.log3(R_d @ T[:3, :3].T)
    e[6] = q7_d - q[6]
    return e


def _dls_solve(
    robot: Robot, q0: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, q7_d: float, tol: float, max_iter: int
) -> tuple[np.ndarray, float, int]:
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
    guess: ArrayLike | None = None,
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
    check_robot_and_task(robot, task)
    require_augmented(robot)
    guess = robot.q_mid if guess is None else robot.check_q(guess, field="initial_guess")
    p_d, R_d, q7_d = task.p[0], task.R[0], float(task.q7[0])
    rng = np.random.default_rng(seed)
    lo = np.where(robot.is_prismatic, robot.limits.lower, np.maximum(robot.limits.lower, -np.pi))
    hi = np.where(robot.is_prismatic, robot.limits.upper, np.minimum(robot.limits.upper, np.pi))
    guesses = [guess] + [rng.uniform(lo, hi) for _ in range(max(starts, 1) - 1)]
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
