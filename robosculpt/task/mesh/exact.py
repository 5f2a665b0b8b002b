"""Exact clearances of the burr's centre, from the meshes themselves (issue 23): the planner's last word on a burr region.

The burr regions are first built from sections (:func:`~robosculpt.task.mesh.layers.burr_region`): the
cavity eroded by the burr's ball sampled at a few heights, which misses a ledge or a rim edge lying between
them by up to a few tenths of a millimetre. Their outlines are then checked against exact point-to-triangle
distances (trimesh's, on fewer candidate faces: :mod:`~robosculpt.task.mesh.nearest`) and pulled in where the ball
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
from .nearest import NearestFaces

__all__ = ["ExactClearance", "refine_region", "CAP_TOLERANCE", "OUTLINE_SPACING", "REFINE_ROUNDS"]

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
