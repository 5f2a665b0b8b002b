"""A DH table's URDF: joints, DH frames and generated link geometry (section 3.1, B.2).

Layout written by :func:`dh_to_urdf` (N joints):

* links ``world`` -> (fixed ``base_fixed``, the ``[base]`` transform) -> ``base_link``
  = DH frame 0;
* joint ``joint_i`` (name from the table) moves link ``link{i}``. In the
  modified convention ``link{i}`` *is* DH frame i. In the standard convention
  the joint acts about z_{i-1}, before the constant ``Tx(a_i) Rx(alpha_i)``, so
  ``link{i}`` is the frame ``F_{i-1} Rz(theta_i + q_i) Tz(d_i)`` and the constant
  part is carried by the origin of the next joint;
* every DH frame i is also a massless link ``frame{i}`` (fixed joint
  ``frame{i}_fixed``), so ``frame6`` is the base of the prismatic joint
  (section 4.1.4) in both conventions;
* ``tool`` is ``frame{N}`` followed by the ``[tool]`` transform: the end
  effector (frame 7 of the thesis when ``[tool]`` is the identity).

Each ``link{i}`` has a cylinder from its origin to the next joint's origin
(the d and a offsets) and, for revolute joints, a housing cylinder on the
joint axis, as visual and collision geometry.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..io import atomic_write_text
from .dh import DHTable, dh_transform
from .rotations import matrix_to_rpy, rot_x

__all__ = ["dh_to_urdf", "write_urdf", "LINK_RADIUS", "HOUSING_RADIUS", "HOUSING_LENGTH", "TOOL_RADIUS", "TOOL_LENGTH"]

#: Radius (m) of the link cylinders and of the joint housings (length HOUSING_LENGTH) in the generated URDF.
LINK_RADIUS = 0.010
HOUSING_RADIUS = 0.012
HOUSING_LENGTH = 0.024
#: The last (prismatic) link is drawn as the exposed tool: a shaft of TOOL_LENGTH ending at the tip. The
#: telescoping part that slides inside the supporting link is not modelled (it cannot collide with it).
TOOL_RADIUS = 0.003
TOOL_LENGTH = 0.025


# -------------------------------------------------------------------- URDF
def _fmt(x: float) -> str:
    x = 0.0 if abs(x) < 1e-15 else float(x)
    return repr(x)


def _origin(parent: ET.Element, T: np.ndarray) -> None:
    rpy = matrix_to_rpy(T[:3, :3])
    ET.SubElement(parent, "origin", xyz=" ".join(_fmt(v) for v in T[:3, 3]), rpy=" ".join(_fmt(v) for v in rpy))


def _segment_cylinder(link: ET.Element, end: np.ndarray, radius: float, rgba: str, name: str) -> None:
    """Visual + collision cylinder from the link origin to ``end`` (link frame)."""
    length = float(np.linalg.norm(end))
    if length < 1e-6:
        return
    axis = end / length
    # rotation taking z to axis
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    s, c = np.linalg.norm(v), float(z @ axis)
    if s < 1e-12:
        R = np.eye(3) if c > 0 else rot_x(math.pi)
    else:
        k = v / s
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + s * K + (1 - c) * K @ K
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = 0.5 * end
    _cylinder(link, T, radius, length, rgba, name)


def _cylinder(link: ET.Element, T: np.ndarray, radius: float, length: float, rgba: str, name: str) -> None:
    for tag in ("visual", "collision"):
        el = ET.SubElement(link, tag, name=f"{name}")
        _origin(el, T)
        geom = ET.SubElement(el, "geometry")
        ET.SubElement(geom, "cylinder", radius=_fmt(radius), length=_fmt(length))
        if tag == "visual":
            mat = ET.SubElement(el, "material", name=f"{name}_material")
            ET.SubElement(mat, "color", rgba=rgba)


def _inertial(link: ET.Element, mass: float = 0.1) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_fmt(mass))
    ET.SubElement(inertial, "inertia", ixx="1e-4", ixy="0", ixz="0", iyy="1e-4", iyz="0", izz="1e-4")


def _fixed(robot: ET.Element, name: str, parent: str, child: str, T: np.ndarray) -> None:
    j = ET.SubElement(robot, "joint", name=name, type="fixed")
    _origin(j, T)
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)


_LINK_RGBA = ("0.75 0.75 0.78 1", "0.25 0.45 0.80 1")


def dh_to_urdf(table: DHTable) -> str:
    """The URDF (as a string) of a DH table; layout in the module docstring."""
    std = table.convention == "standard"
    robot = ET.Element("robot", name=table.name)
    ET.SubElement(robot, "link", name="world")
    base = ET.SubElement(robot, "link", name="base_link")
    _inertial(base, 1.0)
    _fixed(robot, "base_fixed", "world", "base_link", table.base.matrix())

    n = table.n
    # Constant transform between link{i} and DH frame i (identity for modified DH).
    post = []
    for j in table.joints:
        P = np.eye(4)
        if std:
            P[:3, :3] = rot_x(j.alpha)
            P[0, 3] = j.a
        post.append(P)

    def origin_of(i: int) -> np.ndarray:
        """Origin of joint i (0-based) in its parent link's frame."""
        j = table.joints[i]
        theta = j.theta
        d = j.d
        if std:
            A = post[i - 1] if i > 0 else np.eye(4)
            return A @ dh_transform(theta, d, 0.0, 0.0, "standard")
        return dh_transform(theta, d, j.a, j.alpha, "modified")

    parent = "base_link"
    base_segment = origin_of(0)[:3, 3]
    _segment_cylinder(base, base_segment, LINK_RADIUS, _LINK_RGBA[0], "base_segment")
    for i, j in enumerate(table.joints):
        child = f"link{i + 1}"
        link = ET.SubElement(robot, "link", name=child)
        _inertial(link)
        rgba = _LINK_RGBA[(i + 1) % 2]
        if j.type == "revolute":
            T = np.eye(4)
            _cylinder(link, T, HOUSING_RADIUS, HOUSING_LENGTH, rgba, f"{child}_housing")
        if i + 1 < n:
            _segment_cylinder(link, origin_of(i + 1)[:3, 3], LINK_RADIUS, rgba, f"{child}_segment")
        elif j.type == "prismatic":
            # the exposed tool shaft, ending at the tool tip (link origin)
            T = np.eye(4)
            T[2, 3] = -0.5 * TOOL_LENGTH
            _cylinder(link, T, TOOL_RADIUS, TOOL_LENGTH, "0.85 0.65 0.20 1", f"{child}_tool")
        kind = "revolute" if j.type == "revolute" else "prismatic"
        joint = ET.SubElement(robot, "joint", name=j.name, type=kind)
        _origin(joint, origin_of(i))
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower=_fmt(j.lower), upper=_fmt(j.upper), effort="100", velocity="10")
        ET.SubElement(robot, "link", name=f"frame{i + 1}")
        _fixed(robot, f"frame{i + 1}_fixed", child, f"frame{i + 1}", post[i])
        parent = child
    ET.SubElement(robot, "link", name="frame0")
    _fixed(robot, "frame0_fixed", "base_link", "frame0", np.eye(4))
    ET.SubElement(robot, "link", name="tool")
    _fixed(robot, "tool_fixed", f"frame{n}", "tool", table.tool.matrix())
    ET.indent(robot, space="  ")
    header = (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by robosculpt from a DH table ({table.convention} convention). "
        "Edit the TOML and regenerate with `robosculpt dh2urdf`. -->\n"
    )
    return header + ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(table: DHTable, path: str | os.PathLike) -> Path:
    """Write :func:`dh_to_urdf` of ``table`` to ``path`` atomically."""
    atomic_write_text(path, dh_to_urdf(table))
    return Path(path)
