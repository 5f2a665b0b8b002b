"""Numba kernels of the IK step (5.38)-(5.39): everything after Pinocchio's FK + Jacobian.

The hot loop of :mod:`robosculpt.ik` calls Pinocchio for the tool pose and the
geometric Jacobian, then one kernel here. The kernel exploits J_aug's last row
e_7^T (5.31): q7_dot is read off the last task row, and the remaining 6x6 block
is solved by Gauss-Jordan elimination with partial pivoting, which also gives
the inverse and hence a cheap lower bound on sigma_min(J_aug)
(sigma_min >= 1 / ||J_aug^-1||_F); only when that bound falls below the
threshold is the exact SVD computed. No allocation happens on the regular path.

The packed desired rows ``D`` and parameters ``P`` and the status codes are laid
out in :mod:`robosculpt.ik._layout`; every index below is one of its names.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._layout import (
    D_P,
    D_Q7,
    D_Q7DOT,
    D_R,
    D_SIZE,
    D_V,
    D_W,
    P_DLS_DAMPING,
    P_DLS_ENABLED,
    P_KO,
    P_KP,
    P_KQ,
    P_LIMIT_TOLERANCE,
    P_LOWER,
    P_ORIENTATION_BOUND,
    P_POSITION_BOUND,
    P_SIGMA_THRESHOLD,
    P_SIZE,
    P_UPPER,
    STATUS_DLS,
    STATUS_ERROR_BOUND,
    STATUS_JOINT_LIMIT,
    STATUS_NONFINITE,
    STATUS_NONFINITE_NEXT,
    STATUS_OK,
    STATUS_SINGULAR,
    WORK_SIZE,
)


@njit(cache=True, fastmath=False)
def _gauss_jordan6(A: np.ndarray, b: np.ndarray, inv: np.ndarray, x: np.ndarray) -> float:
    """Solve A x = b (6x6) and form inv = A^-1 in place; A and b are overwritten. Returns min |pivot|."""
    for i in range(6):
        for j in range(6):
            inv[i, j] = 1.0 if i == j else 0.0
    min_piv = np.inf
    for c in range(6):
        p = c
        best = abs(A[c, c])
        for r in range(c + 1, 6):
            if abs(A[r, c]) > best:
                best = abs(A[r, c])
                p = r
        if best < min_piv:
            min_piv = best
        if best == 0.0:
            return 0.0
        if p != c:
            for j in range(6):
                A[c, j], A[p, j] = A[p, j], A[c, j]
                inv[c, j], inv[p, j] = inv[p, j], inv[c, j]
            b[c], b[p] = b[p], b[c]
        d = 1.0 / A[c, c]
        for j in range(6):
            A[c, j] *= d
            inv[c, j] *= d
        b[c] *= d
        for r in range(6):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(6):
                        A[r, j] -= f * A[c, j]
                        inv[r, j] -= f * inv[c, j]
                    b[r] -= f * b[c]
    for i in range(6):
        x[i] = b[i]
    return min_piv


@njit(cache=True)
def _solve3(M: np.ndarray, y: np.ndarray, out: np.ndarray) -> float:
    """Solve the 3x3 system M out = y by Cramer's rule (L of (5.21) is well conditioned near R_e = R_d)."""
    a, b_, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, f = M[1, 0], M[1, 1], M[1, 2]
    g, h, i = M[2, 0], M[2, 1], M[2, 2]
    A = e * i - f * h
    B = -(d * i - f * g)
    C = d * h - e * g
    det = a * A + b_ * B + c * C
    inv = 1.0 / det
    out[0] = (A * y[0] + (c * h - b_ * i) * y[1] + (b_ * f - c * e) * y[2]) * inv
    out[1] = (B * y[0] + (a * i - c * g) * y[1] + (c * d - a * f) * y[2]) * inv
    out[2] = (C * y[0] + (b_ * g - a * h) * y[1] + (a * e - b_ * d) * y[2]) * inv
    return det


@njit(cache=True)
def task_rate(
    J: np.ndarray,
    Re: np.ndarray,
    pe: np.ndarray,
    q: np.ndarray,
    drow: np.ndarray,
    P: np.ndarray,
    qdot: np.ndarray,
    err: np.ndarray,
    work: np.ndarray,
) -> tuple[int, float]:
    """Closed-loop joint rate (5.38) at one configuration.

    Args:
        J: 6x7 geometric Jacobian of the tool (linear rows first, world axes).
        Re, pe: current tool rotation (3x3) and position (3).
        q: current joint vector (7).
        drow: desired row (D_SIZE), layout in :mod:`robosculpt.ik._layout`.
        P: parameters (P_SIZE).
        qdot: output joint rate (7).
        err: output errors (7): e_p (3), e_o (3) by (A.27), e_q.
        work: scratch (>= 128 floats).

    Returns:
        (status, sigma_lower_bound): status is STATUS_OK, STATUS_SINGULAR,
        STATUS_DLS (DLS used) or STATUS_NONFINITE; on SINGULAR and NONFINITE the
        rate is set to 0, so no non-finite value leaves the kernel.
    """
    # ---- errors (5.12), (A.27), (5.27)
    for i in range(3):
        err[i] = drow[D_P + i] - pe[i]
    # e_o = 1/2 sum_j (Re[:, j] x Rd[:, j]); Rd[r, c] = drow[D_R + 3 r + c]
    eo0 = 0.0
    eo1 = 0.0
    eo2 = 0.0
    for j in range(3):
        a0, a1, a2 = Re[0, j], Re[1, j], Re[2, j]
        b0, b1, b2 = drow[D_R + j], drow[D_R + 3 + j], drow[D_R + 6 + j]
        eo0 += a1 * b2 - a2 * b1
        eo1 += a2 * b0 - a0 * b2
        eo2 += a0 * b1 - a1 * b0
    err[3] = 0.5 * eo0
    err[4] = 0.5 * eo1
    err[5] = 0.5 * eo2
    err[6] = drow[D_Q7] - q[6]

    # ---- L (5.21) = 1/2 (trace(Rd^T Re) I - Re Rd^T)
    L = work[0:9].reshape((3, 3))
    tr = 0.0
    for r in range(3):
        for c in range(3):
            tr += drow[D_R + 3 * r + c] * Re[r, c]
    for r in range(3):
        for c in range(3):
            s = 0.0
            for k in range(3):
                s += Re[r, k] * drow[D_R + 3 * c + k]
            L[r, c] = -0.5 * s
        L[r, r] += 0.5 * tr
    # y = L^T omega_d + Ko e_o
    y = work[9:12]
    for c in range(3):
        s = 0.0
        for r in range(3):
            s += L[r, c] * drow[D_W + r]
        y[c] = s + P[P_KO + c] * err[3 + c]
    rhs = work[12:19]
    rho = work[19:22]
    _solve3(L, y, rho)
    for i in range(3):
        rhs[i] = drow[D_V + i] + P[P_KP + i] * err[i]
        rhs[3 + i] = rho[i]
    rhs[6] = drow[D_Q7DOT] + P[P_KQ] * err[6]

    # ---- J_aug qdot = rhs with J_aug's last row e_7^T
    A = work[22:58].reshape((6, 6))
    b = work[58:64]
    inv = work[64:100].reshape((6, 6))
    x = work[100:106]
    for i in range(6):
        for j in range(6):
            A[i, j] = J[i, j]
        b[i] = rhs[i] - J[i, 6] * rhs[6]
    min_piv = _gauss_jordan6(A, b, inv, x)
    status = STATUS_OK
    sigma_lb = 0.0
    if min_piv > 0.0:
        # ||J_aug^-1||_F^2 = ||A^-1||_F^2 + ||A^-1 j7||^2 + 1
        fro = 1.0
        for i in range(6):
            s = 0.0
            for j in range(6):
                fro += inv[i, j] * inv[i, j]
                s += inv[i, j] * J[j, 6]
            fro += s * s
        sigma_lb = 1.0 / np.sqrt(fro)
    if not (sigma_lb >= P[P_SIGMA_THRESHOLD]):
        sigma_min = exact_sigma_min(J)
        if sigma_min < P[P_SIGMA_THRESHOLD]:
            if P[P_DLS_ENABLED] > 0.0:
                _dls(J, rhs, P[P_DLS_DAMPING], qdot)
                status = STATUS_DLS
            else:
                status = STATUS_SINGULAR
                for i in range(7):
                    qdot[i] = 0.0
            sigma_lb = sigma_min
            return status, sigma_lb
        sigma_lb = sigma_min
    for i in range(6):
        qdot[i] = x[i]
    qdot[6] = rhs[6]
    for i in range(7):
        if not np.isfinite(qdot[i]):
            for j in range(7):
                qdot[j] = 0.0
            return STATUS_NONFINITE, sigma_lb
    return status, sigma_lb


@njit(cache=True)
def _augmented(J: np.ndarray) -> np.ndarray:
    """J_aug = [J; e_7^T] (5.32) as a new 7x7 array: the kernels' one J_aug builder."""
    Ja = np.zeros((7, 7))
    for i in range(6):
        for j in range(7):
            Ja[i, j] = J[i, j]
    Ja[6, 6] = 1.0
    return Ja


@njit(cache=True)
def exact_sigma_min(J: np.ndarray) -> float:
    """Smallest singular value of J_aug = [J; e_7^T] (LAPACK SVD)."""
    Ja = _augmented(J)
    if not np.all(np.isfinite(Ja)):
        return 0.0
    _, s, _ = np.linalg.svd(Ja)
    return s[-1]


@njit(cache=True)
def _dls(J: np.ndarray, rhs: np.ndarray, damping: float, qdot: np.ndarray) -> None:
    """Damped least squares: qdot = J_aug^T (J_aug J_aug^T + damping^2 I)^-1 rhs."""
    Ja = _augmented(J)
    M = Ja @ Ja.T + damping * damping * np.eye(7)
    z = np.linalg.solve(M, rhs)
    out = Ja.T @ z
    for i in range(7):
        qdot[i] = out[i]


@njit(cache=True)
def euler_step(
    J: np.ndarray,
    Re: np.ndarray,
    pe: np.ndarray,
    k: int,
    dt: float,
    D: np.ndarray,
    P: np.ndarray,
    Q: np.ndarray,
    QD: np.ndarray,
    E: np.ndarray,
    SIG: np.ndarray,
    work: np.ndarray,
) -> int:
    """One step of (5.39): q_{k+1} = q_k + qdot_k dt, writing row k of QD, E, SIG and row k+1 of Q.

    Returns the status code; on STATUS_OK or STATUS_DLS, also checks the errors
    against their bounds (STATUS_ERROR_BOUND, about sample k) and the new q
    (STATUS_NONFINITE_NEXT, STATUS_JOINT_LIMIT: about sample k + 1).
    """
    q = Q[k]
    qdot = QD[k]
    err = E[k]
    status, sig = task_rate(J, Re, pe, q, D[k], P, qdot, err, work)
    SIG[k] = sig
    if status == STATUS_SINGULAR or status == STATUS_NONFINITE:
        return status
    ep = np.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    eo = np.sqrt(err[3] * err[3] + err[4] * err[4] + err[5] * err[5])
    if not (ep <= P[P_POSITION_BOUND] and eo <= P[P_ORIENTATION_BOUND]):
        return STATUS_ERROR_BOUND
    if status != STATUS_OK and status != STATUS_DLS:
        return status
    if k + 1 < Q.shape[0]:
        qn = Q[k + 1]
        for i in range(7):
            qn[i] = q[i] + qdot[i] * dt
            if not np.isfinite(qn[i]):
                return STATUS_NONFINITE_NEXT
        tol = P[P_LIMIT_TOLERANCE]
        for i in range(7):
            if qn[i] < P[P_LOWER + i] - tol or qn[i] > P[P_UPPER + i] + tol:
                return STATUS_JOINT_LIMIT
    return status


def pack_desired(p: np.ndarray, R: np.ndarray, v: np.ndarray, w: np.ndarray, q7: np.ndarray, q7dot: np.ndarray) -> np.ndarray:
    """Pack desired arrays into the (N, 20) row layout of the kernels."""
    n = p.shape[0]
    D = np.empty((n, D_SIZE))
    D[:, D_P : D_P + 3] = p
    D[:, D_R : D_R + 9] = np.asarray(R).reshape(n, 9)
    D[:, D_V : D_V + 3] = v
    D[:, D_W : D_W + 3] = w
    D[:, D_Q7] = q7
    D[:, D_Q7DOT] = q7dot
    return D


#: Argument layouts (C-contiguity of J, R, p) the kernels were compiled for in this process.
_WARM: set[tuple[bool, bool, bool]] = set()


def warmup(J: np.ndarray, Re: np.ndarray, pe: np.ndarray) -> None:
    """Compile (or load from cache) the kernels for these argument layouts, outside any timed loop.

    Pass arrays as Pinocchio returns them (J from ``computeFrameJacobian``, the
    tool's ``rotation`` and ``translation``): numba specialises on memory
    layout, and a layout first seen inside the loop would compile there.
    """
    key = (J.flags.c_contiguous, Re.flags.c_contiguous, pe.flags.c_contiguous)
    if key in _WARM:
        return
    D = np.zeros((1, D_SIZE))
    D[0, D_R] = D[0, D_R + 4] = D[0, D_R + 8] = 1.0
    P = np.zeros(P_SIZE)
    P[P_UPPER : P_UPPER + 7] = 1.0
    P[P_LOWER : P_LOWER + 7] = -1.0
    P[P_POSITION_BOUND] = P[P_ORIENTATION_BOUND] = 1.0
    P[P_SIGMA_THRESHOLD] = 1e-3
    Q, QD, E = np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((2, 7))
    euler_step(J, Re, pe, 0, 0.001, D, P, Q, QD, E, np.zeros(2), np.zeros(WORK_SIZE))
    task_rate(J, Re, pe, Q[0], D[0], P, QD[0], E[0], np.zeros(WORK_SIZE))
    _WARM.add(key)
