"""The cut's measures on exact geometry and on a coarser voxel grid: overcut depth, critical distances, residual
thickness, the reachable volume (the cavity's opening by the burr's ball) and the removed / residual surfaces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._distance import MeshDistance
from .scene import CutScene

__all__ = ["Coarse", "wall_faces", "overcut_depth", "critical_distances", "residual_distance", "reachable_share", "surface"]

#: Pitch (m) of the coarser grid of the reachable volume and of the shaft's screening (at least the simulation's voxel).
COARSE_PITCH = 2e-4
#: Most faces of each surface for the view (the surfaces' pitch is chosen from the cavity's area to stay under it).
MAX_SURFACE_FACES = 100_000


@dataclass(frozen=True)
class Coarse:
    """A voxel grid in the access frame: centres ``origin + pitch * (a, b, k)``, shape ``shape``."""

    origin: np.ndarray
    pitch: float
    shape: tuple[int, int, int]

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, pitch: float) -> Coarse:
        shape = tuple(int(s) for s in np.maximum(np.ceil((hi - lo) / pitch).astype(int) + 1, 2))
        return cls(np.asarray(lo, dtype=float), float(pitch), (shape[0], shape[1], shape[2]))

    def points(self, index: np.ndarray) -> np.ndarray:
        return self.origin + self.pitch * np.asarray(index, dtype=float)


def wall_faces(scene: CutScene) -> np.ndarray:
    """The cavity's faces less its cap (those on the skull's plane looking out of it): the wall the burr must not pass."""
    lv = scene.local_vertices
    tri = lv[scene.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    a, b, _ = scene.skull
    up = np.array([-a, -b, 1.0]) / np.sqrt(a * a + b * b + 1.0)
    tol = 1e-4 * float(np.ptp(lv, axis=0).max())
    on = np.abs(tri[..., 2] - scene.skull_height(tri[..., 0], tri[..., 1])).max(axis=1) < tol
    return scene.faces[~(on & (normal @ up > 0.9))]


def overcut_depth(
    scene: CutScene, distance: MeshDistance, centres_local: np.ndarray, inside: np.ndarray, active: np.ndarray
) -> tuple[float, np.ndarray, int]:
    """The deepest removal into the wall: max over the active burr centres of r - d (d the exact signed distance to the
    cavity mesh, + inside), its point (local) and sample; 0 (and the closest approach) when the burr never reached past
    the wall.

    Args:
        distance: the cavity mesh's exact distance (local frame).
        centres_local: (n, 3) burr centres, access frame.
        inside: (n,) whether each centre's column puts it in the cavity (the sign beyond the search's reach).
        active: (n,) the samples whose ball reaches the material (below the skull).
    """
    r = scene.burr_radius
    idx = np.flatnonzero(active)
    if len(idx) == 0:
        return 0.0, np.full(3, np.nan), -1
    pts = centres_local[idx]
    d, near = distance.signed(pts, reach=r * 1.5)
    far = ~np.isfinite(d)
    out = far & ~inside[idx]
    if out.any():  # a centre in the bone beyond the reach: its whole distance
        d[out], near[out] = distance.signed(pts[out], reach=np.inf)
    d[far & inside[idx]] = np.inf
    over = pts[:, 2] > scene.skull_height(pts[:, 0], pts[:, 1])  # above the opening: the side from the columns
    d[over] = np.where(inside[idx][over], 1.0, -1.0) * np.abs(d[over])
    depth = r - d
    with np.errstate(invalid="ignore", divide="ignore"):
        point = pts + r * (near - pts) / d[:, None]
    depth[~(point[:, 2] <= scene.skull_height(point[:, 0], point[:, 1]))] = -np.inf  # the deepest point in the air
    k = int(np.argmax(depth))
    if not np.isfinite(depth[k]):
        return 0.0, np.full(3, np.nan), -1
    point = point[k]
    return max(float(depth[k]), 0.0), point, int(idx[k])


def critical_distances(
    scene: CutScene, centres_world: np.ndarray, t: np.ndarray, active: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per critical structure, min over the active burr centres of d(c, structure) - r (exact; negative inside) and
    its time (inf, inf: no active sample within reach, r + margin + 5 mm)."""
    r = scene.burr_radius
    idx = np.flatnonzero(active)
    dist, when = np.full(len(scene.structures), np.inf), np.full(len(scene.structures), np.inf)
    for s, structure in enumerate(scene.structures):
        if len(idx) == 0:
            continue
        d, _ = MeshDistance(structure.vertices, structure.faces).signed(centres_world[idx], reach=r + structure.margin + 5e-3)
        d = np.where(np.isfinite(d), -d - r, np.inf)  # + inside a structure: the burr's surface is inside it
        k = int(np.argmin(d))
        if np.isfinite(d[k]):
            dist[s], when[s] = float(d[k]), float(t[idx[k]])
    return dist, when


def residual_distance(points: np.ndarray, centres: np.ndarray, r: float) -> np.ndarray:
    """Distance (m) from each point to the union of balls of radius r at the centres (0 inside one)."""
    from scipy.spatial import cKDTree

    if len(centres) == 0:
        return np.full(len(points), np.inf)
    d, _ = cKDTree(centres).query(points, k=1)
    return np.maximum(np.asarray(d) - r, 0.0)


def reachable_share(lab: np.ndarray, pitch: float, r: float) -> float:
    """The share of the coarse grid's cavity voxels (bit 1) in the cavity's opening by a ball of radius r, the free
    space above the skull (bit 4 clear) counting as room for the ball."""
    from scipy.ndimage import distance_transform_edt

    cavity = (lab & 1) != 0
    free = cavity | ((lab & 4) == 0)
    padded = np.pad(free, 1, constant_values=False)
    centres = distance_transform_edt(padded, sampling=pitch)[1:-1, 1:-1, 1:-1] >= r
    if not centres.any():
        return 0.0
    reach = distance_transform_edt(~centres, sampling=pitch) <= r
    n = int(cavity.sum())
    return float((reach & cavity).sum()) / n if n else 0.0


def surface(mask: np.ndarray, grid: Coarse) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of a voxel mask (marching cubes at 0.5 on the padded indicator): (vertices (local, m), faces)."""
    from skimage.measure import marching_cubes

    if mask.sum() == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    padded = np.pad(mask.astype(np.float32), 1)
    verts, faces, _, _ = marching_cubes(padded, level=0.5)
    return grid.points(verts - 1.0), faces.astype(np.int64)
