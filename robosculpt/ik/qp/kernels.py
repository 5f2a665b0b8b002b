"""Numba kernels of the constrained step: everything between Pinocchio's Jacobians and the QP.

After one ``computeJointJacobians``, Pinocchio's data holds every joint's placement ``oMi`` and the
joint Jacobians ``J`` (6xN, WORLD convention: the spatial velocity at the world origin). The kernels
read both in place (:mod:`robosculpt.ik.qp.placements`) and write into arrays allocated once:

* :func:`assemble`: the tool pose and its Jacobian, the task rows of :mod:`robosculpt.ik.qp.terms`, the
  built-in objective terms into (H, f), the joint-limit bounds, the clearance-sphere row, and the broad
  phase (which collision pairs need a distance this step);
* :func:`damper_rows`: the collision dampers' rows from the narrow phase's distances and witness points;
* :func:`finish`: the locked joints, alpha's snap to 1, the task residual and the active-set report.

The point Jacobian of a world point p on the body of joint j is, column by column over the joints that
support j, ``J_v + J_w x p`` (the WORLD convention's linear part is the velocity at the origin), which is
:meth:`~robosculpt.ik.qp.constraints.StepContext.point_jacobian` without the shift to the joint.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assemble", "damper_rows", "finish", "residual", "ROWS_CODE", "T_SIZE"]

#: The task rows' kinds as the kernel's codes.
ROWS_CODE = {"full": 0, "axis": 1, "position": 2}
#: Layout of the parameters ``tp``: tracking weight, equality clearance on/weight/gain (K_q), posture
#: weight/gain, speed weight (the terms of :mod:`robosculpt.ik.qp.terms`), the joint limits' margin and gain.
T_TRACK, T_CLEAR_ON, T_CLEAR_W, T_CLEAR_K, T_POST_W, T_POST_K, T_SPEED_W, T_MARGIN, T_LIMIT_GAIN, T_SIZE = range(10)


@njit(cache=True, nogil=True, inline="always")
def _pose(P: np.ndarray, j: int, Rl: np.ndarray, tl: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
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
def _solve3(L: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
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
def _task_rows(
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
    _solve3(L, Ltw, x)
    ff[3:6] = x
    _solve3(L, koe, x)
    fb[3:6] = x
    for a in range(3):
        for c in range(n):
            A[3 + a, c] = Jt[3 + a, c]
    return 6


@njit(cache=True, nogil=True)
def assemble(
    P: np.ndarray,
    Jw: np.ndarray,
    sup: np.ndarray,
    frames: np.ndarray,
    q: np.ndarray,
    q_ref: np.ndarray,
    dt: float,
    time: float,
    feed_forward: bool,
    pd: np.ndarray,
    Rd: np.ndarray,
    vd: np.ndarray,
    wd: np.ndarray,
    q7d: float,
    q7dot: float,
    mode: int,
    kp: np.ndarray,
    ko: np.ndarray,
    tp: np.ndarray,
    lim: np.ndarray,
    sphere: np.ndarray,
    pairs: np.ndarray,
    Jt: np.ndarray,
    A: np.ndarray,
    ff: np.ndarray,
    fb: np.ndarray,
    err: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    bl: np.ndarray,
    bu: np.ndarray,
    G: np.ndarray,
    near: np.ndarray,
) -> tuple[int, int, int]:
    """One step's objective and simple bounds, the sphere row (G[0], bu[N + 1]) and the broad phase.

    ``frames``: the tool then frame 6 as (parent joint, 3x3 rotation, translation) in 13 numbers each;
    ``lim``: rows lower, upper, v_max, locked (1.0) per joint; ``sphere``: (on, centre, radius, gain, the distance
    out); ``pairs``: row 0 (influence, -, -), then per pair (last distance, stamp, speed bound). Returns (m task rows,
    rows written to G, pairs in ``near``).
    """
    n = q.shape[0]
    nx = n + 1
    jt = int(frames[0, 0])
    Re = np.empty((3, 3))
    pe = np.empty(3)
    _pose(P, jt, frames[0, 1:10].reshape((3, 3)), frames[0, 10:13], Re, pe)
    for c in range(n):
        if sup[jt, c]:
            Jt[0, c] = Jw[0, c] + Jw[4, c] * pe[2] - Jw[5, c] * pe[1]
            Jt[1, c] = Jw[1, c] + Jw[5, c] * pe[0] - Jw[3, c] * pe[2]
            Jt[2, c] = Jw[2, c] + Jw[3, c] * pe[1] - Jw[4, c] * pe[0]
            for a in range(3, 6):
                Jt[a, c] = Jw[a, c]
        else:
            for a in range(6):
                Jt[a, c] = 0.0
    m = _task_rows(mode, Jt, Re, pe, pd, Rd, vd, wd, kp, ko, A, ff, fb, err)
    # the built-in terms (terms.py): tracking |A qdot - alpha ff - fb|^2, equality clearance, posture, speed
    w = tp[T_TRACK]
    for a in range(nx):
        for b in range(nx):
            s = 0.0
            for r in range(m):
                s += (A[r, a] if a < n else -ff[r]) * (A[r, b] if b < n else -ff[r])
            H[a, b] = w * s
        s = 0.0
        for r in range(m):
            s += (A[r, a] if a < n else -ff[r]) * fb[r]
        f[a] = -w * s
    if tp[T_CLEAR_ON] > 0.0:
        e_q = q7d - q[n - 1]
        wq = tp[T_CLEAR_W]
        H[n - 1, n - 1] += wq
        H[n - 1, n] -= wq * q7dot
        H[n, n - 1] -= wq * q7dot
        H[n, n] += wq * q7dot * q7dot
        f[n - 1] -= wq * (tp[T_CLEAR_K] * e_q)
        f[n] += wq * q7dot * (tp[T_CLEAR_K] * e_q)
    for a in range(n):
        H[a, a] += tp[T_POST_W]
        f[a] -= tp[T_POST_W] * tp[T_POST_K] * (q_ref[a] - q[a])
    H[n, n] += tp[T_SPEED_W]
    f[n] -= tp[T_SPEED_W]
    # joint limits (constraints.JointLimits)
    margin, gain = tp[T_MARGIN], tp[T_LIMIT_GAIN]
    for a in range(n):
        lo = max(-lim[2, a], gain * (lim[0, a] + margin - q[a]) / dt)
        hi = min(lim[2, a], gain * (lim[1, a] - margin - q[a]) / dt)
        lo = min(lo, hi)
        if lim[3, a] > 0.0:
            lo, hi = 0.0, 0.0
        bl[a], bu[a] = lo, hi
    bl[n] = 1.0 if feed_forward else 0.0
    bu[n] = bl[n]
    rows = 0
    if sphere[0] > 0.0:  # frame 6 outside s_cl (constraints.ClearanceSphere)
        R6 = np.empty((3, 3))
        o6 = np.empty(3)
        j6 = int(frames[1, 0])
        _pose(P, j6, frames[1, 1:10].reshape((3, 3)), frames[1, 10:13], R6, o6)
        v = o6 - sphere[1:4]
        dist = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        sphere[6] = dist - sphere[4]
        nrm = v / dist
        for c in range(nx):
            G[0, c] = 0.0
        point_row(Jw, sup, j6, o6, nrm, -1.0, G[0])
        bu[nx] = sphere[5] / dt * sphere[6]
        bl[nx] = -1e30
        rows = 1
    count = 0
    if pairs.shape[0] > 1:  # the broad phase: pairs whose distance bound falls below the influence distance
        influence = pairs[0, 0]
        for k in range(1, pairs.shape[0]):
            if pairs[k, 0] - pairs[k, 2] * (time - pairs[k, 1]) < influence:
                near[count] = k - 1
                count += 1
    return m, rows, count


@njit(cache=True, nogil=True)
def damper_rows(
    Jw: np.ndarray,
    sup: np.ndarray,
    bodies: np.ndarray,
    pairs: np.ndarray,
    near: np.ndarray,
    count: int,
    D: np.ndarray,
    W: np.ndarray,
    time: float,
    dt: float,
    par: np.ndarray,
    G: np.ndarray,
    bl: np.ndarray,
    bu: np.ndarray,
    row0: int,
    codes: np.ndarray,
) -> int:
    """The dampers of the near pairs within the influence distance (constraints.CollisionAvoidance) as rows
    row0... of G; updates the pairs' (last, stamp). ``bodies``: per pair (joint a, joint b, group code); ``W``:
    per near pair (p1, p2, normal); ``par``: (influence, gain, margin + buffer, recovery speed). Returns the rows."""
    n = Jw.shape[1]
    nx = n + 1
    influence, gain, margin, recovery = par[0], par[1], par[2], par[3]
    rows = row0
    for i in range(count):
        k = near[i]
        d = D[i]
        pairs[k + 1, 0], pairs[k + 1, 1] = d, time
        if d >= influence:
            continue
        nrm = W[i, 6:9].copy()
        ok = True
        for a in range(3):
            if not np.isfinite(nrm[a]):
                ok = False
        if not ok or np.sqrt(nrm[0] ** 2 + nrm[1] ** 2 + nrm[2] ** 2) < 0.5:
            span = W[i, 3:6] - W[i, 0:3]
            nrm = span / max(np.sqrt(span[0] ** 2 + span[1] ** 2 + span[2] ** 2), 1e-12)
        for c in range(nx):
            G[rows, c] = 0.0
        ja, jb = bodies[k, 0], bodies[k, 1]
        if ja != 0:
            point_row(Jw, sup, ja, W[i, 0:3], nrm, 1.0, G[rows])
        if jb != 0:
            point_row(Jw, sup, jb, W[i, 3:6], nrm, -1.0, G[rows])
        bu[nx + rows] = max(gain / dt * (d - margin), -recovery)
        bl[nx + rows] = -1e30
        codes[rows] = bodies[k, 2]
        rows += 1
    return rows


@njit(cache=True, nogil=True)
def residual(A: np.ndarray, ff: np.ndarray, fb: np.ndarray, m: int, x: np.ndarray) -> float:
    """max |A qdot - alpha ff - fb| over the m task rows, x = (qdot, alpha)."""
    n = x.shape[0] - 1
    out = 0.0
    for r in range(m):
        s = -ff[r] * x[n] - fb[r]
        for c in range(n):
            s += A[r, c] * x[c]
        out = max(out, abs(s))
    return out


@njit(cache=True, nogil=True)
def finish(
    x: np.ndarray,
    lam: np.ndarray,
    lim: np.ndarray,
    codes: np.ndarray,
    rows: int,
    feed_forward: bool,
    bits: np.ndarray,
    order: np.ndarray,
) -> tuple[int, int]:
    """Locked joints to exactly 0, alpha snapped to 1 within 1e-12, and what bound the step: the bits of
    :data:`~robosculpt.ik.qp.constraints.ACTIVE_BITS` (``bits``: code -> bit) and, in ``order``, the codes in the
    order of :meth:`robosculpt.ik.qp.reference.PythonStep._active`. Returns (active bits, codes in order)."""
    n = x.shape[0] - 1
    for a in range(n):
        if lim[3, a] > 0.0:
            x[a] = 0.0
    if x[n] > 1.0 - 1e-12 and feed_forward:
        x[n] = 1.0
    velocity, position = False, False
    for a in range(n):
        if abs(lam[a]) > 1e-12:
            if abs(abs(x[a]) - lim[2, a]) <= 1e-12:
                velocity = True
            elif lim[3, a] == 0.0:
                position = True
    active, count = 0, 0
    if velocity:  # codes 0 and 1: joint_position, joint_velocity
        active |= bits[1]
        order[count] = 1
        count += 1
    if position:
        active |= bits[0]
        order[count] = 0
        count += 1
    for k in range(rows):
        if lam[n + 1 + k] > 1e-12:
            code = codes[k]
            if active & bits[code] == 0:
                order[count] = code
                count += 1
            active |= bits[code]
    return active, count
