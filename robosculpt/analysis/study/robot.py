"""The study's robot (``[robot]``): a DH table, every parameter of which can vary, or a URDF's text (limits and base)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..._resources import default_table_path
from ..._validate import MAX_URDF_BYTES, read_text
from ...errors import InvalidInput
from ...model.dh import DHTable
from ...model.urdf_check import check_urdf
from .file import RobotKeys, study_path

__all__ = ["RobotSource", "robot_source"]


@dataclass(frozen=True)
class RobotSource:
    """The study's robot: a DH table (every parameter can vary) or a URDF's text (limits and base only)."""

    table: DHTable | None
    urdf: str | None
    source: str
    tool_frame: str | None = None
    package_dirs: tuple[str, ...] = ()


def robot_source(keys: RobotKeys, folder: Path) -> RobotSource:
    """The robot ``[robot]`` names, read and checked (files relative to the study's ``folder``).

    Raises:
        InvalidInput: both ``dh`` and ``urdf``, an empty tool frame, or a table or URDF that does not load.
    """
    tool = keys.tool_frame
    if tool is not None and not tool:
        raise InvalidInput("must be a frame name", field="robot.tool_frame", value=tool)
    if keys.dh is not None and keys.urdf is not None:
        raise InvalidInput("a robot is a DH table or a URDF", field="robot", expected="dh or urdf, not both")
    if keys.urdf is not None:
        path = study_path(keys.urdf, "robot.urdf", folder)
        text = read_text(path, "robot.urdf", MAX_URDF_BYTES, "URDF file")
        check_urdf(text, str(path))
        return RobotSource(None, text, str(path), tool, (str(path.resolve().parent),))
    path = study_path(keys.dh, "robot.dh", folder) if keys.dh is not None else default_table_path()
    return RobotSource(DHTable.load(path), None, str(path), tool)
