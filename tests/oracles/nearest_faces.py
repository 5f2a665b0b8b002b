"""trimesh's closest points and signed distances on far fewer candidate faces: the oracles' own copy of
:class:`robosculpt.task.mesh.exact.NearestFaces` (an oracle does not run the package's code), held to trimesh by
tests/task/mesh/test_nearest.py.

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

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NearestFaces"]

#: Size classes of the faces (a factor of 2 apart in their boxes' half-diagonals; the smallest holds all below): a
#: few long slivers widen only their own class's search.
SIZE_CLASSES = 12
#: Boxes asked of the k-d tree at first for each point (doubled for the points that have more within reach).
K_FIRST = 48


class NearestFaces:
    """Closest points of a trimesh mesh (:meth:`closest_point`, :meth:`signed_distance`: trimesh's answers)."""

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


def closest_point(mesh: Any, points: np.ndarray, chunk: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`trimesh.proximity.closest_point`'s answer (closest points, distances, faces), ``chunk`` points at a time."""
    near, points = NearestFaces(mesh), np.asarray(points, dtype=np.float64).reshape(-1, 3)
    parts = [near.closest_point(points[i : i + chunk]) for i in range(0, len(points), chunk)] or [near.closest_point(points)]
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))  # type: ignore[return-value]


def signed_distance(mesh: Any, points: np.ndarray, chunk: int = 2000) -> np.ndarray:
    """:func:`trimesh.proximity.signed_distance`'s answer (+ inside), ``chunk`` points at a time."""
    near, points = NearestFaces(mesh), np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([near.signed_distance(points[i : i + chunk]) for i in range(0, len(points), chunk)] or [np.zeros(0)])
