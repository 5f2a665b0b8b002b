"""Numba kernels of the constrained step's geometry: placements, point Jacobians, the task rows.

Used by :mod:`robosculpt.ik.qp.kernels`. ``P`` holds Pinocchio's joint placements as
:class:`~robosculpt.ik.qp.placements.JointPlacements` reads them (per joint, the rotation column-major,
then the translation, m); ``Jw`` the joint Jacobians in Pinocchio's WORLD convention (6xN).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pose", "point_row", "solve3", "task_rows"]


@njit(cache=True, nogil=True, inline="always")
def pose(P: np.ndarray, j: int, Rl: np.ndarray, tl: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
    """R, t = oMi[j] * (Rl, tl); P[j] holds oMi[j] as 9 column-major rotation entries then the translation."""
    for a in range(3):
        s = P[j, 9 + a]
        for b in range(3):
            s += P[j, a + 3 * b] * tl[b]
        t[a] = s
        for c in range(3):
            v = 0.0
            for b in range(3):
                v += P[j, a + 3 * b] * Rl[b, c]
            R[a, c] = v


@njit(cache=True, nogil=True)
def point_row(Jw: np.ndarray, sup: np.ndarray, j: int, p: np.ndarray, nrm: np.ndarray, sign: float, out: np.ndarray) -> None:
    """out += sign * nrm^T J(p), J(p) the 3xN linear Jacobian of world point p on the body of joint j."""
    n = Jw.shape[1]
    for c in range(n):
        if sup[j, c]:
            vx = Jw[0, c] + Jw[4, c] * p[2] - Jw[5, c] * p[1]
            vy = Jw[1, c] + Jw[5, c] * p[0] - Jw[3, c] * p[2]
            vz = Jw[2, c] + Jw[3, c] * p[1] - Jw[4, c] * p[0]
            out[c] += sign * (nrm[0] * vx + nrm[1] * vy + nrm[2] * vz)


@njit(cache=True, nogil=True)
def solve3(L: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x = L^-1 b (3x3, Gaussian elimination with partial pivoting)."""
    M = L.copy()
    y = b.copy()
    for c in range(3):
        p = c
        for r in range(c + 1, 3):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if p != c:
            for k in range(3):
                M[c, k], M[p, k] = M[p, k], M[c, k]
            y[c], y[p] = y[p], y[c]
        for r in range(c + 1, 3):
            m = M[r, c] / M[c, c]
            for k in range(c, 3):
                M[r, k] -= m * M[c, k]
            y[r] -= m * y[c]
    for c in range(2, -1, -1):
        s = y[c]
        for k in range(c + 1, 3):
            s -= M[c, k] * x[k]
        x[c] = s / M[c, c]


@njit(cache=True, nogil=True)
def task_rows(
    mode: int,
    Jt: np.ndarray,
    Re: np.ndarray,
    pe: np.ndarray,
    pd: np.ndarray,
    Rd: np.ndarray,
    vd: np.ndarray,
    wd: np.ndarray,
    kp: np.ndarray,
    ko: np.ndarray,
    A: np.ndarray,
    ff: np.ndarray,
    fb: np.ndarray,
    err: np.ndarray,
) -> int:
    """The task rows (:func:`robosculpt.ik.qp.terms.task_rows`) into A, ff, fb; err = (e_p, e_o, err_axis). Returns m."""
    n = Jt.shape[1]
    ep = np.empty(3)
    eo = np.zeros(3)
    for a in range(3):
        ep[a] = pd[a] - pe[a]
    for c in range(3):
        eo[0] += 0.5 * (Re[1, c] * Rd[2, c] - Re[2, c] * Rd[1, c])
        eo[1] += 0.5 * (Re[2, c] * Rd[0, c] - Re[0, c] * Rd[2, c])
        eo[2] += 0.5 * (Re[0, c] * Rd[1, c] - Re[1, c] * Rd[0, c])
    ez = np.empty(3)
    ez[0] = Re[1, 2] * Rd[2, 2] - Re[2, 2] * Rd[1, 2]
    ez[1] = Re[2, 2] * Rd[0, 2] - Re[0, 2] * Rd[2, 2]
    ez[2] = Re[0, 2] * Rd[1, 2] - Re[1, 2] * Rd[0, 2]
    dot = Re[0, 2] * Rd[0, 2] + Re[1, 2] * Rd[1, 2] + Re[2, 2] * Rd[2, 2]
    err[6] = np.arctan2(np.sqrt(ez[0] ** 2 + ez[1] ** 2 + ez[2] ** 2), dot)
    for a in range(3):
        err[a], err[3 + a] = ep[a], eo[a]
        ff[a], fb[a] = vd[a], kp[a] * ep[a]
        for c in range(n):
            A[a, c] = Jt[a, c]
    if mode == 2:
        return 3
    if mode == 1:
        for r in range(2):  # [x_e y_e]^T of the angular rows
            ff[3 + r] = Re[0, r] * wd[0] + Re[1, r] * wd[1] + Re[2, r] * wd[2]
            fb[3 + r] = Re[0, r] * ko[0] * ez[0] + Re[1, r] * ko[1] * ez[1] + Re[2, r] * ko[2] * ez[2]
            for c in range(n):
                A[3 + r, c] = Re[0, r] * Jt[3, c] + Re[1, r] * Jt[4, c] + Re[2, r] * Jt[5, c]
        return 5
    L = np.empty((3, 3))  # (5.21): 1/2 (trace(R_d^T R_e) I - R_e R_d^T)
    tr = 0.0
    for a in range(3):
        for b in range(3):
            tr += Rd[b, a] * Re[b, a]
    for a in range(3):
        for b in range(3):
            v = 0.0
            for c in range(3):
                v += Re[a, c] * Rd[b, c]
            L[a, b] = 0.5 * ((tr if a == b else 0.0) - v)
    Ltw = np.empty(3)
    koe = np.empty(3)
    for a in range(3):
        Ltw[a] = L[0, a] * wd[0] + L[1, a] * wd[1] + L[2, a] * wd[2]
        koe[a] = ko[a] * eo[a]
    x = np.empty(3)
    solve3(L, Ltw, x)
    ff[3:6] = x
    solve3(L, koe, x)
    fb[3:6] = x
    for a in range(3):
        for c in range(n):
            A[3 + a, c] = Jt[3 + a, c]
    return 6
