"""Generate the shipped sample cavity of the ``mastoid`` preset (issue 14).

A synthetic mastoid-like cavity: an irregular, non-convex bowl about 20 x 15 x 12 mm below a
flat opening at z = 0 (the skull surface; z points out of the cavity), and a curved tube of
radius 0.6 mm standing for the facial nerve, 1 mm outside the cavity wall. Written, in mm and in
one frame, as

* ``cavity.nii.gz``: a NIfTI label map (label 1 = the volume to remove), 0.25 mm voxels;
* ``cavity.stl``: the same surface by marching cubes of the smooth implicit field;
* ``nerve.stl``: the nerve.

Usage: ``python scripts/make_sample_cavity.py [OUT_DIR]`` (default: the preset's folder). The
output is deterministic (no random numbers).
"""

from __future__ import annotations

import sys
from pathlib import Path

import nibabel as nib
import numpy as np
import trimesh
from shapely.geometry import Point
from skimage.measure import marching_cubes

OUT = Path(__file__).resolve().parents[1] / "robosculpt" / "task" / "presets" / "mastoid"
PITCH = 0.25  # mm
SEMI_X, SEMI_Y, DEPTH = 10.0, 7.5, 12.0  # mm: the opening's semi-axes and the bowl's depth
NERVE_RADIUS, NERVE_GAP = 0.6, 1.0  # mm
DENT_ANGLE = 2.8  # rad: where the wall bulges inwards (the non-convex part)


def lobes(theta: np.ndarray) -> np.ndarray:
    """Radial modulation of the outline: two lobes, a three-fold ripple and an inward dent."""
    off = (theta - DENT_ANGLE + np.pi) % (2 * np.pi) - np.pi
    return 1.0 + 0.10 * np.cos(2 * theta + 0.4) + 0.05 * np.cos(3 * theta - 1.0) - 0.35 * np.exp(-((off / 0.4) ** 2))


def field(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Implicit field (mm-scaled), negative inside the cavity: the bowl below the plane z = 0."""
    theta = np.arctan2(y / SEMI_Y, x / SEMI_X)
    rho = np.hypot(x / SEMI_X, y / SEMI_Y) / lobes(theta)
    depth = np.clip(-z / DEPTH, 0.0, None)
    profile = np.sqrt(np.clip(1.0 - depth**2, 0.0, None))
    bowl = 8.0 * (rho - profile) + np.where(depth > 1.0, 8.0 * (depth - 1.0) * DEPTH, 0.0)
    return np.maximum(bowl, z)


def grid() -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    xs = np.arange(-14.0, 14.0 + PITCH / 2, PITCH)
    ys = np.arange(-12.0, 12.0 + PITCH / 2, PITCH)
    zs = np.arange(-15.125, 2.0, PITCH)  # z = 0 (the opening) falls between nodes: no degenerate faces there
    return np.stack(np.meshgrid(xs, ys, zs, indexing="ij")), (xs, ys, zs)


def cavity_mesh() -> tuple[trimesh.Trimesh, np.ndarray, np.ndarray]:
    (X, Y, Z), axes = grid()
    f = field(X, Y, Z)
    verts, faces, _, _ = marching_cubes(f, level=0.0, spacing=(PITCH, PITCH, PITCH))
    verts += np.array([axes[0][0], axes[1][0], axes[2][0]])
    mesh = trimesh.Trimesh(verts, faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh, f, np.array([axes[0][0], axes[1][0], axes[2][0]])


def nerve_mesh(cavity: trimesh.Trimesh) -> trimesh.Trimesh:
    """A tube NERVE_GAP outside the wall, along the dent side from 2 to 10 mm deep."""
    depth = np.linspace(2.0, 10.0, 33)
    theta = DENT_ANGLE + 0.9 + 0.5 * (depth - 2.0) / 8.0
    centres = []
    for d, th in zip(depth, theta, strict=True):
        # walk outwards along the ray at this depth until the wall, then NERVE_GAP + radius beyond it
        r = np.linspace(0.0, 16.0, 3201)
        pts = np.stack([r * np.cos(th), r * np.sin(th), np.full_like(r, -d)], axis=1)
        inside = field(pts[:, 0], pts[:, 1], pts[:, 2]) < 0
        wall = pts[np.flatnonzero(inside)[-1]]
        closest, _, tri = trimesh.proximity.closest_point(cavity, wall[None])
        normal = cavity.face_normals[tri[0]]
        centres.append(closest[0] + (NERVE_GAP + NERVE_RADIUS) * normal)
    path = np.array(centres)
    circle = Point(0.0, 0.0).buffer(NERVE_RADIUS, quad_segs=8)
    tube = trimesh.creation.sweep_polygon(circle, path, cap=True)
    if tube.volume < 0:
        tube.invert()
    return tube


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    mesh, f, origin = cavity_mesh()
    labels = (f < 0).astype(np.uint8)
    affine = np.diag([PITCH, PITCH, PITCH, 1.0])
    affine[:3, 3] = origin
    nib.save(nib.Nifti1Image(labels, affine), str(out / "cavity.nii.gz"))
    mesh.export(out / "cavity.stl")
    nerve = nerve_mesh(mesh)
    nerve.export(out / "nerve.stl")
    ext = mesh.bounds[1] - mesh.bounds[0]
    size = f"{ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f} mm"
    print(f"cavity: {len(mesh.faces)} faces, {size}, {mesh.volume:.0f} mm^3, watertight {mesh.is_watertight}")
    print(f"nerve: {len(nerve.faces)} faces, watertight {nerve.is_watertight}")
    print(f"labels: {int(labels.sum())} voxels of {PITCH} mm ({labels.sum() * PITCH**3:.0f} mm^3); wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
