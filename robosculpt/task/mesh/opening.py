"""Where a segmented cavity opens (issues 14, 23): the cap the skull cuts, the opening plane, and sections.

The cap is the faces of the cavity mesh that look out along the access direction with nothing of the
cavity above them; the opening plane passes through the cap's lowest rim point, and the opening is the
cavity's outline there (:mod:`robosculpt.task.mesh.cavity`). Works on the mesh in the access frame (m);
sections are shapely geometry in local x, y.

A single section a hair below the cap is not the outline: on a clean mesh it falls within trimesh's
merge tolerance of the cap's vertices and comes apart (a two-lobed boolean mesh gave 9 pieces, 60 % of
the area), and on a voxel-derived (marching-cubes) surface the faces between the cap and the wall are a
chamfer half a voxel high, so the sections within it are smaller than the wall's outline below it and
depend on where the voxel grid falls. The opening (:func:`find_opening`) is therefore the union of the
cap's flat part projected onto the plane and the sections at a few heights within a *band* below the
rim, the band being the mesh's resolution at the rim (the median height of the faces that meet the cap:
half a voxel for marching cubes; a hair on a clean mesh, whose wall meets the cap), closed over cracks
narrower than a quarter band and cleared of pieces smaller than a band squared. Sections within the band
are the opening (:meth:`MeshCavity.section
<robosculpt.task.mesh.cavity.MeshCavity.section>`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Cap",
    "find_cap",
    "find_opening",
    "largest_section",
    "plane_section",
    "polygons",
    "opening_offset",
    "as_trimesh",
    "CAP_ANGLE",
    "CAP_FLATNESS",
    "CAP_CREASE",
    "MIN_OPENING_SHARE",
]

#: The opening's section must hold at least this share of the cavity's largest section.
MIN_OPENING_SHARE = 0.10
#: Faces of the cap look out within this angle (rad) of the access direction.
CAP_ANGLE = np.radians(25.0)
#: The cap's area-weighted mean normal is at least this long (1 for a flat cap).
CAP_FLATNESS = 0.95
#: The wall meets the cap at a crease: the faces just beyond the cap turn (median) at least this far (rad).
CAP_CREASE = np.radians(32.0)
#: Sections sampled to find the largest one.
PROBE_SECTIONS = 24
#: Heights of the sections unioned into the opening, as shares of the band below the rim (none at a vertex's height
#: of a marching-cubes chamfer, which lies at exactly one band).
BAND_SHARES = (0.3, 0.6, 0.9, 1.2)
#: The faces meeting the cap are a chamfer (a voxel-derived rim, normals 45-58 degrees up: median z 0.71 for cubic voxels,
#: 0.53 for 0.3 x 0.25 x 0.4 mm, 0.75 for the mastoid; 0.46 for a clean bowl leaning 35 degrees) when their median
#: normal's z is above this; else the wall meets the cap (a clean mesh) and the band is a hair (an overhang's
#: sections below the rim are wider than its opening).
CHAMFER_NZ = 0.5
#: The band is at most this share of the cavity's depth (a clean mesh's wall faces may span all of it).
MAX_BAND_SHARE = 0.1
#: The opening lies within this many bands of the cap's projection (an overhanging wall widens the sections below).
GUARD_BANDS = 2.5


def opening_offset(depth: float) -> float:
    """How far below the top the hair's section is cut (m): 1e-7 m at least, ten times trimesh's merge tolerance."""
    return max(1e-7, 1e-6 * depth)


@dataclass(frozen=True, eq=False)
class Cap:
    """The cap of a cavity mesh (access frame, m).

    Attributes:
        plane: (a, b, c) of the cap's plane z = a x + b y + c.
        rim: height of the opening plane, the plane's lowest point over the cap.
        faces: indices of the cap's faces.
        band: the mesh's resolution at the rim (m): the median height of the faces that meet the cap, at most
            :data:`MAX_BAND_SHARE` of the depth and at least :func:`opening_offset`.
    """

    plane: np.ndarray
    rim: float
    faces: np.ndarray
    band: float


def as_trimesh(vertices: np.ndarray, faces: np.ndarray) -> Any:
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False)


def find_cap(mesh: Any) -> Cap | None:
    """The cap (:class:`Cap`), or None when the cavity has no cap.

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
    rim = float((footprint[:, 0] * coef[0] + footprint[:, 1] * coef[1] + coef[2]).min())
    depth = rim - float(local[:, 2].min())
    crease = np.unique(beyond)
    heights = np.ptp(local[faces[crease]][:, :, 2], axis=1)
    band = float(np.clip(np.median(heights), opening_offset(depth), MAX_BAND_SHARE * depth))
    if np.median(normals[crease, 2]) < CHAMFER_NZ:  # the wall itself meets the cap: a clean mesh, its cap's outline exact
        band = opening_offset(depth)
    return Cap(coef, rim, cap, band)


def find_opening(mesh: Any, cap: Cap) -> Any:
    """The opening's outline on the plane at ``cap.rim`` (module docstring): shapely geometry in local x, y (m),
    empty when there is none."""
    from shapely.ops import unary_union

    band, rim = cap.band, cap.rim
    tri = mesh.vertices[mesh.faces[cap.faces]]
    projected = _triangles(tri[:, :, :2])
    flat = np.all(tri[:, :, 2] < rim + band, axis=1)  # the cap's part at the opening plane (all of a flat cap)
    heights = [rim - opening_offset(rim - float(mesh.vertices[:, 2].min()))] + [rim - f * band for f in BAND_SHARES]
    parts = [plane_section(mesh, h) for h in heights] + [_triangles(tri[flat][:, :, :2])]
    union = unary_union([p for p in parts if not p.is_empty])
    if union.is_empty:
        return union
    union = union.intersection(projected.buffer(GUARD_BANDS * band, quad_segs=8))
    eps = 0.25 * band
    closed = union.buffer(eps, quad_segs=8).buffer(-eps, quad_segs=8)  # cracks between pieces (sub-resolution) closed
    return unary_union([g for g in polygons(closed) if g.area >= band * band])


def _triangles(xy: np.ndarray) -> Any:
    """The union of triangles (T, 3, 2) in the plane (degenerate ones dropped)."""
    import shapely

    if len(xy) == 0:
        return shapely.MultiPolygon()
    a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    keep = area > 1e-6 * max(float(area.max()), 1e-300)
    rings = np.concatenate([xy[keep], xy[keep][:, :1]], axis=1)
    return shapely.union_all(shapely.polygons(rings)).buffer(0)


def largest_section(mesh: Any, rim: float) -> float:
    """The largest of :data:`PROBE_SECTIONS` sections' areas (m^2) from the rim to the bottom."""
    depth = rim - float(mesh.vertices[:, 2].min())
    heights = rim - depth * (np.arange(1, PROBE_SECTIONS) / PROBE_SECTIONS)
    return max((plane_section(mesh, float(h)).area for h in heights), default=0.0)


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
