"""A candidate's design: the study's robot and tasks with the parameters set, built in memory.

Each parameter records its value in a :class:`~robosculpt.analysis.study.draft.Draft` (its kind's
``apply``, :mod:`~robosculpt.analysis.study.parameters`): DH fields (``joint3.d``), ``base.*`` and
``tool.*`` are the values themselves (m, rad); ``cavity.origin.*`` is an offset (m) of every task's
cone origin from where its task file puts it, in world axes; ``cavity.tilt.x|y`` turns every cone
about its own x_s / y_s (R_s Rx(a) Ry(b), rad, as ``placement --tilts``); ``cavity.clearance_margin``
is c_cl (m) of (4.21).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ...model.dh import DHTable
from ...model.robot import Robot
from ...task.arrays import AnyTaskSpec
from .draft import Draft
from .study import Study

__all__ = ["Design", "build_design", "build_robot"]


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


def build_design(study: Study, values: Sequence[float]) -> Design:
    """The design at ``values`` (one per parameter, in the study's order).

    Raises:
        InvalidInput: a value the DH table, the URDF or the task rejects (a joint's lower limit
            above its upper, a negative clearance margin, ...).
    """
    src = study.robot
    draft = Draft(src.table, src.urdf)
    for p, v in zip(study.parameters, values, strict=True):
        p.apply(draft, float(v))
    urdf, table = draft.robot()
    specs = tuple(draft.task(t.spec()) for t in study.tasks)
    return Design(urdf, table, specs, src.tool_frame, src.package_dirs)


def build_robot(study: Study, values: Sequence[float]) -> tuple[str, DHTable | None]:
    """The URDF text and (a DH robot) the table of the design at ``values``, without its tasks: what is exported
    (``best/``, ``front/``) needs no task, and a cohort's mesh tasks would each be planned to be moved.

    Raises:
        InvalidInput: a value the DH table or the URDF rejects.
    """
    src = study.robot
    draft = Draft(src.table, src.urdf)
    for p, v in zip(study.parameters, values, strict=True):
        p.apply(draft, float(v))
    return draft.robot()
