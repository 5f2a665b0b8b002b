"""The task rows of the constrained step: what the tool must do, as A qdot = alpha ff + fb.

With the tool pose (p, R_e), the desired (p_d, R_d, pdot_d, omega_d) and the gains of (5.36):

* ``full`` (the thesis's pose): linear rows J_v qdot = alpha pdot_d + K_p e_p (5.35) and angular
  rows J_w qdot = alpha L^-1 L^T omega_d + L^-1 K_o e_o, with e_o of (A.27) and L of (5.21)
  (the angular part of (5.38));
* ``axis`` (the burr spins, section 4.1.3: its self-rotation is free): the linear rows, and the two
  components of the angular rate across the tool axis, [x_e y_e]^T J_w qdot = [x_e y_e]^T
  (alpha omega_d + K_o e_z) with the axis misalignment e_z = z_e x z_d (|e_z| = sin of the angle);
* ``position``: the linear rows only.

alpha in [0, 1] scales the feed-forward (the path's speed); the feedback is not scaled.

The objective is a list of :class:`Term` (as the constraints are a list of
:class:`~robosculpt.ik.qp.constraints.Constraint`): :class:`Tracking` (the rows above), :class:`PrismaticSetpoint`
(the equality clearance), :class:`Posture` and :class:`PathSpeed`, each adding its part of (H, f).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...model.rotations import orientation_error_matrix_L

__all__ = ["TaskRows", "task_rows", "ObjectiveState", "Term", "Tracking", "PrismaticSetpoint", "Posture", "PathSpeed"]


class TaskRows(NamedTuple):
    """A (m x N), the feed-forward ff (m) scaled by alpha, the feedback fb (m), and the errors."""

    A: np.ndarray
    ff: np.ndarray
    fb: np.ndarray
    err_pos: np.ndarray
    err_ori: np.ndarray
    err_axis: float


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numpy's cross costs some 40 us of dispatch; this, 1 us)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def task_rows(
    rows: str,
    J: np.ndarray,
    R_e: np.ndarray,
    p_e: np.ndarray,
    p_d: np.ndarray,
    R_d: np.ndarray,
    v_d: np.ndarray,
    w_d: np.ndarray,
    kp: np.ndarray,
    ko: np.ndarray,
) -> TaskRows:
    """The rows of the module docstring at one configuration (J: 6xN, linear rows first, world axes)."""
    e_p = p_d - p_e
    e_o = 0.5 * (_cross(R_e[:, 0], R_d[:, 0]) + _cross(R_e[:, 1], R_d[:, 1]) + _cross(R_e[:, 2], R_d[:, 2]))
    z_e, z_d = R_e[:, 2], R_d[:, 2]
    e_z = _cross(z_e, z_d)
    err_axis = float(np.arctan2(np.linalg.norm(e_z), float(z_e @ z_d)))
    if rows == "position":
        return TaskRows(J[:3], v_d, kp * e_p, e_p, e_o, err_axis)
    if rows == "axis":
        P = R_e[:, :2].T
        A = np.vstack([J[:3], P @ J[3:]])
        return TaskRows(A, np.concatenate([v_d, P @ w_d]), np.concatenate([kp * e_p, P @ (ko * e_z)]), e_p, e_o, err_axis)
    L = orientation_error_matrix_L(R_e, R_d)
    ff_w = np.linalg.solve(L, L.T @ w_d)
    fb_w = np.linalg.solve(L, ko * e_o)
    return TaskRows(J, np.concatenate([v_d, ff_w]), np.concatenate([kp * e_p, fb_w]), e_p, e_o, err_axis)


class ObjectiveState(NamedTuple):
    """What the objective's terms read at one step: q and the posture's q_ref (N,), the task rows, the
    desired prismatic set-point q7_d (m) and its rate (m/s)."""

    q: np.ndarray
    q_ref: np.ndarray
    rows: TaskRows
    q7: float
    q7dot: float


class Term(ABC):
    """One part of the step's objective 1/2 x^T H x + f^T x over x = (qdot, alpha), as Pink's and mink's tasks:
    :meth:`add` adds its (H, f) in place. A new objective (stiffness along the tool axis, a preferred tilt)
    is a new subclass; the built-in ones below are also assembled in compiled code
    (:func:`robosculpt.ik.qp.kernels.assemble`), any other is added after it in Python."""

    @abstractmethod
    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        """Add this term's part to H ((N+1)x(N+1)) and f (N+1) in place."""

    def objective(self, s: ObjectiveState) -> tuple[np.ndarray, np.ndarray]:
        """This term's part alone: (H, f)."""
        nx = s.q.shape[0] + 1
        H, f = np.zeros((nx, nx)), np.zeros(nx)
        self.add(s, H, f)
        return H, f


@dataclass(frozen=True)
class Tracking(Term):
    """``weight |A qdot - alpha ff - fb|^2``: follow the task rows (the path)."""

    weight: float = 1.0

    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        A = np.hstack([s.rows.A, -s.rows.ff[:, None]])
        H += self.weight * (A.T @ A)
        f -= self.weight * (A.T @ s.rows.fb)


@dataclass(frozen=True)
class PrismaticSetpoint(Term):
    """``weight (qdot_N - alpha q7dot_d - gain e_q)^2``, e_q = q7_d - q_N: the equality clearance row (4.20)."""

    weight: float
    gain: float

    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        n = s.q.shape[0]
        a = np.zeros(n + 1)
        a[n - 1], a[n] = 1.0, -s.q7dot
        H += self.weight * np.outer(a, a)
        f -= self.weight * a * (self.gain * (s.q7 - s.q[-1]))


@dataclass(frozen=True)
class Posture(Term):
    """``weight |qdot - gain (q_ref - q)|^2``: resolves the redundancy (gain in 1/s)."""

    weight: float
    gain: float

    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        n = s.q.shape[0]
        H[:n, :n] += self.weight * np.eye(n)
        f[:n] -= self.weight * self.gain * (s.q_ref - s.q)


@dataclass(frozen=True)
class PathSpeed(Term):
    """``weight (alpha - 1)^2``: full speed unless a constraint forbids it."""

    weight: float

    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        H[-1, -1] += self.weight
        f[-1] -= self.weight
