"""The constrained run's loop in compiled code: many steps of the QP stepper in one kernel call.

:func:`advance` does, sample after sample, what :class:`~robosculpt.ik.qp.stepper.QPStepper` does for one:
the desired sample at the path time tau (:func:`~robosculpt.ik.qp.path.desired_into`), the step
(:func:`~robosculpt.ik.qp.compiled.run_step`), the run's rows (rates, errors, Jacobian, alpha, tau, the
active bits, the groups' distance bounds), the stopping rules, then q += qdot dt and tau += alpha dt. It returns
to Python only when the steps are done (``stop``), the run ends or fails, or a step needs Python: Pinocchio's
kinematics for a robot the kernel cannot do (:data:`NEED_FK`), or coal and the caller's own terms and
constraints (:data:`NEED_PYTHON`); the caller then does that part and calls again from :data:`AFTER_FK` or
:data:`AFTER_QP`. Each step is timed, when asked, by the system's monotonic clock (``clock_gettime``, the
clock of ``time.perf_counter``), from the step's start to its end, the Python parts included.

The loop's state is a float array of :data:`LOOP_SIZE` (``LP_*``): tau, the steps taken, when the path last
fell below 1 % (NaN: it has not), dt, the path's end, ``stuck_after``, the step's start on the clock, whether
the prismatic set-point is tracked, the last alpha, the task's rate (0 online: the one loaded sample), whether
the buffers' end stops the run, then the desired sample (20 numbers, :mod:`~robosculpt.ik.qp.path`).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numba import njit, types

from .arena import floats, ints
from .compiled import ERR, JT, OUT, PAIRS, PYTHON, ST_ACTIVE, ST_EXIT, ST_PAIRS, STATE, STATE_SIZE, X, run_step
from .path import TRACK_COLUMNS, desired_into

__all__ = ["advance", "new_loop", "LOOP_SIZE", "START", "AFTER_FK", "AFTER_QP"]

(LP_TAU, LP_COUNT, LP_SLOW, LP_DT, LP_END, LP_STUCK_AFTER, LP_T0, LP_SETPOINT, LP_ALPHA, LP_RATE, LP_CAPPED,
 LP_DESIRED) = range(12)  # fmt: skip
LOOP_SIZE = LP_DESIRED + TRACK_COLUMNS
#: Where a call starts a step: from its beginning, after Pinocchio's kinematics, after Python's part of the QP.
START, AFTER_FK, AFTER_QP = range(3)
#: :func:`advance`'s codes: the steps asked for are done; the path ended; no rate meets the constraints; the
#: path stayed slowed for ``stuck_after``; the buffers are full; Pinocchio's kinematics needed; Python's part.
DONE, ENDED, INFEASIBLE, STUCK, FULL, NEED_FK, NEED_PYTHON = range(7)
#: The path's speed scaling below which the run counts as slowed to a halt (``stuck_after``).
SLOW = 0.01
#: The system's monotonic clock (POSIX ``clock_gettime``; a timespec of two 64-bit words on 64-bit Linux and macOS).
_CLOCK_MONOTONIC = int(getattr(time, "CLOCK_MONOTONIC", 1))

_clock_gettime: Any = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))


@njit(cache=True, nogil=True)
def _now(ts: np.ndarray) -> float:
    """The monotonic clock (s): ``time.perf_counter``'s on Linux; NaN where the call fails (the step's time unknown)."""
    if _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes.data) != 0:
        return np.nan
    return float(ts[0]) + 1e-9 * float(ts[1])


def new_loop(dt: float, end: float, stuck_after: float, setpoint: bool, rate: float, capped: bool) -> np.ndarray:
    """A loop state at the path's start (module docstring)."""
    loop = np.zeros(LOOP_SIZE)
    loop[LP_SLOW], loop[LP_DT], loop[LP_END], loop[LP_STUCK_AFTER] = np.nan, dt, end, stuck_after
    loop[LP_SETPOINT], loop[LP_ALPHA], loop[LP_RATE], loop[LP_CAPPED] = float(setpoint), 1.0, rate, float(capped)
    return loop


@njit(cache=True, nogil=True)
def _record(
    F: np.ndarray,
    I: np.ndarray,
    loop: np.ndarray,
    k: int,
    Q: np.ndarray,
    QD: np.ndarray,
    E: np.ndarray,
    J: np.ndarray,
    SIG: np.ndarray,
    record: np.ndarray,
    active: np.ndarray,
    mins: np.ndarray,
    pair_group: np.ndarray,
) -> int:
    """Row k of the run after its step, the stopping rules, then Q[k+1] and the path time; the code."""
    n = Q.shape[1]
    st = ints(I, STATE, STATE_SIZE)
    x, out, err = floats(F, I, X, n + 1), floats(F, I, OUT, 2), floats(F, I, ERR, 7)
    Jt = floats(F, I, JT, 6 * n).reshape((6, n))
    dt, tau, count = loop[LP_DT], loop[LP_TAU], loop[LP_COUNT]
    t_k = count * dt
    alpha = x[n]
    for c in range(n):
        QD[k, c] = x[c]
        for a in range(6):
            J[k, a, c] = Jt[a, c]
    SIG[k] = np.nan  # sigma: from the Jacobians, after the run
    for a in range(6):
        E[k, a] = err[a]
    E[k, 6] = loop[LP_DESIRED + 18] - Q[k, n - 1] if loop[LP_SETPOINT] > 0.0 else 0.0
    record[0, k], record[1, k], record[2, k], record[3, k] = alpha, tau, err[6], out[1]
    active[k] = st[ST_ACTIVE]
    loop[LP_ALPHA] = alpha
    npairs = st[ST_PAIRS]
    if npairs > 0:
        pairs = floats(F, I, PAIRS, 3 * (npairs + 1)).reshape((npairs + 1, 3))
        for g in range(mins.shape[0]):
            mins[g, k] = np.inf
        for p in range(npairs):
            bound = pairs[p + 1, 0] - pairs[p + 1, 2] * (t_k - pairs[p + 1, 1])
            g = pair_group[p]
            if bound < mins[g, k]:
                mins[g, k] = bound
    flag = st[ST_EXIT]
    if not (flag == 1 or flag == 2):
        return INFEASIBLE
    if alpha < SLOW:
        if math.isnan(loop[LP_SLOW]):
            loop[LP_SLOW] = t_k
    else:
        loop[LP_SLOW] = np.nan
    if not math.isnan(loop[LP_SLOW]) and t_k - loop[LP_SLOW] >= loop[LP_STUCK_AFTER]:
        return STUCK
    end = loop[LP_END]
    if tau >= end - 1e-12:
        return ENDED
    if loop[LP_CAPPED] > 0.0 and k + 1 >= Q.shape[0]:
        return FULL
    for c in range(n):
        Q[k + 1, c] = Q[k, c] + x[c] * dt
    on_grid = abs(tau - count * dt) < 1e-12  # no slowing so far: tau stays exactly on the task's samples
    loop[LP_TAU] = (count + 1) * dt if (alpha == 1.0 and on_grid) else min(tau + alpha * dt, end)
    loop[LP_COUNT] = count + 1
    return DONE


@njit(cache=True, nogil=True)
def advance(
    F: np.ndarray,
    I: np.ndarray,
    S: np.ndarray,
    values: np.ndarray,
    track: np.ndarray,
    loop: np.ndarray,
    Q: np.ndarray,
    QD: np.ndarray,
    E: np.ndarray,
    J: np.ndarray,
    SIG: np.ndarray,
    record: np.ndarray,
    active: np.ndarray,
    mins: np.ndarray,
    pair_group: np.ndarray,
    times: np.ndarray,
    k: int,
    stop: int,
    phase: int,
    fk: bool,
    python: bool,
) -> tuple[int, int]:
    """Steps k, k+1, ... before ``stop`` (module docstring): (the last step taken or the one that needs Python, the
    code). ``record`` rows: alpha, tau, the axis error, the task residual; ``mins`` per group; ``times`` (s) per
    step, or empty for none; ``phase`` where step k starts (:data:`START` but on a return from Python)."""
    ts = np.zeros(2, dtype=np.int64)
    timed = times.shape[0] > 0
    d = loop[LP_DESIRED : LP_DESIRED + TRACK_COLUMNS]
    while k < stop:
        if phase == START:
            if timed:
                loop[LP_T0] = _now(ts)
            desired_into(track=track, first=0, samples=track.shape[0], rate=loop[LP_RATE], tau=loop[LP_TAU], out=d)
            if not fk:
                return k, NEED_FK
        if phase != AFTER_QP:
            dt = loop[LP_DT]
            status = run_step(
                F=F,
                I=I,
                S=S,
                q=Q[k],
                pd=d[0:3],
                Rd=d[3:12].reshape((3, 3)),
                vd=d[12:15],
                wd=d[15:18],
                dt=dt,
                time=loop[LP_COUNT] * dt,
                q7d=d[18],
                q7dot=d[19],
                feed_forward=True,
                values=values,
                python=python,
                fk=fk,
            )
            if status == PYTHON:
                return k, NEED_PYTHON
        phase = START
        code = _record(
            F=F,
            I=I,
            loop=loop,
            k=k,
            Q=Q,
            QD=QD,
            E=E,
            J=J,
            SIG=SIG,
            record=record,
            active=active,
            mins=mins,
            pair_group=pair_group,
        )
        if timed:
            times[k] = _now(ts) - loop[LP_T0]
        if code != DONE:
            return k, code
        k += 1
    return k - 1, DONE
