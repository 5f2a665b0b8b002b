"""Where a segmented cavity opens (issue 14): the cap the skull cuts, the opening plane, and sections.

The cap is the faces of the cavity mesh that look out along the access direction with nothing of the
cavity above them; the opening plane passes through the cap's lowest rim point, and the opening is the
cavity's section just below it (:mod:`robosculpt.task.mesh.cavity`). Works on the mesh in the access
frame (m); sections are shapely geometry in local x, y.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "cap_plane",
    "opening_section",
    "plane_section",
    "polygons",
    "opening_offset",
    "as_trimesh",
    "CAP_ANGLE",
    "CAP_FLATNESS",
    "CAP_CREASE",
]

#: Faces of the cap look out within this angle (rad) of the access direction.
CAP_ANGLE = np.radians(25.0)
#: The cap's area-weighted mean normal is at least this long (1 for a flat cap).
CAP_FLATNESS = 0.95
#: The wall meets the cap at a crease: the faces just beyond the cap turn (median) at least this far (rad).
CAP_CREASE = np.radians(32.0)
#: Sections sampled to find the largest one.
PROBE_SECTIONS = 24


def opening_offset(depth: float) -> float:
    """How far below the top the opening is cut (m): a hair, so that the flat cap is not sectioned."""
    return max(1e-8, 1e-6 * depth)


def as_trimesh(vertices: np.ndarray, faces: np.ndarray) -> Any:
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False)


def cap_plane(mesh: Any) -> tuple[np.ndarray, float] | None:
    """The cap's plane (a, b, c: z = a x + b y + c) and the opening plane's height (its lowest point over the cap),
    or None when the cavity has no cap.

    The cap is the faces that look out along z (outward normal within :data:`CAP_ANGLE` of it) with
    nothing of the cavity above them. The cap must be nearly flat (its area-weighted mean normal at
    least :data:`CAP_FLATNESS` long) and meet the wall at a crease (:data:`CAP_CREASE`): a patch of
    the wall seen from the side is not an opening. The plane fitted to the cap, at its lowest point
    over the cap, is the height of the opening plane: a tilted cap puts it at its rim's lowest
    point, so that the opening's section is whole.
    """
    local, faces = mesh.vertices, mesh.faces
    normals, areas = mesh.face_normals, mesh.area_faces
    up = np.flatnonzero(normals[:, 2] > np.cos(CAP_ANGLE))
    if up.size == 0:
        return None
    span = float(np.ptp(local[:, 2]))
    starts = mesh.triangles_center[up] + np.array([0.0, 0.0, 1e-4 * span])
    hidden = mesh.ray.intersects_any(starts, np.tile([0.0, 0.0, 1.0], (up.size, 1)))
    cap = up[~hidden]
    if cap.size == 0:
        return None
    mean = (normals[cap] * areas[cap, None]).sum(axis=0) / areas[cap].sum()
    if np.linalg.norm(mean) < CAP_FLATNESS:
        return None
    in_cap = np.zeros(len(faces), dtype=bool)
    in_cap[cap] = True
    pairs = mesh.face_adjacency
    edge = in_cap[pairs[:, 0]] != in_cap[pairs[:, 1]]
    beyond = np.where(in_cap[pairs[edge, 0]], pairs[edge, 1], pairs[edge, 0])
    if beyond.size == 0 or np.median(normals[beyond, 2]) > np.cos(CAP_CREASE):
        return None  # the faces around it turn away smoothly: a patch of the wall, not where the skull cuts the cavity
    # the cap's plane, fitted by area-weighted least squares (marching cubes' slivers at the crease weigh nothing)
    centres, w = mesh.triangles_center[cap], np.sqrt(areas[cap])
    A = np.column_stack([centres[:, 0], centres[:, 1], np.ones(cap.size)]) * w[:, None]
    coef, *_ = np.linalg.lstsq(A, centres[:, 2] * w, rcond=None)
    footprint = local[np.unique(faces[cap])]
    return coef, float((footprint[:, 0] * coef[0] + footprint[:, 1] * coef[1] + coef[2]).min())


def opening_section(mesh: Any, rim: float) -> tuple[Any, float]:
    depth = rim - float(mesh.vertices[:, 2].min())
    heights = rim - depth * (np.arange(1, PROBE_SECTIONS) / PROBE_SECTIONS)
    biggest = max((plane_section(mesh, float(h)).area for h in heights), default=0.0)
    opening = plane_section(mesh, rim - opening_offset(depth))
    return (None if opening.is_empty else opening), biggest


def plane_section(mesh: Any, height: float) -> Any:
    """shapely geometry of the mesh's section by the plane l_z = height (empty when it misses)."""
    import trimesh
    from shapely.geometry import MultiPolygon
    from shapely.ops import unary_union

    lines = trimesh.intersections.mesh_plane(mesh, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, height]))
    if len(lines) < 3:
        return MultiPolygon()
    path = trimesh.load_path(lines[:, :, :2])
    polys = list(path.polygons_full)
    if not polys:
        return MultiPolygon()
    return unary_union([p.buffer(0) for p in polys])


def polygons(geometry: Any) -> list[Any]:
    """The polygons of a shapely Polygon or MultiPolygon, in its order."""
    if geometry.is_empty:
        return []
    geoms = list(geometry.geoms) if hasattr(geometry, "geoms") else [geometry]
    return [g for g in geoms if g.geom_type == "Polygon" and not g.is_empty]
