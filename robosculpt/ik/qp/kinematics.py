"""The constrained step's forward kinematics in compiled code: every joint's placement and world Jacobian column.

A robot whose joints all have one degree of freedom about or along a fixed axis
(:class:`~robosculpt.model.chain.KinematicChain`: every robot :class:`~robosculpt.model.robot.Robot` loads, but
one whose tool sits on the world) needs no Pinocchio call in the step: :func:`joint_kinematics` composes, in
tree order, each joint's placement at zero with its motion (Rodrigues' formula for a revolute joint, a shift
along the axis for a prismatic one), as Pinocchio's ``forwardKinematics`` does, and writes each joint's column
of the Jacobian in Pinocchio's ``WORLD`` convention (the spatial velocity at the world origin, linear rows
first): (o_j x w_j, w_j) for a revolute joint of world axis w_j through o_j, (w_j, 0) for a prismatic one. The
outputs have the layout the step's kernels read from Pinocchio (:mod:`~robosculpt.ik.qp.placements`): ``P``
(njoints, 12), per joint the rotation column-major then the translation (m), joint 0 the world; ``Jw`` (6, nq).
The tests compare both with Pinocchio's ``computeJointJacobians`` to 1e-14.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...model.chain import KinematicChain
from ...model.robot import Robot

__all__ = ["CHAIN_COLUMNS", "chain_tables", "joint_kinematics"]

#: Per joint of the float table: the unit axis (3), the placement at zero, rotation row-major (9), translation (3).
CHAIN_COLUMNS = 15


def chain_tables(robot: Robot) -> tuple[np.ndarray, np.ndarray] | None:
    """(floats (nq, 15), ints (nq, 2): Pinocchio parent index and 1 for prismatic) of the robot's joints, or None
    when a joint is not of one degree of freedom on a fixed axis (the step then asks Pinocchio)."""
    chain = KinematicChain.of(robot)
    if chain is None:
        return None
    n = chain.nq
    table = np.zeros((n, CHAIN_COLUMNS))
    table[:, 0:3] = chain.axis
    table[:, 3:12] = chain.placement_rotation.reshape(n, 9)
    table[:, 12:15] = chain.placement_translation
    kinds = np.stack([chain.parent + 1, chain.prismatic.astype(np.int64)], axis=1)
    return table, np.ascontiguousarray(kinds, dtype=np.int64)


@njit(cache=True, nogil=True)
def joint_kinematics(q: np.ndarray, table: np.ndarray, kinds: np.ndarray, P: np.ndarray, Jw: np.ndarray) -> None:
    """Every joint's world placement into ``P`` and its WORLD Jacobian column into ``Jw`` (module docstring).

    Args:
        q: The joint values (rad, m), (nq,).
        table: Per joint (axis, placement rotation row-major, placement translation), (nq, 15).
        kinds: Per joint (Pinocchio index of its parent, 0 the world; 1 if prismatic), (nq, 2).
        P: Out: (nq + 1, 12) placements, column-major rotation then translation; row 0 the world.
        Jw: Out: (6, nq) joint Jacobian columns, WORLD convention.
    """
    n = q.shape[0]
    local = np.empty((3, 3))
    shift = np.empty(3)
    for a in range(12):
        P[0, a] = 0.0
    P[0, 0], P[0, 4], P[0, 8] = 1.0, 1.0, 1.0
    for j in range(n):
        u0, u1, u2 = table[j, 0], table[j, 1], table[j, 2]
        x = q[j]
        if kinds[j, 1]:
            for a in range(3):
                for b in range(3):
                    local[a, b] = table[j, 3 + 3 * a + b]
                shift[a] = table[j, 12 + a] + x * (table[j, 3 + 3 * a] * u0 + table[j, 4 + 3 * a] * u1 + table[j, 5 + 3 * a] * u2)
        else:  # placement times Rodrigues: c I + s [u]x + (1 - c) u u^T
            c, s = math.cos(x), math.sin(x)
            v = 1.0 - c
            m00, m01, m02 = c + v * u0 * u0, v * u0 * u1 - s * u2, v * u0 * u2 + s * u1
            m10, m11, m12 = v * u1 * u0 + s * u2, c + v * u1 * u1, v * u1 * u2 - s * u0
            m20, m21, m22 = v * u2 * u0 - s * u1, v * u2 * u1 + s * u0, c + v * u2 * u2
            for a in range(3):
                r0, r1, r2 = table[j, 3 + 3 * a], table[j, 4 + 3 * a], table[j, 5 + 3 * a]
                local[a, 0] = r0 * m00 + r1 * m10 + r2 * m20
                local[a, 1] = r0 * m01 + r1 * m11 + r2 * m21
                local[a, 2] = r0 * m02 + r1 * m12 + r2 * m22
                shift[a] = table[j, 12 + a]
        up, me = kinds[j, 0], j + 1
        for a in range(3):  # P stores the rotation column-major: R[a, b] = P[., a + 3 b]
            P[me, 9 + a] = P[up, 9 + a] + P[up, a] * shift[0] + P[up, a + 3] * shift[1] + P[up, a + 6] * shift[2]
            for b in range(3):
                P[me, a + 3 * b] = P[up, a] * local[0, b] + P[up, a + 3] * local[1, b] + P[up, a + 6] * local[2, b]
        w0 = P[me, 0] * u0 + P[me, 3] * u1 + P[me, 6] * u2
        w1 = P[me, 1] * u0 + P[me, 4] * u1 + P[me, 7] * u2
        w2 = P[me, 2] * u0 + P[me, 5] * u1 + P[me, 8] * u2
        if kinds[j, 1]:
            Jw[0, j], Jw[1, j], Jw[2, j] = w0, w1, w2
            Jw[3, j], Jw[4, j], Jw[5, j] = 0.0, 0.0, 0.0
        else:
            o0, o1, o2 = P[me, 9], P[me, 10], P[me, 11]
            Jw[0, j], Jw[1, j], Jw[2, j] = o1 * w2 - o2 * w1, o2 * w0 - o0 * w2, o0 * w1 - o1 * w0
            Jw[3, j], Jw[4, j], Jw[5, j] = w0, w1, w2
