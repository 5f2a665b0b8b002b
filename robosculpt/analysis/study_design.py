"""A candidate's design: the study's robot and tasks with the parameters set, built in memory.

DH fields (``joint3.d``), ``base.*`` and ``tool.*`` are the values themselves (m, rad);
``cavity.origin.*`` is an offset (m) of every task's cone origin from where its task file puts
it, in world axes; ``cavity.tilt.x|y`` turns every cone about its own x_s / y_s
(R_s Rx(a) Ry(b), rad, as ``placement --tilts``); ``cavity.clearance_margin`` is c_cl (m) of (4.21).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..model.dh import DHTable, Placement
from ..model.robot import Robot
from ..model.rotations import rot_x, rot_y
from ..task.arrays import AnyTaskSpec
from .study_file import Study

__all__ = ["Design", "build_design"]


@dataclass(frozen=True)
class Design:
    """A candidate's robot (URDF text, and its DH table when the study has one) and task specs."""

    urdf: str
    table: DHTable | None
    specs: tuple[AnyTaskSpec, ...]
    tool_frame: str | None
    package_dirs: tuple[str, ...]

    def robot(self, source: str = "<design>") -> Robot:
        """The design's robot, built from its URDF text (no file)."""
        return Robot.from_urdf_string(self.urdf, self.tool_frame, source=source, package_dirs=self.package_dirs)


def _placement(p: Placement, which: str, axis: int, value: float) -> Placement:
    xyz, rpy = list(p.xyz), list(p.rpy)
    (xyz if which == "xyz" else rpy)[axis] = value
    return Placement((xyz[0], xyz[1], xyz[2]), (rpy[0], rpy[1], rpy[2]))


def _table(table: DHTable, changes: list[tuple[tuple[str, str, Any], float]]) -> DHTable:
    rows: dict[str, dict[str, float]] = {}
    for (kind, a, b), v in changes:
        if kind == "dh":
            rows.setdefault(a, {})[b] = v
        elif kind == "base":
            table = replace(table, base=_placement(table.base, a, b, v))
        elif kind == "tool":
            table = replace(table, tool=_placement(table.tool, a, b, v))
    for joint, fields in rows.items():
        table = table.with_joint(joint, **fields)
    return table


def _urdf(text: str, changes: list[tuple[tuple[str, str, Any], float]]) -> str:
    import yourdfpy

    from ..model.urdf_check import quiet_yourdfpy
    from ..model.urdf_edit import joint_origin, origin_xyz_rpy, set_base_placement, set_joint_limits, urdf_to_string

    with quiet_yourdfpy():
        urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=False, load_meshes=False)
    for (kind, a, b), v in changes:
        if kind == "dh":
            set_joint_limits(urdf, a, **{b: v})
        elif kind == "base":
            xyz, rpy = origin_xyz_rpy(joint_origin(urdf, "base_fixed") if "base_fixed" in urdf.joint_map else np.eye(4))
            (xyz if a == "xyz" else rpy)[b] = v
            set_base_placement(urdf, xyz, rpy)
    return urdf_to_string(urdf)


def _spec(spec: AnyTaskSpec, changes: list[tuple[tuple[str, str, Any], float]]) -> AnyTaskSpec:
    cone = spec.cone
    origin, tilt, cone_changes = cone.origin.copy(), [0.0, 0.0], {}
    for (_, a, b), v in changes:
        if a == "origin":
            origin[b] += v
        elif a == "tilt":
            tilt[b] = v
        else:
            cone_changes[a] = v
    rotation = cone.rotation @ rot_x(tilt[0]) @ rot_y(tilt[1])
    return spec.with_cone(origin=origin, rotation=rotation, **cone_changes)


def build_design(study: Study, values: Sequence[float]) -> Design:
    """The design at ``values`` (one per parameter, in the study's order).

    Raises:
        InvalidInput: a value the DH table, the URDF or the task rejects (a joint's lower limit
            above its upper, a negative clearance margin, ...).
    """
    changes = [(p.target, float(v)) for p, v in zip(study.parameters, values, strict=True)]
    robot_changes = [c for c in changes if c[0][0] != "cavity"]
    cavity = [c for c in changes if c[0][0] == "cavity"]
    src = study.robot
    table = None
    if src.table is not None:
        from ..model.urdf_gen import dh_to_urdf

        table = _table(src.table, robot_changes)
        urdf = dh_to_urdf(table)
    else:
        urdf = _urdf(src.urdf or "", robot_changes) if robot_changes else (src.urdf or "")
    specs = tuple(_spec(t.spec(), cavity) for t in study.tasks)
    return Design(urdf, table, specs, src.tool_frame, src.package_dirs)
