"""A voxel mask's closed surface by marching cubes, through its voxel -> world affine (issues 14, 24).

The mask is padded by one empty voxel so that the surface is closed where it touches the grid's border;
marching cubes (scikit-image, level 1/2) runs in voxel indices and the vertices are then mapped by the
affine, so an oblique or anisotropic grid is exact. A segment's surface is in LPS, metres
(:func:`segment_surface`); :mod:`robosculpt.task.mesh.io` meshes its NIfTI label maps with the same code.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InvalidInput
from .segment import Segment
from .volume import MM

__all__ = ["mask_vertices", "closed_mesh", "merged_mesh", "segment_surface", "MERGE_DIGITS_MM"]

#: Coincident vertices are merged to this many decimals of a millimetre (trimesh's tol.merge = 1e-8).
MERGE_DIGITS_MM = 8


def mask_vertices(mask: np.ndarray, affine: np.ndarray, *, crop: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of a boolean mask: vertices in the affine's world (its units) and triangles.

    Args:
        mask: (I, J, K) bool with at least one True voxel.
        affine: (4, 4) voxel index -> world.
        crop: mesh only the mask's bounding box (same surface, far less work on a large image).
    """
    from skimage.measure import marching_cubes

    offset = np.zeros(3)
    if crop:
        idx = np.argwhere(mask)
        lo, hi = idx.min(axis=0), idx.max(axis=0) + 1
        mask = mask[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        offset = lo.astype(float)
    padded = np.pad(mask.astype(np.float32), 1)
    verts, faces, _, _ = marching_cubes(padded, level=0.5)
    verts -= 1.0  # undo the padding: voxel indices of the image
    if crop:
        verts += offset
    a = np.asarray(affine, dtype=float)
    return verts @ a[:3, :3].T + a[:3, 3], faces


def merged_mesh(mesh: Any, digits: int) -> Any:
    """trimesh's processing (drop non-finite vertices, merge coincident ones to ``digits`` decimals)."""
    mesh.remove_infinite_values()
    mesh.merge_vertices(digits_vertex=digits)
    return mesh


def closed_mesh(mesh: Any, field: str, source: str) -> Any:
    """The mesh with outward normals, or an error naming its open edges."""
    if not mesh.is_watertight:
        edges = np.sort(mesh.edges, axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        open_edges = int((counts != 2).sum())
        raise InvalidInput(
            f"the mesh is not closed ({open_edges} edges not shared by exactly two triangles)",
            field=field,
            value=source,
            expected="a closed (watertight) mesh of the volume",
        )
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def segment_surface(segment: Segment, field: str) -> Any:
    """The segment's closed surface (trimesh) in LPS, metres, outward normals."""
    import trimesh

    verts, faces = mask_vertices(segment.mask, segment.affine, crop=True)
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh = closed_mesh(merged_mesh(mesh, MERGE_DIGITS_MM), field, f"{segment.source} [{segment.name}]")
    mesh.apply_scale(MM)
    return mesh
