"""A design being built: what each study parameter's ``apply`` changes, before the robot and the tasks are made.

A parameter (:mod:`~robosculpt.analysis.study.parameters`) records its value here; :func:`~robosculpt.analysis.
study.design.build_design` then makes the URDF and the task specs. A DH robot's joint fields are gathered
per joint and applied together at the end (:meth:`~robosculpt.model.DHTable.with_joint` checks a joint's
limits as a pair); a URDF robot is edited in the parameters' order.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ...errors import InvalidInput
from ...model.dh import DHTable, Placement
from ...model.rotations import rot_x, rot_y
from ...task.arrays import AnyTaskSpec

__all__ = ["Draft", "placed"]


def placed(p: Placement, part: str, axis: int, value: float) -> Placement:
    """``p`` with component ``axis`` of its ``xyz`` (m) or ``rpy`` (rad) set to ``value``."""
    xyz, rpy = list(p.xyz), list(p.rpy)
    (xyz if part == "xyz" else rpy)[axis] = value
    return Placement((xyz[0], xyz[1], xyz[2]), (rpy[0], rpy[1], rpy[2]))


@dataclass
class Draft:
    """The edits of one candidate, as its parameters apply them.

    Attributes:
        table: The DH robot's table (its base and tool already placed), or None for a URDF robot.
        urdf_text: The URDF robot's text (None for a DH robot).
        joints: Per joint, the DH fields and limits to set (m, rad), applied together by :meth:`robot`.
        origin: Offsets (m) of every task's cone origin, by world axis (0, 1, 2).
        tilt: The cone's turns about its own x_s and y_s (rad): R_s Rx(tilt[0]) Ry(tilt[1]).
        cone: Other cone fields replaced (``clearance_margin``, m).
    """

    table: DHTable | None
    urdf_text: str | None
    joints: dict[str, dict[str, float]] = field(default_factory=dict)
    origin: dict[int, float] = field(default_factory=dict)
    tilt: list[float] = field(default_factory=lambda: [0.0, 0.0])
    cone: dict[str, float] = field(default_factory=dict)
    _urdf: Any = None  # the yourdfpy.URDF being edited (untyped third party), loaded on the first edit

    def urdf(self) -> Any:
        """The URDF robot's model (``yourdfpy.URDF``) to edit in place, loaded on first use."""
        if self._urdf is None:
            import yourdfpy

            from ...model.urdf_check import quiet_yourdfpy

            with quiet_yourdfpy():
                self._urdf = yourdfpy.URDF.load(
                    io.BytesIO((self.urdf_text or "").encode("utf-8")), build_scene_graph=False, load_meshes=False
                )
        return self._urdf

    def move_base(self, part: str, axis: int, value: float) -> None:
        """Set the base's ``xyz`` (m) or ``rpy`` (rad) component ``axis``."""
        if self.table is not None:
            self.table = replace(self.table, base=placed(self.table.base, part, axis, value))
            return
        from ...model.urdf_edit import joint_origin, origin_xyz_rpy, set_base_placement

        urdf = self.urdf()
        xyz, rpy = origin_xyz_rpy(joint_origin(urdf, "base_fixed") if "base_fixed" in urdf.joint_map else np.eye(4))
        (xyz if part == "xyz" else rpy)[axis] = value
        set_base_placement(urdf, xyz, rpy)

    def move_tool(self, part: str, axis: int, value: float) -> None:
        """Set the tool frame's ``xyz`` (m) or ``rpy`` (rad) component ``axis`` (a DH robot's).

        Raises:
            InvalidInput: the robot is a URDF's (its tool frame is a link of the file).
        """
        if self.table is None:
            raise InvalidInput("a URDF robot's tool cannot vary", field="tool", expected="a [robot] dh")
        self.table = replace(self.table, tool=placed(self.table.tool, part, axis, value))

    def robot(self) -> tuple[str, DHTable | None]:
        """The candidate's URDF text and (a DH robot) its table."""
        if self.table is not None:
            from ...model.urdf_gen import dh_to_urdf

            table = self.table
            for joint, fields in self.joints.items():
                table = table.with_joint(joint, **fields)
            return dh_to_urdf(table), table
        if self._urdf is None:
            return self.urdf_text or "", None
        from ...model.urdf_edit import urdf_to_string

        return urdf_to_string(self._urdf), None

    def task(self, spec: AnyTaskSpec) -> AnyTaskSpec:
        """``spec`` with the cavity's edits: its cone moved by the offsets, turned by the tilt, its fields replaced."""
        cone = spec.cone
        origin = cone.origin.copy()
        for axis, offset in self.origin.items():
            origin[axis] += offset
        rotation = cone.rotation @ rot_x(self.tilt[0]) @ rot_y(self.tilt[1])
        return spec.with_cone(origin=origin, rotation=rotation, **self.cone)
