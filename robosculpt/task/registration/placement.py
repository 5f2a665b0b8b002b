"""The image frame placed at the robot by ``[registration]``: the rotation and origin a task file's
``[cavity]`` would otherwise give by hand.

:func:`placement` turns the table into ``(R, o)`` with ``x_robot = o + R (x_image_mm * 1e-3)``: the same
convention as ``[cavity] origin`` / ``rotation`` ("where the file's origin sits in the base frame, m", and
the file frame's orientation) for a file read in mm (``units = "mm"``) whose coordinates are the image's
(LPS). Pass them where the task builds the cavity (``MeshCavity.place(mesh_m, origin=o, rotation=R, ...)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ...errors import RobosculptError
from .rigid import RigidRegistration, register_fiducials
from .table import Fiducials, fiducials_from_table

__all__ = ["placement", "registration_from_table"]


def registration_from_table(raw: Mapping[str, Any], *, where: str = "registration") -> tuple[Fiducials, RigidRegistration]:
    """A task file's ``[registration]`` checked and fitted: the fiducials and their rigid registration.

    Raises:
        InvalidInput: the table or its fiducials are refused (:mod:`~robosculpt.task.registration.table`),
            or the fiducials are mirrored (:mod:`~robosculpt.task.registration.rigid`).
    """
    fiducials = fiducials_from_table(raw, where=where)
    try:
        fit = register_fiducials(fiducials)
    except RobosculptError as exc:  # the fit names its argument; the table's field is under [registration]
        if exc.field is not None and not exc.field.startswith(where):
            raise exc.named(f"{where}.{exc.field}") from None
        raise
    return fiducials, fit


def placement(raw: Mapping[str, Any], *, where: str = "registration") -> tuple[np.ndarray, np.ndarray]:
    """``[registration]`` as the image frame's placement at the robot: (rotation (3, 3), origin (3,) m).

    ``x_robot = origin + rotation @ (x_image_mm * 1e-3)``, for image coordinates in LPS (mm).

    Raises:
        InvalidInput: as :func:`registration_from_table`.
    """
    _, fit = registration_from_table(raw, where=where)
    return fit.rotation.copy(), fit.translation.copy()
