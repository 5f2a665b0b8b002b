"""Design edits of an existing URDF with yourdfpy (section 6.2.1: redesign without XML).

Users change the design either in the DH TOML (then regenerate the URDF) or
directly in a URDF with these functions, so a scripted design sweep is a loop
of :func:`edit_urdf` calls. Every edit validates the joint name and values and
returns a new ``yourdfpy.URDF``; :func:`save_urdf` writes atomically.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import finite_number, finite_vector
from ..errors import InvalidInput, ModelError
from ..io import atomic_write_text
from .rotations import matrix_to_rpy, rpy_to_matrix

__all__ = [
    "load_urdf",
    "save_urdf",
    "urdf_to_string",
    "set_joint_origin",
    "set_joint_limits",
    "set_base_placement",
    "edit_urdf",
    "joint_origin",
    "origin_xyz_rpy",
]


def load_urdf(path: str | os.PathLike[str]) -> Any:
    """Load a URDF with yourdfpy (no meshes, no scene graph)."""
    import yourdfpy

    path = Path(path)
    if not path.is_file():
        raise InvalidInput("no such URDF file", field="urdf", value=str(path))
    try:
        return yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # yourdfpy raises lxml / ValueError / KeyError variants
        raise ModelError(f"yourdfpy cannot load the URDF: {exc}", field="urdf", value=str(path)) from exc


def urdf_to_string(urdf: Any) -> str:
    """The URDF XML text of a yourdfpy model."""
    text = urdf.write_xml_string()
    return text.decode("utf-8") if isinstance(text, bytes) else text


def save_urdf(urdf: Any, path: str | os.PathLike[str]) -> Path:
    """Write a yourdfpy model to ``path`` atomically."""
    atomic_write_text(path, urdf_to_string(urdf))
    return Path(path)


def _joint(urdf: Any, name: str) -> Any:
    if name not in urdf.joint_map:
        raise InvalidInput("no such joint in the URDF", field="joint", value=name, expected="one of " + ", ".join(urdf.joint_map))
    return urdf.joint_map[name]


def joint_origin(urdf: Any, name: str) -> np.ndarray:
    """4x4 origin of joint ``name`` (identity when the URDF gives none)."""
    j = _joint(urdf, name)
    return np.eye(4) if j.origin is None else np.array(j.origin, dtype=float)


def set_joint_origin(urdf: Any, name: str, xyz: Any = None, rpy: Any = None) -> Any:
    """Replace the origin translation (m) and/or rotation (URDF rpy, rad) of a joint.

    Components that are not given keep their current value. Returns ``urdf``
    (modified in place) for chaining.
    """
    j = _joint(urdf, name)
    T = joint_origin(urdf, name)
    if xyz is not None:
        T[:3, 3] = finite_vector(xyz, f"{name}.xyz", 3)
    if rpy is not None:
        T[:3, :3] = rpy_to_matrix(finite_vector(rpy, f"{name}.rpy", 3))
    j.origin = T
    return urdf


def set_joint_limits(urdf: Any, name: str, lower: float | None = None, upper: float | None = None) -> Any:
    """Replace the lower and/or upper limit (rad or m) of a moving joint."""
    j = _joint(urdf, name)
    if j.type == "fixed":
        raise InvalidInput("a fixed joint has no limits", field="joint", value=name)
    if j.limit is None:
        import yourdfpy

        j.limit = yourdfpy.Limit(effort=100.0, velocity=10.0, lower=-np.pi, upper=np.pi)
    lo = j.limit.lower if lower is None else finite_number(lower, f"{name}.lower")
    hi = j.limit.upper if upper is None else finite_number(upper, f"{name}.upper")
    if not lo < hi:
        raise InvalidInput(
            "lower limit must be below upper limit", field=f"{name}.lower", value=(lo, hi), expected="lower < upper"
        )
    j.limit.lower, j.limit.upper = float(lo), float(hi)
    return urdf


def set_base_placement(urdf: Any, xyz: Any = None, rpy: Any = None, joint: str = "base_fixed") -> Any:
    """Move the robot's base: the origin of the fixed ``world`` → ``base_link`` joint."""
    if joint not in urdf.joint_map:
        raise InvalidInput(
            "the URDF has no base joint",
            field="base",
            value=joint,
            expected="a fixed joint from 'world' to 'base_link' (robosculpt dh2urdf writes one)",
        )
    return set_joint_origin(urdf, joint, xyz, rpy)


def edit_urdf(
    source: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    joint: str | None = None,
    xyz: Any = None,
    rpy: Any = None,
    lower: float | None = None,
    upper: float | None = None,
    base_xyz: Any = None,
    base_rpy: Any = None,
) -> Any:
    """Load ``source``, apply the edits, optionally save to ``output``; return the model.

    Example (d3 = 0.09 m: in the generated standard-DH URDF joint3's origin is Rx(alpha2) Tz(d3), i.e. xyz = (0, d3, 0))::

        edit_urdf("urdf/robosculpt.urdf", "variant.urdf", joint="joint3", xyz=[0, 0.09, 0])
    """
    urdf = load_urdf(source)
    if (xyz is not None or rpy is not None or lower is not None or upper is not None) and joint is None:
        raise InvalidInput("an origin or limit edit needs a joint", field="joint")
    if joint is not None:
        if xyz is not None or rpy is not None:
            set_joint_origin(urdf, joint, xyz, rpy)
        if lower is not None or upper is not None:
            set_joint_limits(urdf, joint, lower, upper)
    if base_xyz is not None or base_rpy is not None:
        set_base_placement(urdf, base_xyz, base_rpy)
    if output is not None:
        save_urdf(urdf, output)
    return urdf


def origin_xyz_rpy(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xyz, rpy) of a 4x4 transform, URDF convention."""
    return np.array(T[:3, 3]), matrix_to_rpy(T[:3, :3])
