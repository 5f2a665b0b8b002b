"""The whole constrained step in one kernel call: kinematics, assembly, broad and narrow phase, dampers, QP, report.

:func:`run_step` reads every array from the :mod:`~robosculpt.ik.qp.arena` buffers and runs, in compiled
code, what :class:`~robosculpt.ik.qp.step.ConstrainedStep` does: the joints' placements and Jacobian columns
(:mod:`~robosculpt.ik.qp.kinematics`, unless the caller wrote Pinocchio's), :func:`~robosculpt.ik.qp.kernels.assemble`,
the narrow phase of :mod:`~robosculpt.ik.qp.narrow`, :func:`~robosculpt.ik.qp.kernels.damper_rows`, daqp's
QP by its C function (:mod:`~robosculpt.ik.qp.daqp_native`) -- first at full speed, and again with the
path's speed free when the constraints hold the tool off its path (:data:`ON_PATH`) -- and
:func:`~robosculpt.ik.qp.kernels.finish`. When a near pair needs coal, or the step has terms or constraints
of Python's own, it stops after the narrow phase (returns :data:`PYTHON`); the caller then does its part
and calls :func:`dampers` and :func:`solve_step`, the same code as the one-call path.

The ``state`` slot holds the step's integers: :data:`ST_M` task rows, :data:`ST_ROWS` rows of G,
:data:`ST_COUNT` near pairs, :data:`ST_LEFT` of them for coal, :data:`ST_EXIT` daqp's flag, :data:`ST_ACTIVE`
the active bits, :data:`ST_ORDER` how many codes are active and :data:`ST_NAMES` those codes in order as one
integer (base 8, after a leading 1); then the dimensions (:data:`ST_N` joints' rates,
:data:`ST_PAIRS` pairs,
:data:`ST_MAX_ROWS` rows of G, :data:`ST_GEOMS` geometries, :data:`ST_JOINTS` joints, :data:`ST_MODE` the
rows' code, :data:`ST_WARM` 1 to warm-start daqp). The ``out`` slot: alpha, the task residual.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import daqp_native
from .arena import FLAGS, FLOATS, INTS, flags, floats, ints
from .kernels import T_SIZE, assemble, damper_rows, finish, residual
from .kinematics import CHAIN_COLUMNS, joint_kinematics
from .narrow import FIELD_SIZE, WORK, narrow_phase

__all__ = [
    "run_step",
    "joint_frames",
    "dampers",
    "solve_step",
    "SOLVED",
    "PYTHON",
    "ON_PATH",
    "STATE_SIZE",
    "OUT_SIZE",
    "SPHERE_CODE",
]

#: :func:`run_step`'s returns: the step is solved; the caller has work before :func:`dampers`.
SOLVED, PYTHON = 0, 1
#: The task rows' residual (m/s, rad/s) at full speed below which the tool is on its path (one QP).
ON_PATH = 1e-6
#: The clearance sphere's code in the active-set report.
SPHERE_CODE = 2
ST_M, ST_ROWS, ST_COUNT, ST_LEFT, ST_EXIT, ST_ACTIVE, ST_ORDER = range(7)
ST_N, ST_PAIRS, ST_MAX_ROWS, ST_GEOMS, ST_JOINTS, ST_MODE, ST_WARM, ST_NAMES, STATE_SIZE = range(7, 16)
OUT_SIZE = 2
(FRAMES, Q_REF, KP, KO, TP, LIM, SPHERE, PAIRS, X, OUT, JT, A_, FF, FB, ERR, H_, F_, BL, BU, G_, WARM, D_, W_, PAR,
 LAM, X2, LAM2, X3, LAM3, BL3, BU3, SHAPE_SIZE, SHAPE_PLACE, FIELD, QP_SETTINGS, GUESS, NARROW, P_, JW, CHAIN,
 ) = range(len(FLOATS))  # fmt: skip
(SUP, NEAR, BODIES, CODES, KEYS, ORDER, BITS, SHAPE_KIND, SHAPE_JOINT, PAIR_GEOMS, PAIR_MODE, FALLBACK, QP_PROBLEM,
 QP_RESULT, STATE, KIND1, CHAIN_KINDS) = range(len(INTS))  # fmt: skip
SENSE, SENSE3 = range(len(FLAGS))


@njit(cache=True, nogil=True)
def joint_frames(F: np.ndarray, I: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The joints' placements ``P`` (njoints, 12) and WORLD Jacobian columns ``Jw`` (6, n), views of the arena."""
    nj = ints(I, STATE, STATE_SIZE)[ST_JOINTS]
    return floats(F, I, P_, 12 * nj).reshape((nj, 12)), floats(F, I, JW, 6 * n).reshape((6, n))


@njit(cache=True, nogil=True)
def run_step(
    F: np.ndarray,
    I: np.ndarray,
    S: np.ndarray,
    q: np.ndarray,
    pd: np.ndarray,
    Rd: np.ndarray,
    vd: np.ndarray,
    wd: np.ndarray,
    dt: float,
    time: float,
    q7d: float,
    q7dot: float,
    feed_forward: bool,
    values: np.ndarray,
    python: bool,
    fk: bool,
) -> int:
    """One step at q towards the desired sample (pd, Rd, vd, wd, q7d, q7dot) (module docstring); ``values`` the
    mesh head's field (any 3-D array without one); ``python``: the caller has terms or rows of its own; ``fk``:
    compute the joints' placements and Jacobian columns here (:mod:`~robosculpt.ik.qp.kinematics`), else the
    caller wrote Pinocchio's into the arena's ``P`` and ``Jw``."""
    n = q.shape[0]
    nx = n + 1
    st = ints(I, STATE, STATE_SIZE)
    npairs, R, ng, nj = st[ST_PAIRS], st[ST_MAX_ROWS], st[ST_GEOMS], st[ST_JOINTS]
    p1 = max(npairs, 1)
    P, Jw = joint_frames(F, I, n)
    if fk:
        table = floats(F, I, CHAIN, CHAIN_COLUMNS * n).reshape((n, CHAIN_COLUMNS))
        joint_kinematics(q=q, table=table, kinds=ints(I, CHAIN_KINDS, 2 * n).reshape((n, 2)), P=P, Jw=Jw)
    m, rows, count = assemble(
        P=P,
        Jw=Jw,
        sup=ints(I, SUP, nj * n).reshape((nj, n)),
        frames=floats(F, I, FRAMES, 26).reshape((2, 13)),
        q=q,
        q_ref=floats(F, I, Q_REF, n),
        dt=dt,
        time=time,
        feed_forward=feed_forward,
        pd=pd,
        Rd=Rd,
        vd=vd,
        wd=wd,
        q7d=q7d,
        q7dot=q7dot,
        mode=st[ST_MODE],
        kp=floats(F, I, KP, 3),
        ko=floats(F, I, KO, 3),
        tp=floats(F, I, TP, T_SIZE),
        lim=floats(F, I, LIM, 4 * n).reshape((4, n)),
        sphere=floats(F, I, SPHERE, 7),
        pairs=floats(F, I, PAIRS, 3 * (npairs + 1)).reshape((npairs + 1, 3)),
        Jt=floats(F, I, JT, 6 * n).reshape((6, n)),
        A=floats(F, I, A_, 6 * n).reshape((6, n)),
        ff=floats(F, I, FF, 6),
        fb=floats(F, I, FB, 6),
        err=floats(F, I, ERR, 7),
        H=floats(F, I, H_, nx * nx).reshape((nx, nx)),
        f=floats(F, I, F_, nx),
        bl=floats(F, I, BL, nx + R),
        bu=floats(F, I, BU, nx + R),
        G=floats(F, I, G_, R * nx).reshape((R, nx)),
        near=ints(I, NEAR, p1),
        warm=floats(F, I, WARM, n + 2 + npairs),
        sense=flags(S, I, SENSE, nx + R),
        keys=ints(I, KEYS, R),
    )
    if rows:
        ints(I, CODES, R)[0] = SPHERE_CODE
    left = narrow_phase(
        P=P,
        near=ints(I, NEAR, p1),
        count=count,
        pair_geoms=ints(I, PAIR_GEOMS, 2 * p1).reshape((p1, 2)),
        pair_mode=ints(I, PAIR_MODE, p1),
        shape_kind=ints(I, SHAPE_KIND, ng),
        shape_joint=ints(I, SHAPE_JOINT, ng),
        shape_size=floats(F, I, SHAPE_SIZE, 3 * ng).reshape((ng, 3)),
        shape_place=floats(F, I, SHAPE_PLACE, 12 * ng).reshape((ng, 12)),
        field=floats(F, I, FIELD, FIELD_SIZE),
        values=values,
        D=floats(F, I, D_, p1),
        W=floats(F, I, W_, 9 * p1).reshape((p1, 9)),
        fallback=ints(I, FALLBACK, p1),
        guess=floats(F, I, GUESS, 3 * p1).reshape((p1, 3)),
        influence=floats(F, I, PAIRS, 3)[0],
        work=floats(F, I, NARROW, WORK),
        kinds=ints(I, KIND1, 1),
    )
    st[ST_M], st[ST_ROWS], st[ST_COUNT], st[ST_LEFT] = m, rows, count, left
    if left > 0 or python:
        return PYTHON
    rows = dampers(F, I, S, time, dt)
    solve_step(F, I, S, feed_forward, rows)
    return SOLVED


@njit(cache=True, nogil=True)
def dampers(F: np.ndarray, I: np.ndarray, S: np.ndarray, time: float, dt: float) -> int:
    """The near pairs' damper rows after the sphere's (their D and W filled); returns the rows of G."""
    st = ints(I, STATE, STATE_SIZE)
    n = st[ST_N]
    nx = n + 1
    Jw = joint_frames(F, I, n)[1]
    npairs, R, nj = st[ST_PAIRS], st[ST_MAX_ROWS], st[ST_JOINTS]
    p1 = max(npairs, 1)
    rows = st[ST_ROWS]
    if st[ST_COUNT] > 0:
        rows = damper_rows(
            Jw=Jw,
            sup=ints(I, SUP, nj * n).reshape((nj, n)),
            bodies=ints(I, BODIES, 3 * p1).reshape((p1, 3)),
            pairs=floats(F, I, PAIRS, 3 * (npairs + 1)).reshape((npairs + 1, 3)),
            near=ints(I, NEAR, p1),
            count=st[ST_COUNT],
            D=floats(F, I, D_, p1),
            W=floats(F, I, W_, 9 * p1).reshape((p1, 9)),
            time=time,
            dt=dt,
            par=floats(F, I, PAR, 4),
            G=floats(F, I, G_, R * nx).reshape((R, nx)),
            bl=floats(F, I, BL, nx + R),
            bu=floats(F, I, BU, nx + R),
            row0=rows,
            codes=ints(I, CODES, R),
            warm=floats(F, I, WARM, n + 2 + npairs),
            sense=flags(S, I, SENSE, nx + R),
            keys=ints(I, KEYS, R),
        )
    st[ST_ROWS] = rows
    return rows


@njit(cache=True, nogil=True)
def _qp(F: np.ndarray, I: np.ndarray, S: np.ndarray, nx: int, rows: int, which: int) -> int:
    """daqp on the step's QP with the first ``rows`` rows: into (x, lam) (``which`` 1), (x2, lam2) (2), or, with
    the free problem's bounds (bl3, bu3), no rows and no warm start, into (x3, lam3) (3). Returns the exit flag."""
    R = ints(I, STATE, STATE_SIZE)[ST_MAX_ROWS]
    H, f = floats(F, I, H_, nx * nx), floats(F, I, F_, nx)
    G = floats(F, I, G_, R * nx)
    problem, result = ints(I, QP_PROBLEM, 32), ints(I, QP_RESULT, 32)
    settings = floats(F, I, QP_SETTINGS, 32)
    if which == 3:
        sense = flags(S, I, SENSE3, nx)
        sense[:] = 0
        bu, bl, x, lam, rows = floats(F, I, BU3, nx), floats(F, I, BL3, nx), floats(F, I, X3, nx), floats(F, I, LAM3, nx), 0
    else:
        first = which == 1
        sense, bu, bl = flags(S, I, SENSE, nx + R), floats(F, I, BU, nx + R), floats(F, I, BL, nx + R)
        x, lam = floats(F, I, X if first else X2, nx), floats(F, I, LAM if first else LAM2, nx + R)
    return daqp_native.solve(
        problem=problem,
        result=result,
        settings=settings,
        H=H,
        f=f,
        G=G,
        bu=bu,
        bl=bl,
        sense=sense,
        x=x,
        lam=lam,
        nx=nx,
        rows=rows,
    )


@njit(cache=True, nogil=True, inline="always")
def _ok(flag: int) -> bool:
    return flag == 1 or flag == 2


@njit(cache=True, nogil=True)
def _held_off(F: np.ndarray, I: np.ndarray, S: np.ndarray, n: int, m: int) -> bool:
    """True when the limits and constraints keep the tool off its path at full speed (x's residual above the
    unconstrained fit's, the locked joints held)."""
    nx = n + 1
    A, ff, fb = floats(F, I, A_, 6 * n).reshape((6, n)), floats(F, I, FF, 6), floats(F, I, FB, 6)
    r = residual(A=A, ff=ff, fb=fb, m=m, x=floats(F, I, X, nx))
    if r <= ON_PATH:
        return False
    lim = floats(F, I, LIM, 4 * n).reshape((4, n))
    bl3, bu3 = floats(F, I, BL3, nx), floats(F, I, BU3, nx)
    for a in range(n):
        wide = 0.0 if lim[3, a] > 0.0 else 1e30
        bl3[a], bu3[a] = -wide, wide
    bl3[n], bu3[n] = 1.0, 1.0
    flag = _qp(F, I, S, nx, 0, 3)
    return (not _ok(flag)) or r > residual(A=A, ff=ff, fb=fb, m=m, x=floats(F, I, X3, nx)) + ON_PATH


@njit(cache=True, nogil=True)
def solve_step(F: np.ndarray, I: np.ndarray, S: np.ndarray, feed_forward: bool, rows: int) -> int:
    """The QP at full speed, then with alpha free when held off its path; the report (:func:`finish`); the
    chosen (qdot, alpha) in ``x``, its multipliers in ``lam``. Returns daqp's exit flag."""
    st = ints(I, STATE, STATE_SIZE)
    n = st[ST_N]
    nx = n + 1
    R = st[ST_MAX_ROWS]
    npairs = st[ST_PAIRS]
    m = st[ST_M]
    flag = _qp(F, I, S, nx, rows, 1)
    x, lam = floats(F, I, X, nx), floats(F, I, LAM, nx + R)
    if feed_forward and (not _ok(flag) or _held_off(F, I, S, n, m)):
        floats(F, I, BL, nx + R)[n] = 0.0
        slowed = _qp(F, I, S, nx, rows, 2)
        if _ok(slowed) or not _ok(flag):
            flag = slowed
            x[:] = floats(F, I, X2, nx)
            lam[:] = floats(F, I, LAM2, nx + R)
    active, count = finish(
        x=x,
        lam=lam[: nx + rows],
        lim=floats(F, I, LIM, 4 * n).reshape((4, n)),
        codes=ints(I, CODES, R),
        rows=rows,
        feed_forward=feed_forward,
        bits=ints(I, BITS, 6),
        order=ints(I, ORDER, 6),
        keys=ints(I, KEYS, R),
        warm=floats(F, I, WARM, n + 2 + npairs),
    )
    if st[ST_WARM] == 0:
        floats(F, I, WARM, n + 2 + npairs)[:] = 0.0
    out = floats(F, I, OUT, OUT_SIZE)
    out[0] = x[n]
    out[1] = residual(A=floats(F, I, A_, 6 * n).reshape((6, n)), ff=floats(F, I, FF, 6), fb=floats(F, I, FB, 6), m=m, x=x)
    st[ST_EXIT], st[ST_ACTIVE], st[ST_ORDER] = flag, active, count
    order, key = ints(I, ORDER, 6), 1
    for c in range(count):  # the codes in order as one integer: the caller's key for the names
        key = key * 8 + order[c]
    st[ST_NAMES] = key
    return flag
