"""The design measures beside mu1 (issue 26): the global conditioning index, the dexterous volume, the robot's size.

* :func:`gci`: the global conditioning index of Gosselin & Angeles (1991), GCI = integral of 1/kappa over the
  workspace / its volume, taken over the cavity's workspace as the mean of 1/kappa over the run's samples (the
  path samples the cavity; uniformly in time, so where the path dwells counts more). kappa is the run's
  condition number, :attr:`~robosculpt.ik.result.IKResult.condition`: of J_aug (5.32) for a RoBoSculpt-like
  robot (7 joints, the last prismatic), of the geometric J otherwise, as the run's own measures. J_aug rather
  than a homogenised 6xN J: it is square, so kappa is finite away from singularities and 1/kappa is in (0, 1];
  it is the matrix the thesis's IK inverts, so its conditioning is that of the solve; and it is the
  ``max_condition`` of the same runs (no second Jacobian to compute). Its units: the linear rows are in m/rad
  (m/m for the prismatic column), the angular rows in rad/rad, the e_N row m/m, i.e. lengths in metres, an
  implied characteristic length of 1 m. kappa, and so the GCI, is therefore not invariant to the length unit
  (a robot of links ~0.07 m has linear rows ~10x smaller than its angular ones); it ranks designs of one layout
  and scale, which is what a study compares. Dimensionless, in [0, 1], higher is better.
* :func:`run_dexterous_volume`: the dexterous-workspace volume over the cavity (m^3), by
  :mod:`~robosculpt.analysis.study.dexterity`, seeded from the run.
* :func:`link_length_sum`: the robot's size (m), of the design alone (module of :func:`design_measures`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ...errors import InvalidInput

if TYPE_CHECKING:
    from ...ik.result import IKResult
    from ...model.dh import DHTable
    from ...model.robot import Robot
    from ...task.arrays import AnyTaskSpec

__all__ = [
    "DesignParts",
    "gci",
    "max_inclination",
    "run_dexterous_volume",
    "link_length_sum",
    "urdf_link_length_sum",
    "design_link_length_sum",
]


class DesignParts(Protocol):
    """What the design measures read of a candidate's :class:`~robosculpt.analysis.study.design.Design`."""

    @property
    def urdf(self) -> str: ...

    @property
    def table(self) -> DHTable | None: ...

    def robot(self, source: str = "<design>") -> Robot: ...


def gci(result: IKResult) -> float:
    """The global conditioning index over the run: mean over its samples of 1 / kappa (module docstring); 0 at kappa = inf."""
    kappa = np.asarray(result.condition, dtype=float)
    if not kappa.size:
        return math.nan
    with np.errstate(divide="ignore"):
        return float(np.mean(np.where(np.isfinite(kappa), 1.0 / kappa, 0.0)))


def max_inclination(spec: AnyTaskSpec) -> float:
    """The task's bound (rad) on the tool axis's inclination from the access direction -z_s.

    A mesh task: its ``[orientation] max_inclination``. A cone task: the tanh law's phibar (|phi| < phibar, (4.7)),
    or the constant inclination's |phi|.

    Raises:
        InvalidInput: a task of neither kind.
    """
    search = getattr(spec, "search", None)
    if search is not None and hasattr(search, "max_inclination"):
        return float(search.max_inclination)
    law = getattr(spec, "orientation", None)
    if law is None:
        raise InvalidInput("the task has no inclination bound", field="task", value=type(spec).__name__)
    if law.inclination == "tanh":
        return abs(float(law.nominal_inclination))
    return abs(float(law.inclination))


def run_dexterous_volume(robot: Robot, spec: AnyTaskSpec, result: IKResult) -> float:
    """The dexterous volume (m^3) over the cavity of ``spec`` (:mod:`~robosculpt.analysis.study.dexterity`'s defaults).

    The region is the task's desired burr centres (every sample's p_d) in its cone's section frame, grown by
    :data:`~robosculpt.analysis.study.dexterity.MARGIN`; each position's IK starts from the run's q at the sample
    whose tool position is nearest.
    """
    from ...model.chain import KinematicChain
    from .dexterity import cone_axes, dexterous_volume, grid_over

    cone = spec.cone
    grid = grid_over(result.task.p, cone.origin, cone.rotation)
    axes = cone_axes(cone.rotation, max_inclination(spec))
    chain = KinematicChain.of(robot)
    if chain is None:
        raise InvalidInput("the dexterous volume needs one-axis joints", field="robot", value=robot.source)
    positions = chain.kinematics(result.q)[0]
    return dexterous_volume(robot, grid, axes, result.q, positions)[0]


def link_length_sum(table: DHTable) -> float:
    """The sum (m) over a DH table's rows of |a_i| + |d_i|, d_i the row's constant offset.

    A prismatic row's variable part (q) is not in it, its constant ``d`` is; the base and tool placements
    (``[base]``, ``[tool]``) are not: they place the robot and its tool frame, they are not links.
    """
    return float(sum(abs(j.a) + abs(j.d) for j in table.joints))


def urdf_link_length_sum(urdf_text: str, tool_link: str) -> float:
    """The sum (m) of the translation norms |xyz| of the URDF joint origins on the chain from the root to ``tool_link``.

    Fixed joints on the chain count (a link's length may sit in one); the joint from the ``world`` link (the
    robot's placement, ``base_fixed`` of a generated URDF) does not. A prismatic joint's travel is not in it.

    Raises:
        InvalidInput: no link ``tool_link`` in the URDF.
    """
    import io

    import yourdfpy

    from ...model.urdf_check import quiet_yourdfpy

    with quiet_yourdfpy():
        urdf = yourdfpy.URDF.load(io.BytesIO(urdf_text.encode("utf-8")), build_scene_graph=False, load_meshes=False)
    into = {j.child: j for j in urdf.robot.joints}
    if tool_link not in urdf.link_map:
        raise InvalidInput("no such link", field="tool_frame", value=tool_link, expected="a link of the URDF")
    total, link, seen = 0.0, tool_link, set()
    while link in into and link not in seen:
        seen.add(link)
        joint = into[link]
        if joint.parent != "world" and joint.origin is not None:
            total += float(np.linalg.norm(np.asarray(joint.origin)[:3, 3]))
        link = joint.parent
    return total


def design_link_length_sum(design: DesignParts) -> float:
    """:func:`link_length_sum` of a design's DH table, or :func:`urdf_link_length_sum` of its URDF (to its tool link)."""
    if design.table is not None:
        return link_length_sum(design.table)
    robot = design.robot()
    frame = robot.model.frames[robot.tool_id]
    return urdf_link_length_sum(design.urdf, _link_of(robot, frame))


def _link_of(robot: Robot, frame: object) -> str:
    """The URDF link a Pinocchio frame stands for: the frame itself when it is a body, else its parent body."""
    import pinocchio as pin

    while getattr(frame, "type", None) != pin.FrameType.BODY and getattr(frame, "parentFrame", 0) > 0:
        frame = robot.model.frames[frame.parentFrame]  # type: ignore[attr-defined]
    return str(frame.name)  # type: ignore[attr-defined]
