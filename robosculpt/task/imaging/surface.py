"""A voxel mask's closed surface by marching cubes, through its voxel -> world affine (issues 14, 24).

The mask is padded by one empty voxel so that the surface is closed where it touches the grid's border;
marching cubes (scikit-image, level 1/2) runs in voxel indices and the vertices are then mapped by the
affine, so an oblique or anisotropic grid is exact. A segment's surface is in LPS, metres
(:func:`segment_surface`); :mod:`robosculpt.task.mesh.io` meshes its NIfTI label maps with the same code.

A mask's surface is a staircase of voxel faces (chamfered by marching cubes): on a plane or a wall at an angle to
the grid its steps are a voxel high, a ball cannot follow them into their inner corners, and a cap at 20 degrees
to the grid is no plane at all. With ``smoothing`` (sigma, voxels) the mask is blurred by a Gaussian before the
level 1/2 is taken, as 3D Slicer smooths a segment's closed surface: the staircase goes (a cap 20 degrees off
the grid has its facets within 6 degrees of its plane at sigma = 1, against 25 unsmoothed), and the surface moves
inwards by about sigma^2 x its mean curvature where it is convex, sigma^2 / R on a ball (0.02 mm on a 5 mm ball
of 0.3 mm voxels, 0.05 mm of 0.5 mm ones), outwards where it is concave. A segmentation's cavity is smoothed
(:data:`CAVITY_SMOOTHING`), a NIfTI label map's only when its task asks (``[cavity] smoothing``: the planner
reads a staircase's opening exactly); a critical structure never (a thin nerve would shrink).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InvalidInput
from .segment import Segment
from .volume import MM

__all__ = ["mask_vertices", "closed_mesh", "merged_mesh", "segment_surface", "MERGE_DIGITS_MM", "CAVITY_SMOOTHING"]

#: Coincident vertices are merged to this many decimals of a millimetre (trimesh's tol.merge = 1e-8).
MERGE_DIGITS_MM = 8
#: The cavity's default smoothing (Gaussian sigma, voxels along each axis): enough to take the staircase away.
CAVITY_SMOOTHING = 1.0
#: Most smoothing accepted (voxels).
MAX_SMOOTHING = 3.0


def mask_vertices(
    mask: np.ndarray,
    affine: np.ndarray,
    *,
    crop: bool = False,
    smoothing: float = 0.0,
    pool: tuple[int, int, int] = (1, 1, 1),
) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of a boolean mask: vertices in the affine's world (its units) and triangles.

    Args:
        mask: (I, J, K) bool with at least one True voxel.
        affine: (4, 4) voxel index -> world.
        crop: mesh only the mask's bounding box (same surface, far less work on a large image).
        smoothing: the Gaussian's sigma (voxels along each axis, of the pooled grid) the mask is blurred by first;
            0: none.
        pool: blocks of voxels along each axis averaged into one first (the share of the block inside): a
            coarser grid, the surface at the same 0.5 level, about pool^2 times fewer triangles.
    """
    from skimage.measure import marching_cubes

    offset = np.zeros(3)
    if crop:
        idx = np.argwhere(mask)
        lo, hi = idx.min(axis=0), idx.max(axis=0) + 1
        mask = mask[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        offset = lo.astype(float)
    f = np.asarray(pool, dtype=int)
    field = mask.astype(np.float32)
    if (f > 1).any():
        whole = -(-np.asarray(field.shape) // f) * f  # each axis padded up to whole blocks (outside: 0)
        field = np.pad(field, [(0, int(w - n)) for w, n in zip(whole, field.shape, strict=True)])
        c = whole // f
        field = field.reshape(c[0], f[0], c[1], f[1], c[2], f[2]).mean(axis=(1, 3, 5), dtype=np.float32)
    pad = 1 + int(np.ceil(4.0 * smoothing))  # the blur's tails stay inside the padding: the surface closes
    padded = np.pad(field, pad)
    if smoothing > 0.0:
        from scipy.ndimage import gaussian_filter

        padded = gaussian_filter(padded, sigma=smoothing, truncate=4.0)
    verts, faces, _, _ = marching_cubes(padded, level=0.5)
    verts -= float(pad)  # undo the padding: voxel indices of the (pooled) image
    verts = verts * f + 0.5 * (f - 1)  # a block's centre in the image's voxel indices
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


def segment_surface(segment: Segment, field: str, smoothing: float = 0.0, *, coarsest: float = 0.0) -> Any:
    """The segment's closed surface (trimesh) in LPS, metres, outward normals; ``smoothing`` as
    :func:`mask_vertices`'s; ``coarsest`` (mm, 0: the image's own grid): the voxels pooled along each axis into
    blocks up to that size (a head from a fine CT: a 0.25 mm grid meshed at 1 mm has 16 times fewer triangles)."""
    import trimesh

    spacing = np.linalg.norm(np.asarray(segment.affine, dtype=float)[:3, :3], axis=0)
    f = [max(1, int(coarsest / s + 1e-9)) if coarsest > 0 else 1 for s in spacing]
    verts, faces = mask_vertices(segment.mask, segment.affine, crop=True, smoothing=smoothing, pool=(f[0], f[1], f[2]))
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh = closed_mesh(merged_mesh(mesh, MERGE_DIGITS_MM), field, f"{segment.source} [{segment.name}]")
    mesh.apply_scale(MM)
    return mesh
