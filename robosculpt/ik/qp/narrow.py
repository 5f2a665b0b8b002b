"""The collision dampers' narrow phase inside the step's kernel: each near pair's distance and witness points.

After the broad phase (:func:`robosculpt.ik.qp.kernels.assemble`) lists the near pairs, each is measured by
its mode (:data:`robosculpt.model.collision.PAIR_MODES`): two convex shapes by GJK
(:func:`robosculpt.model.convex_distance.convex_distance`), a robot shape against a mesh head by the head's
signed-distance field (:mod:`robosculpt.model.field_distance`), and anything else (a mesh link, a second
field) by coal from Python. A convex pair whose cores intersect (penetration) falls back to coal too, whose EPA
gives the depth. The geometries' world poses are their joints'
placements (Pinocchio's ``oMi``, read in place) times their fixed placements.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...model.collision import PAIR_MODES
from ...model.convex_distance import BEYOND, EXACT, WORK_SIZE, convex_distance_into
from ...model.field_distance import distances_into as field_distances
from .jacobians import pose

__all__ = ["FIELD_SIZE", "WORK", "narrow_phase"]

#: The field's constants in the ``field`` slot: origin (3), pitch, rotation (9, row-major), translation (3).
FIELD_SIZE = 16
_CONVEX, _FIELD = PAIR_MODES["convex"], PAIR_MODES["field"]
#: The scratch floats of :func:`narrow_phase`: poses, one shape's arrays for the field, GJK's own.
WORK = 59 + WORK_SIZE


@njit(cache=True, nogil=True)
def _geometry_pose(P: np.ndarray, joint: int, place: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
    """World pose of a geometry: oMi[joint] times its placement (``place``: rotation row-major, translation)."""
    pose(P, joint, place[0:9].reshape((3, 3)), place[9:12], R, t)


@njit(cache=True, nogil=True)
def narrow_phase(
    P: np.ndarray,
    near: np.ndarray,
    count: int,
    pair_geoms: np.ndarray,
    pair_mode: np.ndarray,
    shape_kind: np.ndarray,
    shape_joint: np.ndarray,
    shape_size: np.ndarray,
    shape_place: np.ndarray,
    field: np.ndarray,
    values: np.ndarray,
    D: np.ndarray,
    W: np.ndarray,
    fallback: np.ndarray,
    guess: np.ndarray,
    influence: float,
    work: np.ndarray,
    kinds: np.ndarray,
) -> int:
    """D[i], W[i] (p_a, p_b, normal from a to b) of the ``count`` near pairs; the indices i left for coal go to
    ``fallback``. Returns how many. A convex pair found beyond ``influence`` gets in D a lower bound of its distance
    (enough for the broad phase, which keeps lower bounds) and no witness points (it gets no damper); ``guess``
    holds, per pair, GJK's last direction (its warm start). ``work`` (:data:`WORK`) and ``kinds`` (1) are scratch."""
    Ra, Rb, ta, tb = work[0:9].reshape((3, 3)), work[9:18].reshape((3, 3)), work[18:21], work[21:24]
    out, sizes, Rs, ts = work[24:34], work[34:37].reshape((1, 3)), work[37:46].reshape((1, 3, 3)), work[46:49].reshape((1, 3))
    d1, p1, p2, nrm = work[49:50], work[50:53].reshape((1, 3)), work[53:56].reshape((1, 3)), work[56:59].reshape((1, 3))
    gjk = work[59 : 59 + WORK_SIZE]
    left = 0
    for i in range(count):
        k = near[i]
        a, b = pair_geoms[k, 0], pair_geoms[k, 1]
        mode = pair_mode[k]
        if mode == _CONVEX:
            _geometry_pose(P, shape_joint[a], shape_place[a], Ra, ta)
            _geometry_pose(P, shape_joint[b], shape_place[b], Rb, tb)
            found = convex_distance_into(
                shape_kind[a], shape_size[a], Ra, ta, shape_kind[b], shape_size[b], Rb, tb, out, guess[k], influence, gjk
            )
            if found == EXACT or found == BEYOND:
                D[i] = out[0]
                if found == EXACT:
                    W[i, :] = out[1:10]
                continue
        elif mode == _FIELD:
            _geometry_pose(P, shape_joint[a], shape_place[a], Ra, ta)
            kinds[0] = shape_kind[a]
            sizes[0] = shape_size[a]
            Rs[0], ts[0] = Ra, ta
            Rf = field[4:13].reshape((3, 3))
            field_distances(values, field[0:3], field[3], Rf, field[13:16], kinds, sizes, Rs, ts, d1, p1, p2, nrm)
            D[i] = d1[0]
            W[i, 0:3], W[i, 3:6], W[i, 6:9] = p1[0], p2[0], nrm[0]
            continue
        fallback[left] = i
        left += 1
    return left
