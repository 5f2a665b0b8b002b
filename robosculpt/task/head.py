"""The patient's head as a closed surface (issue 24, item 3): read, placed, and its signed-distance field.

A task file's ``[patient] kind = "mesh"`` names a closed triangle mesh of the head (STL, OBJ, PLY)::

    [patient]
    kind = "mesh"
    file = "head.stl"      # relative to the task file
    units = "mm"           # or "m"

The head is in the same frame as the cavity's file: a mesh task's ``[cavity] origin`` and ``rotation`` place
it at the robot as they place the cavity (``origin + rotation p``). A cone task (the thesis's) has no file
frame: its head file is given in the cavity's opening frame (o_b, R_s: x along x_s, z along the cone axis
z_s out of the cavity; the default ellipsoid's centre is (0, 0, -c) there). Either way the head is kept in
the opening frame (:class:`HeadMesh`), so that it moves with the cavity in placement studies
(``with_cone``), and placed at the robot by :meth:`HeadMesh.placed`.

Distances to it are read from a signed-distance field (:func:`head_field`): the exact distance to the
mesh at the nodes of a grid of pitch :data:`HEAD_PITCH` (a narrow band of exact point-triangle distances,
propagated by closest points, :mod:`robosculpt.task._head_field`), signed by ray parity, interpolated
trilinearly. The error against the exact distance to the mesh, where the grid holds (within
:data:`HEAD_PAD` of the head, which is beyond the IK's 30 mm influence distance):

* at most ``sqrt(3)/2 h`` (1.73 mm at h = 2 mm) anywhere (a convex combination of exact values of a
  1-Lipschitz function at nodes within ``sqrt(3)/2 h`` in the mean);
* ``3 h^2 / (8 rho)`` where the surface is smooth with curvature radius rho and the point off its medial axis
  (0.04 mm for rho = 40 mm at h = 2 mm); a triangulated surface's distance has a crease at every edge (inside,
  its medial axis meets the surface there), which adds about ``h`` times the dihedral angle over 4;
* outside a concave crease (where an ear meets the skull) phi is the smaller of two smooth distances, concave
  across the crease, and the interpolant lies below it: there the field sees the head nearer than it is, by up
  to the first bound (safe side: measured 0.33 mm at h = 2 mm near the ear of tests/oracles/heads.py);
* inside the head the same holds with the roles swapped (-phi is concave there across a crease: the field
  reads a point up to the first bound less deep than it is);
* :data:`FIELD_ERROR` (0.3 mm at h = 2 mm, 6 % of the 5 mm margin): the bound the tests hold a robot shape's
  distance to (a cylinder's minimum over its axis and rim, :mod:`robosculpt.model.field_distance`) outside the
  head on the unsafe side (the field farther than the head), and on both sides off the creases, against coal's
  exact distance to the ellipsoid and brute-force point-triangle distances on a non-convex head (measured: 0.12 mm
  at points off the creases, 0.24 mm for link cylinders against the ellipsoid, its triangulation's chord included;
  scripts/bench_head.py).

The mesh a run used is recorded in its file (``patient_head_vertices``, ``patient_head_faces``, world m, and
the file's sha256), so that ``collisions`` and ``view`` judge the run with that head without reading the file.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import regular_file
from ..errors import InvalidInput
from ..model.field_distance import DistanceField

__all__ = [
    "HeadMesh",
    "head_field",
    "load_head_file",
    "HEAD_PITCH",
    "FIELD_ERROR",
    "HEAD_PAD",
    "MAX_HEAD_FACES",
    "MAX_HEAD_SIZE",
    "MIN_HEAD_SIZE",
]

#: Pitch (m) of the head's distance field (larger for a head whose grid would exceed :data:`MAX_HEAD_NODES`).
HEAD_PITCH = 2e-3
#: The stated bound (m) of a distance's error against the exact distance to the mesh, at :data:`HEAD_PITCH` (docstring).
FIELD_ERROR = 0.15 * HEAD_PITCH
#: How far (m) the field's grid reaches beyond the head's bounding box: beyond it a distance is
#: the grid's boundary value plus the gap (larger than this pad, outside the IK's influence distance).
HEAD_PAD = 0.04
#: Most nodes of a head's field (float64 values and closest points: 32 bytes a node while it is built).
MAX_HEAD_NODES = 1 << 23
#: Most triangles of a head mesh (the field's build is linear in them; decimate a finer scan).
MAX_HEAD_FACES = 400_000
#: Extents (m) of a plausible head mesh (a wrong unit is 1000x off).
MAX_HEAD_SIZE, MIN_HEAD_SIZE = 0.6, 0.03
#: Fields kept in memory, by the mesh's digest (a run builds its scene several times).
_CACHE: OrderedDict[str, DistanceField] = OrderedDict()
_CACHE_SIZE = 4


@dataclass(frozen=True, eq=False)
class HeadMesh:
    """A closed head surface: vertices (V, 3) m in a frame (the opening frame, or the world once placed), faces (F, 3).

    Attributes:
        sha256: of the file it was read from ("" when given as a mesh); source: the file or what made it.
    """

    vertices: np.ndarray
    faces: np.ndarray
    sha256: str = ""
    source: str = "mesh"

    @classmethod
    def from_trimesh(cls, mesh: Any, *, sha256: str = "", source: str = "mesh", field: str = "patient") -> HeadMesh:
        """A closed trimesh (m) as a head, checked (closed, plausible size, at most :data:`MAX_HEAD_FACES`)."""
        if not getattr(mesh, "is_watertight", False):
            raise InvalidInput("the head mesh is not closed", field=field, value=source, expected="a closed (watertight) mesh")
        if len(mesh.faces) > MAX_HEAD_FACES:
            raise InvalidInput(
                "the head mesh has too many triangles",
                field=field,
                value=len(mesh.faces),
                expected=f"at most {MAX_HEAD_FACES} (decimate the scan)",
            )
        if mesh.volume < 0:
            mesh.invert()
        return cls(np.array(mesh.vertices, dtype=float), np.array(mesh.faces, dtype=np.int64), sha256, source)

    def placed(self, origin: np.ndarray, rotation: np.ndarray) -> HeadMesh:
        """The head moved from its frame to the frame at ``origin`` (3,) with ``rotation`` (3, 3): origin + R p."""
        world = np.asarray(origin, dtype=float) + self.vertices @ np.asarray(rotation, dtype=float).T
        return HeadMesh(world, self.faces, self.sha256, self.source)

    def in_frame(self, origin: np.ndarray, rotation: np.ndarray) -> HeadMesh:
        """Inverse of :meth:`placed`: R^T (p - origin)."""
        local = (self.vertices - np.asarray(origin, dtype=float)) @ np.asarray(rotation, dtype=float)
        return HeadMesh(local, self.faces, self.sha256, self.source)

    def digest(self) -> str:
        """sha256 of the vertices and faces (the field's cache key)."""
        h = hashlib.sha256(np.ascontiguousarray(self.vertices, dtype=float).tobytes())
        h.update(np.ascontiguousarray(self.faces, dtype=np.int64).tobytes())
        return h.hexdigest()

    def trimesh(self) -> Any:
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def load_head_file(path: str | Path, units: str = "mm", field: str = "patient.file") -> HeadMesh:
    """A closed head mesh (STL, OBJ, PLY) in metres, in the file's frame.

    Raises:
        InvalidInput: a missing or unreadable file, an unknown suffix or unit, a mesh that is not closed, a size
            that is not a head's (the unit 1000x off).
    """
    from .mesh.io import MAX_VOLUME_BYTES, MESH_SUFFIXES, UNITS, load_mesh_file

    unit_field = field.rsplit(".", 1)[0] + ".units"
    if not isinstance(units, str) or units not in UNITS:
        raise InvalidInput("unknown unit", field=unit_field, value=units, expected="'mm' or 'm'")
    p = regular_file(path, field, MAX_VOLUME_BYTES)
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise InvalidInput("unknown file type", field=field, value=p.name, expected="one of " + ", ".join(MESH_SUFFIXES))
    mesh = load_mesh_file(p, field, units)
    mesh.apply_scale(UNITS[units])
    size = float(np.max(mesh.extents))
    if not MIN_HEAD_SIZE <= size <= MAX_HEAD_SIZE:
        other = "mm" if units == "m" else "m"
        raise InvalidInput(
            f"the head is {size:.4g} m across",
            field=unit_field,
            value=units,
            expected=f"a head {MIN_HEAD_SIZE:g} to {MAX_HEAD_SIZE:g} m across (are the file's units {other}?)",
        )
    sha = hashlib.sha256(p.read_bytes()).hexdigest()
    return HeadMesh.from_trimesh(mesh, sha256=sha, source=str(p), field=field)


def head_field(head: HeadMesh, pitch: float = HEAD_PITCH, pad: float = HEAD_PAD) -> DistanceField:
    """The signed-distance field of a placed head (world, m): the module docstring's grid, kept for reuse."""
    key = f"{head.digest()}:{pitch:.9g}:{pad:.9g}"
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    from ._head_field import closest_points
    from .mesh.distance_field import Grid, occupancy

    lo = head.vertices.min(axis=0) - pad
    span = head.vertices.max(axis=0) + pad - lo
    h = max(float(pitch), float(np.cbrt(np.prod(span) / MAX_HEAD_NODES)) * 1.01)
    shape = tuple(int(n) for n in np.ceil(span / h).astype(int) + 1)
    grid = Grid(lo, h, (shape[0], shape[1], shape[2]))
    unsigned = closest_points(head.vertices, head.faces, lo, h, grid.shape, 2.0 * h)
    inside = occupancy(head.trimesh(), grid)
    values = np.where(inside, -unsigned, unsigned)
    out = DistanceField(lo, h, np.ascontiguousarray(values), error_bound=float(np.sqrt(3.0) / 2.0 * h))
    _CACHE[key] = out
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return out
