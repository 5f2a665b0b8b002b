"""A mesh plan judged on exact geometry (issue 23), never on the planner's distance fields.

The bone is what lies below the skull's plane outside the cavity. Distances come from trimesh's exact
point-to-triangle queries on the cavity's wall (the cap's faces left out) and the skull plane outside
the opening, the opening taken as the union of the cap's faces seen from above (not the planner's section).
A shaft's clearance is the minimum over its axis, found by branch and bound on the 1-Lipschitz exact
distance (an interval [a, b] whose bound (d_a + d_b - |ab|) / 2 cannot beat the minimum found is dropped),
to within ``tol``. trimesh's queries are asked of :class:`oracles.nearest_faces.NearestFaces` (trimesh's answers on
fewer candidate faces).
"""

from __future__ import annotations

import numpy as np
import trimesh

from oracles.nearest_faces import NearestFaces


def closest_distance(mesh, points, chunk=500):
    """Unsigned exact distance (trimesh's) of points to a mesh's faces (a trimesh mesh or its :class:`NearestFaces`),
    in chunks (the candidate faces of a chunk are held at once)."""
    near = mesh if isinstance(mesh, NearestFaces) else NearestFaces(mesh)
    out = [near.closest_point(points[i : i + chunk])[1] for i in range(0, len(points), chunk)]
    return np.concatenate(out) if out else np.zeros(0)


class ExactBone:
    """Exact signed distance (m, + in the cavity or the air above it) to the bone of a mesh task's cavity."""

    def __init__(self, spec):
        cav = spec.cavity
        self.cavity = cav
        local = cav.local_vertices
        self.skull = np.asarray(cav.skull, dtype=float)
        tri = local[cav.faces]
        a, b, c = self.skull
        on_plane = np.abs(tri[:, :, 2] - (a * tri[:, :, 0] + b * tri[:, :, 1] + c)) < 2e-5
        up = trimesh.Trimesh(local, cav.faces, process=False).face_normals[:, 2] > 0.9
        cap = on_plane.all(axis=1) & up
        self.wall = trimesh.Trimesh(local, cav.faces[~cap], process=False)
        self.near_wall = NearestFaces(self.wall)
        self.solid = trimesh.Trimesh(local, cav.faces, process=False)
        from shapely.geometry import Polygon
        from shapely.ops import unary_union

        self.opening = unary_union([Polygon(t[:, :2]).buffer(1e-9) for t in tri[cap]]).buffer(-1e-9)
        self.norm = np.sqrt(1.0 + a * a + b * b)

    def distance(self, local: np.ndarray) -> np.ndarray:
        import shapely

        local = np.asarray(local, dtype=float).reshape(-1, 3)
        d_wall = closest_distance(self.near_wall, local)
        a, b, c = self.skull
        h = (local[:, 2] - (a * local[:, 0] + b * local[:, 1] + c)) / self.norm  # above the skull's plane
        pts = shapely.points(local[:, 0], local[:, 1])
        over = shapely.contains_xy(self.opening, local[:, 0], local[:, 1])
        d_out = np.where(over, shapely.distance(self.opening.boundary, pts), 0.0)
        probe = local.copy()  # containment by rays is unreliable within a hair of the cap: decided a micron lower
        probe[:, 2] = np.minimum(probe[:, 2], (a * local[:, 0] + b * local[:, 1] + c) - 1e-6)
        inside = self.solid.contains(probe)
        above = h > 0
        out = np.where(inside & ~above, d_wall, 0.0)
        out = np.where(above, np.minimum(d_wall, np.hypot(h, d_out)), out)
        bone = ~inside & ~above
        return np.where(bone, -np.minimum(d_wall, -h), out)


def segment_minimum(distance, starts, dirs, lo, hi, tol=2e-5):
    """min over lam in [lo, hi] of distance(starts - lam dirs) for each of N segments (local m), exact within tol."""
    n = len(starts)
    lam = np.linspace(lo, hi, 25)
    pts = starts[:, None, :] - lam[None, :, None] * dirs[:, None, :]
    d = distance(pts.reshape(-1, 3)).reshape(n, -1)
    best = d.min(axis=1)
    seg = np.repeat(np.arange(n), len(lam) - 1)
    a, b = np.tile(lam[:-1], n), np.tile(lam[1:], n)
    da, db = d[:, :-1].ravel(), d[:, 1:].ravel()
    for _ in range(40):
        bound = 0.5 * (da + db - (b - a))
        live = bound < best[seg] - tol
        if not live.any():
            break
        seg, a, b, da, db = seg[live], a[live], b[live], da[live], db[live]
        m = 0.5 * (a + b)
        dm = distance(starts[seg] - m[:, None] * dirs[seg])
        np.minimum.at(best, seg, dm)
        seg, a, b, da, db = (
            np.concatenate([seg, seg]),
            np.concatenate([a, m]),
            np.concatenate([m, b]),
            np.concatenate([da, dm]),
            np.concatenate([dm, db]),
        )
    return best


def judge(spec, task, pick=None, tol=2e-5):
    """Exact figures of a sampled mesh task at the samples ``pick`` (all by default), m:

    overcut (max of r - the burr centre's distance to the bone), shaft (min over the shaft's axis of the distance
    to the bone - shaft radius), critical (min of each structure's distance - margin - the burr's or the shaft's
    radius), and the arg-worst sample of each.
    """
    pick = np.arange(task.n) if pick is None else np.asarray(pick)
    bone = ExactBone(spec)
    tool = spec.tool
    cav = spec.cavity
    centres = cav.to_local(task.p[pick])
    axes = task.R[pick, :, 2] @ cav.rotation  # local tool axes, into the cavity: the shaft lies along -axis
    d_centre = bone.distance(centres)
    overcut = tool.burr_radius - d_centre
    shaft = segment_minimum(bone.distance, centres, axes, tool.burr_radius, tool.shaft_length, tol) - tool.shaft_radius
    out = {
        "overcut": float(overcut.max()),
        "overcut_at": int(pick[np.argmax(overcut)]),
        "shaft": float(shaft.min()),
        "shaft_at": int(pick[np.argmin(shaft)]),
        "shaft_all": shaft,
        "centre_distance": d_centre,
    }
    crit = np.full(len(pick), np.inf)
    for c in cav.critical:
        near = NearestFaces(trimesh.Trimesh(cav.to_local(c.vertices), c.faces, process=False))

        def dist(p, near=near):
            return -np.concatenate([near.signed_distance(p[i : i + 500]) for i in range(0, len(p), 500)])

        burr = dist(centres) - tool.burr_radius
        sh = segment_minimum(dist, centres, axes, tool.burr_radius, tool.shaft_length, tol) - tool.shaft_radius
        crit = np.minimum(crit, np.minimum(burr, sh) - c.margin)
    out["critical"] = float(crit.min())
    out["critical_all"] = crit
    return out


def coverage(spec, positions, pitch=4e-4):
    """Share of the cavity's volume (an independent grid, trimesh's containment) within the burr's radius of a position."""
    from scipy.spatial import cKDTree

    mesh = spec.cavity.trimesh()
    lo, hi = mesh.bounds
    axes = [np.arange(lo[k] + 0.5 * pitch, hi[k], pitch) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    voxels = grid[mesh.contains(grid)]
    dist, _ = cKDTree(positions).query(voxels, distance_upper_bound=spec.tool.burr_radius)
    return float(np.isfinite(dist).mean())


def analytic_judge(made, spec, task, pick, tol=2e-5):
    """Exact figures (m) at the samples ``pick``: the burr ball's overcut and the shaft's bone clearance on the written
    file's mesh (:class:`ExactBone`; the factory's cavity SDF counts its cap as a wall), and each critical
    structure's clearance (burr and shaft, less its margin) from the factory's closed form of it."""
    from oracles.cavities import to_file

    tool = spec.tool
    bone = ExactBone(spec)
    cav = spec.cavity
    local = cav.to_local(task.p[pick])
    local_axes = task.R[pick, :, 2] @ cav.rotation
    out = {"overcut": float((tool.burr_radius - bone.distance(local)).max())}
    shaft = segment_minimum(bone.distance, local, local_axes, tool.burr_radius, tool.shaft_length, tol) - tool.shaft_radius
    out["shaft"], out["shaft_all"] = float(shaft.min()), shaft
    centres, axes = task.p[pick], task.R[pick, :, 2]
    crit = np.full(len(pick), np.inf)
    for _, _, margin, sdf in made.critical:

        def dist(w, sdf=sdf):
            return sdf(to_file(np.asarray(w).reshape(-1, 3))) * 1e-3

        burr = dist(centres) - tool.burr_radius
        sh = segment_minimum(dist, centres, axes, tool.burr_radius, tool.shaft_length, tol) - tool.shaft_radius
        crit = np.minimum(crit, np.minimum(burr, sh) - margin)
    out["critical"] = float(crit.min())
    return out
