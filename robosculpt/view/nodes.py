"""The scene's vocabulary: meshcat paths of every node, their colours, and transform helpers."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["ROOT", "ARM", "PATHS", "COLOURS", "Y_UP", "translation", "pose", "segment_transform"]

ROOT = "robosculpt"
ARM = f"{ROOT}/arm"
PATHS = {
    "cone": f"{ROOT}/cavity/cone",
    "section": f"{ROOT}/cavity/section",
    "opening": f"{ROOT}/cavity/opening",
    "clearance_sphere": f"{ROOT}/cavity/clearance_sphere",
    "cavity_mesh": f"{ROOT}/cavity/mesh",
    "head": f"{ROOT}/patient/head",
    "table": f"{ROOT}/patient/table",
    "desired": f"{ROOT}/paths/desired",
    "achieved": f"{ROOT}/paths/achieved",
    "tool_axes": f"{ROOT}/paths/tool_axes",
    "o_s": f"{ROOT}/frames/o_s",
    "tool": f"{ROOT}/frames/tool",
    "frame6": f"{ROOT}/frames/frame6",
    "witness": f"{ROOT}/collisions/witness",
    "removed": f"{ROOT}/cut/removed",
    "residual": f"{ROOT}/cut/residual",
    "visuals": f"{ARM}/visuals",
}

#: Colours (0xRRGGBB). The cone's orange and the links' blue are what the browser test looks for.
COLOURS: dict[str, Any] = {
    "cone": 0xE8740C,
    "section": 0xB34700,
    "opening": 0x222222,
    "clearance_sphere": 0x2CA02C,
    "head": 0x9FB7C9,
    "table": 0x8C8C8C,
    "desired": 0x111111,
    "achieved": 0x9467BD,
    "tool_axes": 0x7F7F7F,
    "witness": 0xFFC400,
    "violation": 0xFF0000,
    "critical": 0xC71585,
    "layers": (0x111111, 0x1F6F8B),  # a mesh task's desired path, alternate layers
    "removed": 0x7F8C99,  # a simulated cut's removed volume, translucent
    "residual": (0x00D2FF, 0x5A00C8),  # its residual material: 0 thick (cyan) .. the thickest (violet)
}
Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # three.js y -> world z


def translation(p: npt.ArrayLike) -> np.ndarray:
    """4x4 pure translation by p (m)."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


def pose(R: npt.ArrayLike, p: npt.ArrayLike) -> np.ndarray:
    """4x4 transform of rotation R and position p (m)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transform of a unit cylinder along y (three.js) onto the segment a-b (scaled along y)."""
    d = b - a
    length = float(np.linalg.norm(d))
    y = d / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y * max(length, 1e-6), z
    T[:3, 3] = 0.5 * (a + b)
    return T
