"""Numba kernels of the constrained step: everything between the joints' kinematics and the QP.

The kernels read every joint's placement ``P`` and the joint Jacobians ``Jw`` (6xN, WORLD convention: the
spatial velocity at the world origin), as :mod:`robosculpt.ik.qp.kinematics` computes them (or Pinocchio's
``computeJointJacobians``, copied in), and write into arrays allocated once:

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

from .jacobians import point_row, pose, task_rows

__all__ = ["assemble", "damper_rows", "finish", "residual", "ROWS_CODE", "T_SIZE"]

#: The task rows' kinds as the kernel's codes.
ROWS_CODE = {"full": 0, "axis": 1, "position": 2}
#: Layout of the parameters ``tp``: tracking weight, equality clearance on/weight/gain (K_q), posture
#: weight/gain, speed weight (the terms of :mod:`robosculpt.ik.qp.terms`), the joint limits' margin and gain.
T_TRACK, T_CLEAR_ON, T_CLEAR_W, T_CLEAR_K, T_POST_W, T_POST_K, T_SPEED_W, T_MARGIN, T_LIMIT_GAIN, T_SIZE = range(10)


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
    warm: np.ndarray,
    sense: np.ndarray,
    keys: np.ndarray,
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
    pose(P, jt, frames[0, 1:10].reshape((3, 3)), frames[0, 10:13], Re, pe)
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
    m = task_rows(mode, Jt, Re, pe, pd, Rd, vd, wd, kp, ko, A, ff, fb, err)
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
    for a in range(nx):
        sense[a] = np.int32(warm[a])
    rows = 0
    if sphere[0] > 0.0:  # frame 6 outside s_cl (constraints.ClearanceSphere)
        R6 = np.empty((3, 3))
        o6 = np.empty(3)
        j6 = int(frames[1, 0])
        pose(P, j6, frames[1, 1:10].reshape((3, 3)), frames[1, 10:13], R6, o6)
        v = o6 - sphere[1:4]
        dist = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
        sphere[6] = dist - sphere[4]
        nrm = v / dist
        for c in range(nx):
            G[0, c] = 0.0
        point_row(Jw, sup, j6, o6, nrm, -1.0, G[0])
        bu[nx] = sphere[5] / dt * sphere[6]
        bl[nx] = -1e30
        sense[nx] = np.int32(warm[nx])
        keys[0] = 0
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
    warm: np.ndarray,
    sense: np.ndarray,
    keys: np.ndarray,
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
        keys[rows] = 1 + k
        sense[nx + rows] = np.int32(warm[nx + 1 + k])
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
    keys: np.ndarray,
    warm: np.ndarray,
) -> tuple[int, int]:
    """Locked joints to exactly 0, alpha snapped to 1 within 1e-12, and what bound the step: the bits of
    :data:`~robosculpt.ik.qp.constraints.ACTIVE_BITS` (``bits``: code -> bit) and, in ``order``, the codes in the
    order of :meth:`robosculpt.ik.qp.reference.PythonStep._active`. Returns (active bits, codes in order).

    Records the active set for the next step's warm start in ``warm`` (daqp's sense flags: 1 an active upper
    bound, 3 an active lower bound): the variables' bounds, then per row key (0 the sphere, 1 + k pair k);
    rows with a negative key (constraints added in Python) are not recorded."""
    n = x.shape[0] - 1
    nx = n + 1
    for a in range(nx):
        warm[a] = 1.0 if lam[a] > 0.0 else (3.0 if lam[a] < 0.0 else 0.0)
    for a in range(nx, warm.shape[0]):
        warm[a] = 0.0
    for k in range(rows):
        if keys[k] >= 0 and lam[nx + k] > 0.0:
            warm[nx + keys[k]] = 1.0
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
