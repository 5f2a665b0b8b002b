"""trimesh's closest points and signed distances in chunks, asked of the package's
:class:`robosculpt.task.mesh.exact.NearestFaces`: trimesh's own candidate distances and choice on far fewer candidate
faces, held to :func:`trimesh.proximity.closest_point` and :func:`trimesh.proximity.signed_distance` on four meshes by
tests/task/mesh/test_nearest.py. The candidates' selection is the one piece of the package an oracle shares with the
planner; trimesh computes every distance.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robosculpt.task.mesh.exact import NearestFaces

__all__ = ["NearestFaces", "closest_point", "signed_distance"]


def closest_point(mesh: Any, points: np.ndarray, chunk: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`trimesh.proximity.closest_point`'s answer (closest points, distances, faces), ``chunk`` points at a time."""
    near, points = NearestFaces(mesh), np.asarray(points, dtype=np.float64).reshape(-1, 3)
    parts = [near.closest_point(points[i : i + chunk]) for i in range(0, len(points), chunk)] or [near.closest_point(points)]
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))  # type: ignore[return-value]


def signed_distance(mesh: Any, points: np.ndarray, chunk: int = 2000) -> np.ndarray:
    """:func:`trimesh.proximity.signed_distance`'s answer (+ inside), ``chunk`` points at a time."""
    near, points = NearestFaces(mesh), np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([near.signed_distance(points[i : i + chunk]) for i in range(0, len(points), chunk)] or [np.zeros(0)])
