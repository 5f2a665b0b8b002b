"""Exact clearances of the burr's centre, from the meshes themselves (issue 23): the planner's last word on a burr region.

The burr regions are first built from sections (:func:`~robosculpt.task.mesh.layers.burr_region`): the
cavity eroded by the burr's ball sampled at a few heights, which misses a ledge or a rim edge lying between
them by up to a few tenths of a millimetre. Their outlines are then checked against exact point-to-triangle
distances (trimesh's, on fewer candidate faces: :class:`NearestFaces`) and pulled in where the ball
would reach the bone or a critical structure's margin (:func:`refine_region`). The distance of a point to the bone,
the region below the skull's plane outside the cavity (m, + in the cavity or the air above it):

* below the skull's plane: the distance to the cavity's wall (its faces but the cap's), + inside the cavity;
* above it: the least of the distance to the wall and to the skull's plane outside the opening
  (``hypot(height, distance to the rim)`` over the opening, the height outside it).

A critical structure's clearance is its exact signed distance (+ outside) less its margin.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .cavity import MeshCavity
from .distance_field import CavityFields

__all__ = ["ExactClearance", "NearestFaces", "refine_region", "CAP_TOLERANCE", "OUTLINE_SPACING", "REFINE_ROUNDS"]

#: A face lies on the cap when its vertices are within this (m) of the skull's plane and it looks up.
CAP_TOLERANCE = 2e-5
#: Spacing (m) of the points checked along a region's outline: between two of them the clearance is at most half of
#: it below theirs (distances are 1-Lipschitz).
OUTLINE_SPACING = 7e-5
#: Points a trimesh distance query at a time (its candidate faces are held in memory at once).
CHUNK = 500
#: Where the distance fields say a burr is clear by more than this (m; their error is under 0.2 mm), their value stands.
NEAR = 5e-4
#: Most rounds of pulling an outline in (each removes, around each point found too close, the disc of points that are
#: certainly too close, then checks the new outline).
REFINE_ROUNDS = 6
#: Size classes of the faces (a factor of 2 apart in their boxes' half-diagonals; the smallest holds all below): a
#: few long slivers widen only their own class's search.
SIZE_CLASSES = 12
#: Boxes asked of the k-d tree at first for each point (doubled for the points that have more within reach).
K_FIRST = 48


class NearestFaces:
    """Closest points of a trimesh mesh (:meth:`closest_point`, :meth:`signed_distance`): trimesh's answers, with far
    fewer candidate faces (the planner's exact queries).

    :func:`trimesh.proximity.closest_point` bounds each point's distance by its nearest vertex's, ``u``, and tries every
    face whose bounding box meets the cube of half-width ``u`` about the point: for a point a burr's radius from a wall
    finely meshed, hundreds of faces, of which only those within ``u`` can be the nearest. Here the faces tried are
    those whose bounding box lies within ``sqrt(u^2 + 2 tol.merge)`` of the point (Euclidean), found by a k-d tree of
    the boxes' centres: every face that can be the nearest, and every one trimesh's choice between the nearest two
    looks at (it takes the second when the squared distances differ by less than ``tol.merge`` and the second's face
    faces the point more). Each candidate's closest point is trimesh's own (:func:`trimesh.triangles.closest_point`)
    and the choice is trimesh's, so that the distances are trimesh's, bit for bit, but where the second nearest
    distance is shared by several faces (a vertex's) and trimesh's pick among them is its sort's.
    """

    def __init__(self, mesh: Any):
        from scipy.spatial import cKDTree

        self.mesh = mesh
        tri = np.asarray(mesh.triangles, dtype=np.float64)
        self.triangles = tri
        self.lo, self.hi = tri.min(axis=1), tri.max(axis=1)
        centre = 0.5 * (self.lo + self.hi)
        radius = np.linalg.norm(0.5 * (self.hi - self.lo), axis=1)
        self.vertices = cKDTree(mesh.vertices[mesh.referenced_vertices])
        # the faces by size, a factor of 2 a class: each class a k-d tree of its boxes' centres and its largest radius
        size = np.floor(np.log2(np.maximum(radius, 1e-300) / max(float(radius.max(initial=0.0)), 1e-300)))
        self.classes = []
        for s in np.unique(np.maximum(size, -SIZE_CLASSES)):
            ids = np.flatnonzero(np.maximum(size, -SIZE_CLASSES) == s)
            self.classes.append((ids, cKDTree(centre[ids]), float(radius[ids].max())))

    def _candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index, face) pairs: every face within sqrt(u^2 + 2 tol.merge) of its point, by its bounding box."""
        from trimesh.constants import tol

        u = self.vertices.query(points)[0] + tol.merge  # trimesh's bound: the nearest vertex
        reach = np.sqrt(u * u + 2.0 * tol.merge)
        rows, faces = [], []
        for ids, tree, largest in self.classes:  # the k nearest centres within reach, k doubled where more lie there
            todo, k = np.arange(len(points)), min(K_FIRST, ids.size)
            while todo.size:
                bound = reach[todo] + largest
                dist, idx = tree.query(points[todo], k=k, distance_upper_bound=float(bound.max()))
                dist, idx = dist.reshape(len(todo), -1), idx.reshape(len(todo), -1)
                within = dist <= bound[:, None]
                full = within[:, -1] & (k < ids.size)
                hit = within & ~full[:, None]
                rows.append(np.broadcast_to(todo[:, None], hit.shape)[hit])
                faces.append(ids[idx[hit]])
                todo, k = todo[full], min(2 * k, ids.size)
        row, face = np.concatenate(rows), np.concatenate(faces)
        p = points[row]
        gap = np.maximum(self.lo[face] - p, 0.0) + np.maximum(p - self.hi[face], 0.0)
        keep = np.einsum("ij,ij->i", gap, gap) <= reach[row] ** 2
        row, face = row[keep], face[keep]
        order = np.lexsort((face, row))  # by point, then face: each point's candidates together
        return row[order], face[order]

    def closest_point(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(closest points (n, 3), distances (n,), faces (n,)), as :func:`trimesh.proximity.closest_point`."""
        from trimesh import triangles, util
        from trimesh.constants import tol

        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(points)
        if n == 0:
            return np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64)
        row, face = self._candidates(points)
        query_point = points[row]
        query_close = triangles.closest_point(self.triangles[face], query_point)
        query_vector = query_point - query_close
        query_distance = util.diagonal_dot(query_vector, query_vector)
        # the two nearest candidates of each point (a point with one: that one twice, as trimesh)
        order = np.lexsort((query_distance, row))
        start = np.searchsorted(row[order], np.arange(n))
        count = np.diff(np.append(start, len(row)))
        first = order[start]
        second = order[np.where(count > 1, start + 1, start)]
        idxs = np.column_stack([first, second])
        two_points = query_close[idxs]
        two_dists = query_distance[idxs]
        two_candidates = face[idxs]
        result_close = query_close[idxs[:, 0]]
        result_tid = two_candidates[:, 0].copy()
        result_distance = two_dists[:, 0].copy()
        check_distance = np.ptp(two_dists, axis=1) < tol.merge
        check_magnitude = np.all(np.abs(two_dists) > tol.merge, axis=1)
        c_mask = np.bitwise_and(check_distance, check_magnitude)
        normals = self.mesh.face_normals[two_candidates[c_mask]]
        vectors = query_vector[idxs[c_mask]] / two_dists[c_mask].reshape(-1, 2, 1) ** 0.5
        dots = (normals * vectors).sum(axis=2)
        c_idxs = dots.argmax(axis=1)
        result_tid[c_mask] = two_candidates[c_mask, c_idxs]
        result_distance[c_mask] = two_dists[c_mask, c_idxs]
        result_close[c_mask] = two_points[c_mask, c_idxs]
        result_distance **= 0.5
        return result_close, result_distance, result_tid

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (+ inside), as :func:`trimesh.proximity.signed_distance`."""
        from trimesh.constants import tol
        from trimesh.triangles import points_to_barycentric
        from trimesh.util import diagonal_dot

        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        closest, distance, triangle_id = self.closest_point(points)
        if not (distance > tol.merge).any():
            return distance
        nonzero = np.flatnonzero(distance > tol.merge)
        normals = self.mesh.face_normals[triangle_id]
        projection = points[nonzero] - (normals[nonzero].T * diagonal_dot(points[nonzero] - closest[nonzero], normals[nonzero])).T
        barycentric = points_to_barycentric(self.mesh.triangles[triangle_id[nonzero]], projection)
        ontriangle = ~(((barycentric < -tol.merge) | (barycentric > 1 + tol.merge)).any(axis=1))
        sign = np.sign(diagonal_dot(normals[nonzero[ontriangle]], points[nonzero[ontriangle]] - projection[ontriangle]))
        distance[nonzero[ontriangle]] *= -1.0 * sign
        inside = self.mesh.ray.contains_points(points[nonzero[~ontriangle]])
        sign = (inside.astype(int) * 2) - 1.0
        distance[nonzero[~ontriangle]] *= sign
        return distance


class ExactClearance:
    """Exact distances (m) of local points to the bone and to the critical structures of a cavity (module docstring)."""

    def __init__(self, cavity: MeshCavity, fields: CavityFields | None = None):
        import trimesh

        self.cavity = cavity
        self.fields = fields
        local, faces = cavity.local_vertices, cavity.faces
        a, b, c = np.asarray(cavity.skull, dtype=float)
        tri = local[faces]
        on_plane = np.abs(tri[:, :, 2] - (a * tri[:, :, 0] + b * tri[:, :, 1] + c)) < CAP_TOLERANCE
        mesh = cavity.local_mesh
        cap = on_plane.all(axis=1) & (mesh.face_normals[:, 2] > 0.9)
        self.wall = NearestFaces(trimesh.Trimesh(local, faces[~cap], process=False))
        self.norm = float(np.sqrt(1.0 + a * a + b * b))
        self.critical = [
            (trimesh.Trimesh(cavity.to_local(s.vertices), s.faces, process=False), float(s.margin)) for s in cavity.critical
        ]
        self._critical = [(NearestFaces(mesh), margin) for mesh, margin in self.critical]

    @functools.cached_property
    def _opening(self) -> Any:
        return self.cavity.opening

    def bone(self, local: np.ndarray) -> np.ndarray:
        """Signed distance (m) of local points (N, 3) to the bone: + in the cavity or the air above it."""
        import shapely

        local = np.asarray(local, dtype=float).reshape(-1, 3)
        if not len(local):
            return np.zeros(0)
        d_wall = np.concatenate([self.wall.closest_point(local[i : i + CHUNK])[1] for i in range(0, len(local), CHUNK)])
        a, b, c = self.cavity.skull
        h = (local[:, 2] - (a * local[:, 0] + b * local[:, 1] + c)) / self.norm
        above = h > 0.0
        out = np.empty(len(local))
        below = ~above
        if below.any():
            probe = local[below].copy()  # containment by rays is unreliable within a hair of the cap: decided lower
            probe[:, 2] = np.minimum(probe[:, 2], probe[:, 2] - h[below] * self.norm - CAP_TOLERANCE)
            inside = self.cavity.local_mesh.contains(probe)
            out[below] = np.where(inside, d_wall[below], -np.minimum(d_wall[below], -h[below]))
        if above.any():
            x, y = local[above, 0], local[above, 1]
            over = shapely.contains_xy(self._opening, x, y)
            d_out = np.where(over, shapely.distance(self._opening.boundary, shapely.points(x, y)), 0.0)
            out[above] = np.minimum(d_wall[above], np.hypot(h[above], d_out))
        return out

    def critical_clearance(self, local: np.ndarray) -> np.ndarray:
        """min over the critical structures of (signed distance - margin), m, at local points (N, 3); +inf if none."""
        local = np.asarray(local, dtype=float).reshape(-1, 3)
        out = np.full(len(local), np.inf)
        for nearest, margin in self._critical:
            if len(local):
                d = np.concatenate([nearest.signed_distance(local[i : i + CHUNK]) for i in range(0, len(local), CHUNK)])
                out = np.minimum(out, -d - margin)
        return out

    def burr(self, local: np.ndarray, radius: float) -> np.ndarray:
        """Clearance (m) of a burr of ``radius`` centred at local points (N, 3): the least of its distance to the bone
        and to each critical structure's margin, less the radius; < 0 where the ball cuts what it must not.

        With the cavity's distance fields, the exact distances are asked only where the fields' value is within
        :data:`NEAR` of the radius (elsewhere the fields' value stands: it is clear by far more than their error).
        """
        local = np.asarray(local, dtype=float).reshape(-1, 3)
        if self.fields is None:
            return np.minimum(self.bone(local), self.critical_clearance(local)) - radius
        bone = self.fields.bone_distance(local)
        crit = self.fields.critical_clearance(local)
        near = bone - radius < NEAR
        bone[near] = self.bone(local[near])
        near = crit - radius < NEAR
        crit[near] = self.critical_clearance(local[near])
        return np.minimum(bone, crit) - radius


#: The clearances that decide what is removed are floored to this (m): on the safe side, and far above float rounding.
DECISION_QUANTUM = 1e-7


def refine_region(region: Any, height: float, clearance: Any, *, accept: float, spacing: float = OUTLINE_SPACING) -> Any:
    """``region`` (shapely, local x, y at ``height``) with what is too close removed, until its outline keeps
    ``clearance(points) >= accept / 2`` (m) at points ``spacing`` apart (or :data:`REFINE_ROUNDS` rounds); between
    them it is at least ``accept / 2 - spacing / 2``.

    ``clearance`` is 1-Lipschitz (a distance less a constant): where it is c < accept / 2 at a point p, every point
    within accept - c of p has clearance below accept, and the disc of that radius (and half a spacing) is removed.
    """
    import shapely

    for _ in range(REFINE_ROUNDS):
        if region.is_empty:
            return region
        outline = shapely.segmentize(region.boundary, spacing)
        xy = shapely.get_coordinates(outline)
        if not len(xy):
            return region
        # floored to DECISION_QUANTUM: a mesh moved by float rounding (5e-10 m, the same file in metres and in mm)
        # decides the same points, unless one lies within that rounding of a multiple of the quantum
        c = np.floor(clearance(np.column_stack([xy, np.full(len(xy), height)])) / DECISION_QUANTUM) * DECISION_QUANTUM
        bad = c < 0.5 * accept  # what the sections left within the tolerance is kept (it is accept by construction)
        if not bad.any():
            return region
        discs = shapely.buffer(shapely.points(xy[bad]), accept - c[bad] + 0.5 * spacing, quad_segs=2)  # octagons in the discs
        region = region.difference(shapely.union_all(discs))
    return region
