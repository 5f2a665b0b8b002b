"""Head meshes for the mesh-head tests, and a brute-force signed distance to a closed triangle mesh.

The ellipsoid is the default [patient] head triangulated (an icosphere scaled by the semi-axes); the
bumped head adds an ear (a sphere, union) and a dent (a sphere, difference) with manifold3d's booleans.
The oracle's distance is the minimum over every triangle of the exact point-triangle distance (vectorised
over the triangles, Eberly's region formulas written anew, not the package's kernel), its sign by
trimesh's ray test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

SEMI_AXES = np.array([0.08, 0.10, 0.12])


def ellipsoid_mesh(subdivisions: int = 5, semi_axes: np.ndarray = SEMI_AXES) -> trimesh.Trimesh:
    """The ellipsoid centred at the origin (m), axes along x, y, z."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    m.apply_scale(semi_axes)
    return m


def chord_bound(mesh: trimesh.Trimesh, semi_axes: np.ndarray = SEMI_AXES) -> float:
    """A bound (m) of how far a triangulated ellipsoid lies inside the true one: a triangle's circumradius R_c
    over the smallest curvature radius rho = a^2 / c gives the sagitta R_c^2 / (2 rho) (the vertices are on it)."""
    a, b, c = np.sort(semi_axes)
    rho = a * a / c
    e = mesh.vertices[mesh.edges_unique]
    longest = float(np.linalg.norm(e[:, 0] - e[:, 1], axis=1).max())
    return (longest / np.sqrt(3.0)) ** 2 / (2.0 * rho)


def bumped_head() -> trimesh.Trimesh:
    """The ellipsoid with an ear (a 25 mm sphere, union) and a dent (a 30 mm sphere, difference): not convex."""
    head = ellipsoid_mesh(5)
    ear = trimesh.creation.icosphere(subdivisions=4, radius=0.025)
    ear.apply_translation([0.085, 0.0, 0.0])
    dent = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    dent.apply_translation([0.0, -0.115, 0.02])
    out = trimesh.boolean.difference([trimesh.boolean.union([head, ear], engine="manifold"), dent], engine="manifold")
    assert out.is_watertight and out.volume > 0
    return out


def point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Exact distance (m) from the point p (3,) to each triangle (F, 3, 3), by projecting on the plane and,
    outside the triangle, taking the nearest of the three edge segments."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    h = np.einsum("ij,ij->i", p - a, n)
    q = p - h[:, None] * n  # the projection on each plane
    inside = np.ones(len(tri), dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0.0
    best = np.where(inside, np.abs(h), np.inf)
    for u, v in ((a, b), (b, c), (c, a)):
        d = v - u
        t = np.clip(np.einsum("ij,ij->i", p - u, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(p - (u + t[:, None] * d), axis=1))
    return best


def signed_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Brute-force signed distance (m, + outside) of each point to the closed mesh."""
    tri = mesh.vertices[mesh.faces]
    unsigned = np.array([point_triangle_distance(p, tri).min() for p in points])
    return np.where(mesh.contains(points), -unsigned, unsigned)


def write_head_task(folder: Path, mesh_m: trimesh.Trimesh, *, units: str = "mm", preset: str = "task1", extra: str = "") -> Path:
    """A copy of a cone preset whose [patient] is the mesh (given in metres in the opening frame, the ellipsoid's
    centre at (0, 0, -c)), written as head.stl in ``units``."""
    from robosculpt.task import preset_path

    scale = 1e3 if units == "mm" else 1.0
    m = mesh_m.copy()
    m.apply_scale(scale)
    m.export(folder / "head.stl")
    text = Path(preset_path(preset)).read_text()
    task = folder / f"{preset}_head.toml"
    task.write_text(f'{text}\n[patient]\nkind = "mesh"\nfile = "head.stl"\nunits = "{units}"\n{extra}')
    return task


def opening_frame_ellipsoid(subdivisions: int = 5) -> trimesh.Trimesh:
    """The default head in the opening frame: centred at (0, 0, -c)."""
    m = ellipsoid_mesh(subdivisions)
    m.apply_translation([0.0, 0.0, -SEMI_AXES[2]])
    return m
