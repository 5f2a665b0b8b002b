"""What a cut simulation needs of a mesh task: the cavity, its access frame and skull, the critical structures, the tool."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import schema
from ...errors import InvalidInput
from ...task.mesh.cavity import meshes_from_arrays

__all__ = ["CutScene", "Structure"]

#: The arrays a mesh task's file (``robosculpt task`` / ``ik`` of a mesh preset) records for the simulation.
REQUIRED = (
    schema.CAVITY_VERTICES,
    schema.CAVITY_FACES,
    schema.CAVITY_FRAME,
    schema.CAVITY_SKULL,
    schema.TOOL_DIMS,
    schema.LAYER_HEIGHTS,
)


@dataclass(frozen=True, eq=False)
class Structure:
    """A critical structure: a closed mesh in the world (m) kept ``margin`` (m) away."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    margin: float


@dataclass(frozen=True, eq=False)
class CutScene:
    """The geometry of a cut (lengths m).

    Attributes:
        vertices, faces: the cavity's closed mesh in the world.
        rotation: R_s, the access frame's axes in the world (z_s out of the cavity).
        origin: o_b, the access frame's origin in the world (the opening's centroid).
        skull: (a, b, c): the skull's surface z = a x + b y + c in the access frame; the bone lies below it.
        structures: the critical structures.
        tool: (7,) the tool's dimensions in the order of :data:`robosculpt.schema.TOOL_DIM_NAMES`.
        layer_heights: (L,) each layer's height in the access frame (< 0), top layer first.
        band: the cavity mesh's resolution at the rim, as the planner found it (``cavity_band``; 0 for a run that
            records none): the cavity's crossings this far below the skull are on it
            (:mod:`robosculpt.task.mesh.rim`, the planner's rule).
    """

    vertices: np.ndarray
    faces: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    skull: np.ndarray
    structures: tuple[Structure, ...]
    tool: np.ndarray
    layer_heights: np.ndarray
    band: float = 0.0

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str = "file") -> CutScene:
        """The scene recorded in a mesh task's file or in its run (``np.load`` of either).

        Raises:
            InvalidInput: an array is missing (the file is not of a mesh task) or has the wrong shape.
        """
        for key in REQUIRED:
            if key not in data:
                raise InvalidInput(
                    f"the file has no {key!r} array: a mesh task's file or its run is expected "
                    "(robosculpt task/ik of a mesh preset such as mastoid)",
                    field=f"{source}: {key}",
                    expected="a mesh task's run",
                )
        meshes = meshes_from_arrays(data)
        _, vertices, faces = meshes[0]
        frame = _array(data, schema.CAVITY_FRAME, (3, 4), source)
        skull = _array(data, schema.CAVITY_SKULL, (3,), source)
        tool = _array(data, schema.TOOL_DIMS, (len(schema.TOOL_DIM_NAMES),), source)
        heights = np.atleast_1d(np.asarray(data[schema.LAYER_HEIGHTS], dtype=float))
        margins = np.atleast_1d(np.asarray(data.get(schema.CRITICAL_MARGINS, np.zeros(0)), dtype=float))
        if len(margins) != len(meshes) - 1:
            raise InvalidInput(
                "the critical structures' margins do not match their names",
                field=f"{source}: {schema.CRITICAL_MARGINS}",
                value=len(margins),
                expected=f"{len(meshes) - 1} margins",
            )
        structures = tuple(Structure(name, v, f, float(m)) for (name, v, f), m in zip(meshes[1:], margins, strict=True))
        vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise InvalidInput("the cavity mesh is malformed", field=f"{source}: {schema.CAVITY_FACES}", expected="(F, 3) faces")
        if tool[0] <= 0 or tool[1] < 0 or tool[2] <= 0:
            raise InvalidInput(
                "the tool's dimensions are not positive", field=f"{source}: {schema.TOOL_DIMS}", value=tool[:3].tolist()
            )
        band = _band(data, source)
        return cls(vertices, faces, frame[:, :3].copy(), frame[:, 3].copy(), skull, structures, tool, heights, band)

    # ------------------------------------------------------------------ tool
    @property
    def burr_radius(self) -> float:
        return float(self.tool[0])

    @property
    def shaft_radius(self) -> float:
        return float(self.tool[1])

    @property
    def shaft_length(self) -> float:
        return float(self.tool[2])

    # ------------------------------------------------------------------ frames
    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in the access frame: R_s^T (p - o_b)."""
        return (np.asarray(points) - self.origin) @ self.rotation

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_local`."""
        return self.origin + np.asarray(local) @ self.rotation.T

    def skull_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The skull's height (m, access frame) over (x, y)."""
        a, b, c = self.skull
        return np.asarray(a * np.asarray(x) + b * np.asarray(y) + c)

    @property
    def local_vertices(self) -> np.ndarray:
        return self.to_local(self.vertices)

    def trimesh(self) -> Any:
        """The cavity as a trimesh in the world."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def _array(data: Mapping[str, Any], key: str, shape: tuple[int, ...], source: str) -> np.ndarray:
    arr = np.asarray(data[key], dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InvalidInput(
            f"the {key!r} array is malformed", field=f"{source}: {key}", value=arr.shape, expected=f"finite {shape}"
        )
    return arr


def _band(data: Mapping[str, Any], source: str) -> float:
    """The run's ``cavity_band`` (m), 0 when it records none (a run from before issue 25).

    Raises:
        InvalidInput: not one finite number >= 0.
    """
    if schema.CAVITY_BAND not in data:
        return 0.0
    value = np.asarray(data[schema.CAVITY_BAND], dtype=float)
    if value.shape != () or not np.isfinite(value) or value < 0:
        raise InvalidInput(
            "the cavity's band is not one number >= 0",
            field=f"{source}: {schema.CAVITY_BAND}",
            value=value.tolist(),
            expected="a length >= 0 (m)",
        )
    return float(value)
