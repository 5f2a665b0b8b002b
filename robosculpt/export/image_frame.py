"""Where the image sits at the robot, and the map from the robot's base frame (m) back to image coordinates (LPS, mm).

The package's image convention (issue 24) is LPS in millimetres, as 3D Slicer writes files. A task places its
image at the robot by a rigid map ``p_base = R (0.001 p_mm) + o`` (m): ``[cavity] origin`` (o) and ``rotation``
(R) of a mesh or label task (the file's frame; a mesh file exported by Slicer is in LPS mm, ``units = "m"`` files
are scaled to mm), or the fiducial registration of ``[registration]``. A run records it as ``image_frame``
(:data:`robosculpt.schema.IMAGE_FRAME`, ``[R | o]``, 3x4): every mesh, label or segmentation task does. A run
of an older release records only its access frame (``cavity_frame``: R_s, o_b), which depends on the file's
contents and cannot be inverted to the file's frame, so the frame can be rebuilt from the task file instead
(:meth:`ImageFrame.from_task`). :meth:`ImageFrame.to_image` is the inverse map, ``p_mm = 1000 R^T (p - o)``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import schema
from ..errors import InvalidInput

__all__ = ["ImageFrame", "MM", "SAME_PLACEMENT"]

#: One image unit (mm) in metres.
MM = 1e-3
#: How far (m) the task file's placed cavity may lie from the run's recorded one (the same arithmetic: 0 here).
SAME_PLACEMENT = 1e-9


@dataclass(frozen=True, eq=False)
class ImageFrame:
    """The image's frame at the robot: ``p_base = rotation (0.001 p_mm) + origin``.

    Attributes:
        rotation: (3, 3) the image's L, P, S axes in the base frame (orthonormal, det +1).
        origin: (3,) the image's origin in the base frame (m).
        source: Where the frame came from (the run's array, a task file), for the provenance.
    """

    rotation: np.ndarray
    origin: np.ndarray
    source: str

    def __post_init__(self) -> None:
        R = np.asarray(self.rotation, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9):
            raise InvalidInput("the image frame's rotation is not a rotation", field=self.source, expected="orthonormal 3x3")
        if np.linalg.det(R) < 0:
            raise InvalidInput("the image frame's rotation is a reflection", field=self.source, expected="det +1")
        o = np.asarray(self.origin, dtype=float)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise InvalidInput("the image frame's origin is not a finite 3-vector", field=self.source, value=str(o.tolist()))

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str) -> ImageFrame | None:
        """The frame a run records (``image_frame``), or None when it records none.

        Raises:
            InvalidInput: the array is not 3x4, not finite, or its rotation is not a rotation.
        """
        if schema.IMAGE_FRAME not in data:
            return None
        a = np.asarray(data[schema.IMAGE_FRAME], dtype=float)
        where = f"{source}: {schema.IMAGE_FRAME}"
        if a.shape != (3, 4):
            raise InvalidInput("the recorded image frame has the wrong shape", field=where, value=a.shape, expected="(3, 4)")
        return cls(a[:, :3].copy(), a[:, 3].copy(), where)

    @classmethod
    def from_task(
        cls, file_or_preset: str | os.PathLike[str], run: Mapping[str, Any] | None = None, source: str = "run"
    ) -> ImageFrame:
        """The frame of a task file's (or preset's) ``[cavity]``: ``origin`` and ``rotation`` of a mesh or label cavity.

        With ``run`` (a run file's arrays), the task must be the one the run was planned from: its cavity file,
        placed by this frame, gives the run's ``cavity_vertices`` to 1 nm (:data:`SAME_PLACEMENT`), so that a
        wrong task file cannot draw the plan at the wrong place over the images.

        Raises:
            InvalidInput: the file cannot be read, its cavity is a cone (no image), it places its image by
                ``[registration]`` (then the run must record the registered frame), or it is not the run's task.
        """
        from .._resources import preset_path
        from .._validate import MAX_TOML_BYTES, parse_toml, read_text
        from ..model.rotations import rotation_from_spec

        path = preset_path(file_or_preset)
        doc = parse_toml(read_text(path, "task", MAX_TOML_BYTES, "task file"), str(path))
        cavity = doc.get("cavity")
        where = f"{path}: [cavity]"
        if not isinstance(cavity, dict) or cavity.get("kind", "cone") == "cone":
            raise InvalidInput(
                "the task's cavity is a cone: it has no image to place", field=where, expected='kind = "mesh", "label", ...'
            )
        if "registration" in doc:
            raise InvalidInput(
                "the task places its image by [registration]: the run records that frame (image_frame), a task file does not",
                field=f"{path}: [registration]",
                expected="a run that records image_frame, or a task placed by [cavity] origin and rotation",
            )
        for key in ("origin", "rotation"):
            if key not in cavity:
                raise InvalidInput("the task's cavity is not placed by hand", field=f"{where} {key}", expected="present")
        o = np.asarray(cavity["origin"], dtype=float)
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise InvalidInput(
                "not a finite 3-vector", field=f"{where} origin", value=str(cavity["origin"]), expected="3 numbers (m)"
            )
        R = rotation_from_spec(cavity["rotation"], "cavity.rotation")
        frame = cls(np.asarray(R, dtype=float), o, f"{path} [cavity] origin, rotation")
        if run is not None:
            frame._check_placement(run, source, cavity, path)
        return frame

    def _check_placement(self, run: Mapping[str, Any], source: str, cavity: Mapping[str, Any], path: Path) -> None:
        """The task's cavity file placed by this frame is the run's cavity (:meth:`from_task`)."""
        from ..task.mesh.io import load_volume

        if schema.CAVITY_VERTICES not in run:
            raise InvalidInput(
                "the run is not a mesh task's: the task file's image is not its",
                field=f"{source}: {schema.CAVITY_VERTICES}",
                expected="a mesh task's run",
            )
        name = cavity.get("file")
        if not isinstance(name, str):
            raise InvalidInput("the task's cavity names no file", field=f"{path}: [cavity] file", expected="a file name")
        file = Path(name) if Path(name).is_absolute() else path.resolve().parent / name
        kind = cavity.get("kind")
        mesh = load_volume(file, "cavity.file", units=cavity.get("units", "mm"), label=cavity.get("label"), kind=kind)
        placed = np.asarray(mesh.vertices, dtype=float) @ self.rotation.T + self.origin
        recorded = np.asarray(run[schema.CAVITY_VERTICES], dtype=float)
        off = float(np.abs(placed - recorded).max()) if placed.shape == recorded.shape else float("inf")
        if not off <= SAME_PLACEMENT:
            raise InvalidInput(
                "the task file does not place the run's cavity: it is not the task the run was planned from",
                field="image_frame",
                value=f"{off:.3g} m" if np.isfinite(off) else f"{len(placed)} vertices, the run's {len(recorded)}",
                expected=f"the run's cavity within {SAME_PLACEMENT:g} m",
            )

    def to_image(self, points: ArrayLike) -> np.ndarray:
        """Base-frame points (m), (..., 3), in image coordinates (LPS, mm): ``1000 R^T (p - o)``."""
        p = np.asarray(points, dtype=float)
        return ((p - self.origin) @ self.rotation) / MM

    def to_base(self, points_mm: ArrayLike) -> np.ndarray:
        """Image points (LPS, mm), (..., 3), in the base frame (m): ``R (0.001 p) + o``."""
        return (np.asarray(points_mm, dtype=float) * MM) @ self.rotation.T + self.origin

    def record(self) -> dict[str, Any]:
        """The frame as JSON for the provenance."""
        return {"source": self.source, "rotation": self.rotation.tolist(), "origin_m": self.origin.tolist()}
