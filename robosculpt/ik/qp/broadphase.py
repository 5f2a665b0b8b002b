"""The collision dampers' broad phase: per pair, how fast its distance can shrink (m/s) at the joints' speed limits.

A pair's distance changes only through the joints that move one of its bodies relative to the other: in the
frame of the bodies' deepest common ancestor, the joints both share move them together. So, with v_c the speed
bound of joint c and S(j) the joints that support body j, the distance of geometries g_a (body a) and g_b
(body b) changes at most at::

    sum_{c in S(b) \\ S(a)} v_c r(c, g_b) + sum_{c in S(a) \\ S(b)} v_c r(c, g_a)

where r(c, g) bounds, over every configuration, the distance from joint c's axis to the points of g (revolute;
1 for a prismatic joint): the lengths of the joint placements from c to g's body, the strokes of the prismatic
joints between, and g's bounding sphere about its body's origin. A pair last measured at d_0 at time t_0 cannot
come within the influence distance before t_0 + (d_0 - d_i) / speed, so it is not measured before then
(:class:`~robosculpt.ik.qp.constraints.CollisionAvoidance` keeps these lower bounds).
"""

from __future__ import annotations

import numpy as np

from ...model.collision import CollisionScene

__all__ = ["pair_speed_bounds"]


def pair_speed_bounds(scene: CollisionScene, v_max: np.ndarray) -> np.ndarray | None:
    """Per pair of ``scene``, the largest rate (m/s) at which its distance can shrink with |qdot| <= v_max;
    None when a joint is neither revolute nor prismatic with one degree of freedom (then the caller keeps
    the whole robot's bound)."""
    model = scene.robot.model
    nj = model.njoints
    kinds = [model.joints[j].shortname() for j in range(1, nj)]
    if any(model.joints[j].nv != 1 for j in range(1, nj)) or not all(k.startswith(("JointModelR", "JointModelP")) for k in kinds):
        return None
    prismatic = np.array([False] + [k.startswith("JointModelP") for k in kinds])
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    stroke = np.zeros(nj)
    for j in range(1, nj):
        if prismatic[j]:
            i = model.joints[j].idx_q
            stroke[j] = max(abs(float(lower[i])), abs(float(upper[i])))
    speed = np.zeros(nj)
    speed[1:] = np.asarray(v_max, dtype=float)
    gm = scene.geom_model
    reach_in_body = np.zeros(gm.ngeoms)  # bounding sphere of each geometry about its body's origin
    for g, obj in enumerate(gm.geometryObjects):
        shape = obj.geometry
        shape.computeLocalAABB()
        centre = obj.placement.rotation @ np.asarray(shape.aabb_center) + obj.placement.translation
        reach_in_body[g] = float(np.linalg.norm(centre)) + float(shape.aabb_radius)
    placement = np.array([float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(nj)])
    supports = [set(int(s) for s in model.supports[j]) - {0} for j in range(nj)]
    parents = list(model.parents)

    def reach(c: int, g: int) -> float:
        """Bound on the distance from joint c's axis (a joint supporting g's body) to the points of g."""
        j, r = int(gm.geometryObjects[g].parentJoint), reach_in_body[g]
        while j != c:  # the placements and strokes from c down to g's body
            r += placement[j] + stroke[j]
            j = parents[j]
        return r

    def rate(g: int, others: set[int]) -> float:
        j = int(gm.geometryObjects[g].parentJoint)
        return sum(speed[c] * (1.0 if prismatic[c] else reach(c, g)) for c in supports[j] - others)

    out = np.zeros(len(scene.pairs))
    for k, (a, b) in enumerate(scene.pairs):
        ja, jb = int(gm.geometryObjects[a].parentJoint), int(gm.geometryObjects[b].parentJoint)
        out[k] = rate(a, supports[jb]) + rate(b, supports[ja])
    return out
