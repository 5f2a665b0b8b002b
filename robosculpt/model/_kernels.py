"""numba kernels of the workspace maps: a serial chain's pose and Jacobian, and singular values, batched.

Both release the GIL (``nogil``), so threads of one process run them on every core, and are
cached on disk. :mod:`robosculpt.model.chain` and :mod:`robosculpt.model.measures` wrap them
(their inputs are checked there); nothing else calls them.

* :func:`chain_kinematics`: for each configuration, the world pose of every joint frame
  (placement then joint motion, in tree order), the tool frame's pose, and the 6xN geometric
  Jacobian of the tool frame in world axes, linear rows first (Pinocchio's ``LOCAL_WORLD_ALIGNED``,
  (D.6)): column j is (w_j x (p_tool - p_j), w_j) for a revolute joint, (w_j, 0) for a prismatic one.
* :func:`jacobi_singular_values`: one-sided Jacobi (Hestenes) on ``LANES`` matrices at a time,
  so that the rotations of different matrices run side by side in the CPU's vector units. The
  singular values come out to a relative accuracy of a few eps, also where sigma_min is small.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Matrices rotated side by side by :func:`jacobi_singular_values` (a vector unit's work per rotation).
LANES = 64

#: Largest |cos| between two vectors that counts as orthogonal, per unit of their length (x eps).
_ORTHOGONAL = 2.220446049250313e-16


@njit(cache=True, nogil=True, error_model="numpy")
def chain_kinematics(
    q: np.ndarray,
    parent: np.ndarray,
    q_index: np.ndarray,
    prismatic: np.ndarray,
    axis: np.ndarray,
    placement_rotation: np.ndarray,
    placement_translation: np.ndarray,
    tool_joint: int,
    tool_rotation: np.ndarray,
    tool_translation: np.ndarray,
    moves_tool: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    jacobian: np.ndarray,
) -> None:
    """Tool pose and Jacobian of each row of ``q`` (n, nq), written into the outputs.

    Joints are in tree order (``parent[j] < j``, -1 for the world). ``axis`` (nj, 3) is each
    joint's unit axis in its own frame; ``placement_*`` the joint frame in its parent's at zero;
    ``tool_*`` the tool frame in the frame of joint ``tool_joint``; ``moves_tool`` (nj,) marks the
    joints on the tool's branch. Outputs: position (n, 3) m, rotation (n, 3, 3), jacobian (n, 6, nq).
    """
    n = q.shape[0]
    nj = parent.shape[0]
    frame_rotation = np.empty((nj, 3, 3))
    frame_origin = np.empty((nj, 3))
    motion = np.empty((3, 3))
    local = np.empty((3, 3))
    shift = np.empty(3)
    for k in range(n):
        for j in range(nj):
            x = q[k, q_index[j]]
            u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]
            if prismatic[j]:
                for a in range(3):
                    for b in range(3):
                        local[a, b] = placement_rotation[j, a, b]
                for a in range(3):
                    shift[a] = placement_translation[j, a] + x * (
                        placement_rotation[j, a, 0] * u0 + placement_rotation[j, a, 1] * u1 + placement_rotation[j, a, 2] * u2
                    )
            else:  # Rodrigues: c I + s [u]x + (1 - c) u u^T
                c, s = math.cos(x), math.sin(x)
                v = 1.0 - c
                motion[0, 0], motion[0, 1], motion[0, 2] = c + v * u0 * u0, v * u0 * u1 - s * u2, v * u0 * u2 + s * u1
                motion[1, 0], motion[1, 1], motion[1, 2] = v * u1 * u0 + s * u2, c + v * u1 * u1, v * u1 * u2 - s * u0
                motion[2, 0], motion[2, 1], motion[2, 2] = v * u2 * u0 - s * u1, v * u2 * u1 + s * u0, c + v * u2 * u2
                for a in range(3):
                    for b in range(3):
                        local[a, b] = (
                            placement_rotation[j, a, 0] * motion[0, b]
                            + placement_rotation[j, a, 1] * motion[1, b]
                            + placement_rotation[j, a, 2] * motion[2, b]
                        )
                    shift[a] = placement_translation[j, a]
            up = parent[j]
            if up < 0:
                for a in range(3):
                    frame_origin[j, a] = shift[a]
                    for b in range(3):
                        frame_rotation[j, a, b] = local[a, b]
            else:
                s0, s1, s2 = shift[0], shift[1], shift[2]
                for a in range(3):
                    frame_origin[j, a] = frame_origin[up, a] + (
                        frame_rotation[up, a, 0] * s0 + frame_rotation[up, a, 1] * s1 + frame_rotation[up, a, 2] * s2
                    )
                    for b in range(3):
                        frame_rotation[j, a, b] = (
                            frame_rotation[up, a, 0] * local[0, b]
                            + frame_rotation[up, a, 1] * local[1, b]
                            + frame_rotation[up, a, 2] * local[2, b]
                        )
        t = tool_joint
        for a in range(3):
            position[k, a] = frame_origin[t, a] + (
                frame_rotation[t, a, 0] * tool_translation[0]
                + frame_rotation[t, a, 1] * tool_translation[1]
                + frame_rotation[t, a, 2] * tool_translation[2]
            )
            for b in range(3):
                rotation[k, a, b] = (
                    frame_rotation[t, a, 0] * tool_rotation[0, b]
                    + frame_rotation[t, a, 1] * tool_rotation[1, b]
                    + frame_rotation[t, a, 2] * tool_rotation[2, b]
                )
        for a in range(6):
            for col in range(jacobian.shape[2]):
                jacobian[k, a, col] = 0.0
        for j in range(nj):
            if not moves_tool[j]:
                continue
            col = q_index[j]
            u0, u1, u2 = axis[j, 0], axis[j, 1], axis[j, 2]  # the axis in world axes: w = R_j u
            w0 = frame_rotation[j, 0, 0] * u0 + frame_rotation[j, 0, 1] * u1 + frame_rotation[j, 0, 2] * u2
            w1 = frame_rotation[j, 1, 0] * u0 + frame_rotation[j, 1, 1] * u1 + frame_rotation[j, 1, 2] * u2
            w2 = frame_rotation[j, 2, 0] * u0 + frame_rotation[j, 2, 1] * u1 + frame_rotation[j, 2, 2] * u2
            if prismatic[j]:
                jacobian[k, 0, col], jacobian[k, 1, col], jacobian[k, 2, col] = w0, w1, w2
            else:
                r0 = position[k, 0] - frame_origin[j, 0]
                r1 = position[k, 1] - frame_origin[j, 1]
                r2 = position[k, 2] - frame_origin[j, 2]
                jacobian[k, 0, col] = w1 * r2 - w2 * r1
                jacobian[k, 1, col] = w2 * r0 - w0 * r2
                jacobian[k, 2, col] = w0 * r1 - w1 * r0
                jacobian[k, 3, col], jacobian[k, 4, col], jacobian[k, 5, col] = w0, w1, w2


@njit(cache=True, nogil=True, error_model="numpy")
def _rotate_block(vectors: np.ndarray, max_sweeps: int, tolerance: float) -> bool:
    """Make the vectors (nv, length, LANES) of each lane orthogonal by plane rotations; True if it converged.

    Each sweep rotates every pair (p, r) by the angle that zeroes their dot product g, with
    Rutishauser's formulas; the squared norms a, b are computed at the start of a sweep and
    then follow the rotations (a - t g, b + t g), so a pair costs one dot product. A pair whose
    vectors are orthogonal in every lane is not rotated.
    """
    nv, length, _ = vectors.shape
    norm = np.empty((nv, LANES))
    dot = np.empty(LANES)
    cos_ = np.empty(LANES)
    sin_ = np.empty(LANES)
    shift = np.empty(LANES)
    for _sweep in range(max_sweeps):
        for p in range(nv):
            for lane in range(LANES):
                norm[p, lane] = 0.0
            for i in range(length):
                for lane in range(LANES):
                    norm[p, lane] += vectors[p, i, lane] * vectors[p, i, lane]
        skew = 0
        for p in range(nv - 1):
            for r in range(p + 1, nv):
                for lane in range(LANES):
                    dot[lane] = 0.0
                for i in range(length):
                    for lane in range(LANES):
                        dot[lane] += vectors[p, i, lane] * vectors[r, i, lane]
                pair_skew = 0
                for lane in range(LANES):
                    aa, bb, g = norm[p, lane], norm[r, lane], dot[lane]
                    pair_skew += 1 if g * g > tolerance * aa * bb else 0
                    d = bb - aa
                    den = abs(d) + math.sqrt(d * d + 4.0 * g * g)
                    tangent = math.copysign(2.0, d) * g / den if den > 0.0 else 0.0
                    c = 1.0 / math.sqrt(1.0 + tangent * tangent)
                    cos_[lane] = c
                    sin_[lane] = c * tangent
                    shift[lane] = tangent * g
                if pair_skew == 0:
                    continue
                skew += pair_skew
                for lane in range(LANES):
                    norm[p, lane] = max(norm[p, lane] - shift[lane], 0.0)
                    norm[r, lane] += shift[lane]
                for i in range(length):
                    for lane in range(LANES):
                        x, y = vectors[p, i, lane], vectors[r, i, lane]
                        c, s = cos_[lane], sin_[lane]
                        vectors[p, i, lane] = c * x - s * y
                        vectors[r, i, lane] = s * x + c * y
        if skew == 0:
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def jacobi_singular_values(
    jacobian: np.ndarray, row_start: int, row_stop: int, augmented: bool, max_sweeps: int, sigma: np.ndarray
) -> int:
    """Singular values, descending, of M = J[row_start:row_stop] (with the row e_N^T below it if
    ``augmented``, (5.32)) for each J of ``jacobian`` (n, 6, N), into ``sigma`` (n, min(rows, N)).

    Each matrix is scaled by a power of two (exact) that brings its largest entry into [0.5, 1),
    so that squares neither overflow nor underflow. Returns the number of matrices whose
    rotations had not converged after ``max_sweeps`` sweeps.
    """
    n, _, cols = jacobian.shape
    rows = row_stop - row_start + (1 if augmented else 0)
    by_rows = rows < cols  # rotate the shorter side's vectors: M's rows, else its columns
    nv = rows if by_rows else cols
    length = cols if by_rows else rows
    tolerance = (length * _ORTHOGONAL) ** 2
    vectors = np.empty((nv, length, LANES))
    norms = np.empty(nv)
    exponent = np.zeros(LANES, dtype=np.int64)
    failed = 0
    for first in range(0, n, LANES):
        for lane in range(LANES):
            k = first + lane
            largest = 1.0 if augmented else 0.0
            for i in range(row_stop - row_start if k < n else 0):
                for j in range(cols):
                    largest = max(largest, abs(jacobian[k, row_start + i, j]))
            exponent[lane] = math.frexp(largest)[1]
            for i in range(rows):
                for j in range(cols):
                    if k >= n:
                        value = 0.0
                    elif i < row_stop - row_start:
                        value = jacobian[k, row_start + i, j]
                    else:
                        value = 1.0 if j == cols - 1 else 0.0
                    value = math.ldexp(value, -exponent[lane])
                    if by_rows:
                        vectors[i, j, lane] = value
                    else:
                        vectors[j, i, lane] = value
        if not _rotate_block(vectors, max_sweeps, tolerance):
            failed += min(LANES, n - first)
        for lane in range(min(LANES, n - first)):
            for p in range(nv):
                s = 0.0
                for i in range(length):
                    s += vectors[p, i, lane] * vectors[p, i, lane]
                norms[p] = math.ldexp(math.sqrt(s), exponent[lane])
            for p in range(1, nv):  # insertion sort, descending (nv <= 7)
                v = norms[p]
                i = p - 1
                while i >= 0 and norms[i] < v:
                    norms[i + 1] = norms[i]
                    i -= 1
                norms[i + 1] = v
            for p in range(nv):
                sigma[first + lane, p] = norms[p]
    return failed
