"""The desired sample at a path time tau, in compiled code: the task's samples, interpolated where the path slowed.

A constrained run advances the path time by alpha dt (:mod:`~robosculpt.ik.qp.stepper`), so that a slowed
path falls between the task's samples. Between samples k and k+1 (fraction f of the interval): positions,
rates and q7 linearly, the rotation as R_k exp(f log(R_k^T R_k+1)) -- the same rotation rate over the
interval as (5.26) assumes. The task travels to the kernels packed (:func:`pack_track`): per sample
p (3), R row-major (9), pdot (3), omega (3), q7, q7dot, :data:`TRACK_COLUMNS` numbers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["TRACK_COLUMNS", "ON_SAMPLE", "pack_track", "desired_into", "exp3", "log3"]

#: Numbers per packed sample (module docstring).
TRACK_COLUMNS = 20
#: Rotation angles (rad) below which exp3 and log3 use their Taylor series.
_SMALL = 1e-6
#: Samples' fraction below which tau counts as on a sample (the path time's rounding).
ON_SAMPLE = 1e-9


def pack_track(p: np.ndarray, R: np.ndarray, v: np.ndarray, w: np.ndarray, q7: np.ndarray, q7dot: np.ndarray) -> np.ndarray:
    """The samples (n of each: (n, 3), (n, 3, 3), (n, 3), (n, 3), (n,), (n,)) packed as (n, 20) (module docstring)."""
    n = len(q7)
    out = np.empty((n, TRACK_COLUMNS))
    out[:, 0:3], out[:, 3:12], out[:, 12:15] = p, np.reshape(R, (n, 9)), v
    out[:, 15:18], out[:, 18], out[:, 19] = w, q7, q7dot
    return out


@njit(cache=True, nogil=True)
def exp3(w0: float, w1: float, w2: float, R: np.ndarray) -> None:
    """R = exp([w]x) (Rodrigues; a Taylor series below 1e-6 rad)."""
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    t = math.sqrt(t2)
    if t < _SMALL:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    R[0, 0], R[0, 1], R[0, 2] = 1.0 - b * (w1 * w1 + w2 * w2), b * w0 * w1 - a * w2, b * w0 * w2 + a * w1
    R[1, 0], R[1, 1], R[1, 2] = b * w0 * w1 + a * w2, 1.0 - b * (w0 * w0 + w2 * w2), b * w1 * w2 - a * w0
    R[2, 0], R[2, 1], R[2, 2] = b * w0 * w2 - a * w1, b * w1 * w2 + a * w0, 1.0 - b * (w0 * w0 + w1 * w1)


@njit(cache=True, nogil=True)
def log3(R: np.ndarray, w: np.ndarray) -> None:
    """w = log(R)^v, |w| in [0, pi]: the angle by atan2 (exact near 0), the axis from R's symmetric part near pi."""
    s0, s1, s2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    sin = 0.5 * math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    cos = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    t = math.atan2(sin, cos)
    if cos > -0.5:  # theta < 2 pi / 3: the skew part is well conditioned
        k = 0.5 * (1.0 + t * t / 6.0) if t < _SMALL else 0.5 * t / sin
        w[0], w[1], w[2] = k * s0, k * s1, k * s2
        return
    i = 0  # near pi: the axis from R + R^T = 2 cos I + 2 (1 - cos) u u^T, by its largest diagonal entry
    for a in range(1, 3):
        if R[a, a] > R[i, i]:
            i = a
    d = 1.0 - cos
    u = np.empty(3)
    u[i] = math.sqrt(max((R[i, i] - cos) / d, 0.0))
    for a in range(3):
        if a != i:
            u[a] = 0.5 * (R[a, i] + R[i, a]) / (d * u[i])
    sign = 1.0 if u[0] * s0 + u[1] * s1 + u[2] * s2 >= 0.0 else -1.0
    norm = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
    for a in range(3):
        w[a] = sign * t * u[a] / norm


@njit(cache=True, nogil=True)
def desired_into(track: np.ndarray, first: int, samples: int, rate: float, tau: float, out: np.ndarray) -> None:
    """The desired sample at path time ``tau`` (s) of a task of ``samples`` samples at ``rate`` (Hz), into ``out``
    (20 numbers, the packed layout): the sample where tau is one, else interpolated (module docstring). ``track``
    holds the packed samples ``first``, ``first + 1``, ... (all of them, or the one or two tau needs)."""
    x = max(tau * rate, 0.0)
    i = int(math.floor(x + ON_SAMPLE))
    f = x - i
    if i >= samples - 1 or f < ON_SAMPLE:
        i = min(i, samples - 1) - first
        for c in range(TRACK_COLUMNS):
            out[c] = track[i, c]
        return
    i -= first
    for c in range(TRACK_COLUMNS):
        out[c] = (1.0 - f) * track[i, c] + f * track[i + 1, c]
    Ri, Rj = track[i, 3:12].reshape((3, 3)), track[i + 1, 3:12].reshape((3, 3))
    D = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            D[a, b] = Ri[0, a] * Rj[0, b] + Ri[1, a] * Rj[1, b] + Ri[2, a] * Rj[2, b]
    w = np.empty(3)
    log3(D, w)
    exp3(f * w[0], f * w[1], f * w[2], D)
    for a in range(3):
        for b in range(3):
            out[3 + 3 * a + b] = Ri[a, 0] * D[0, b] + Ri[a, 1] * D[1, b] + Ri[a, 2] * D[2, b]
