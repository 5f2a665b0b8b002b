"""Task documents placed by ``[registration]`` instead of ``[cavity] origin`` / ``rotation``, for the tests.

The fiducials' robot points are the image points (mm) mapped through the document's own ``origin`` and
``rotation``, computed here with trimesh's rotation matrices (not the package's ``rotation_from_spec``), plus
seeded Gaussian noise of RMS ``noise`` (m, 3-D). With no noise the registered task must be the typed one.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import trimesh

__all__ = ["FIDUCIALS", "typed_placement", "registered_doc"]

#: Five image points (LPS, mm) about a mastoid-sized cavity at the image origin: spread, not coplanar.
FIDUCIALS = np.array([[-15.0, -10.0, 5.0], [12.0, -8.0, -3.0], [3.0, 14.0, 8.0], [-6.0, 5.0, -12.0], [9.0, 9.0, 10.0]])

_AXES = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}


def typed_placement(doc: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(R, o) of the document's ``[cavity] origin`` / ``rotation`` (intrinsic products of the listed turns)."""
    R = np.eye(3)
    for axis, angle in doc["cavity"]["rotation"]:
        R = R @ trimesh.transformations.rotation_matrix(angle, _AXES[axis])[:3, :3]
    return R, np.asarray(doc["cavity"]["origin"], dtype=float)


def registered_doc(
    doc: dict[str, Any],
    *,
    image: np.ndarray = FIDUCIALS,
    noise: float = 0.0,
    fle: float = 2e-4,
    seed: int = 0,
    **extra: Any,
) -> dict[str, Any]:
    """``doc`` with ``[registration]`` of ``image`` (mm) mapped through its placement (+ noise, m), its
    ``origin`` / ``rotation`` removed; ``extra`` keys go into ``[registration]``."""
    R, o = typed_placement(doc)
    robot = np.asarray(image, dtype=float) * 1e-3 @ R.T + o
    if noise:
        robot = robot + np.random.default_rng(seed).normal(0.0, noise / np.sqrt(3.0), robot.shape)
    out = copy.deepcopy(doc)
    out["cavity"] = {k: v for k, v in out["cavity"].items() if k not in ("origin", "rotation")}
    out["registration"] = {"image_points": np.asarray(image).tolist(), "robot_points": robot.tolist(), "fle": fle, **extra}
    return out
