"""A study's design variables: one frozen typed table per kind (a tagged union), each knowing its name and its edit.

A ``[[parameter]]`` row names what varies (``name = "joint3.d"``) and its range; the name's form picks
the kind, and the kind's :meth:`~Parameter.apply` records the value in the candidate's
:class:`~robosculpt.analysis.study.draft.Draft`:

============== ============================ ==========================================================
kind           name                         the value
============== ============================ ==========================================================
``dh_field``   ``JOINT.d|a|alpha|theta``    the DH field itself (m, rad); a DH robot only
``limit``      ``JOINT.lower|upper``        the joint's limit (rad or m)
``base``       ``base.xyz.x|y|z``,          the base's placement (m) or its roll, pitch, yaw (rad)
               ``base.rpy.r|p|y``
``tool``       ``tool.xyz.x|y|z``,          the tool frame's placement; a DH robot only
               ``tool.rpy.r|p|y``
``clearance``  ``cavity.clearance_margin``  c_cl of (4.21) (m), of every task
``offset``     ``cavity.origin.x|y|z``      an offset (m) of every task's cone origin from its file's, in world axes
``tilt``       ``cavity.tilt.x|y``          a turn (rad) of every cone about its own x_s / y_s: R_s Rx(a) Ry(b)
============== ============================ ==========================================================

A new kind is one class here, with its ``forms``, :meth:`~Parameter.match` and :meth:`~Parameter.apply`,
added to :data:`KINDS`. The kinds round-trip through msgspec (``msgspec.to_builtins(p)`` has its ``kind``;
:func:`from_builtins` reads it back).
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput
from .draft import Draft
from .robot import RobotSource

__all__ = [
    "Parameter",
    "DHField",
    "JointLimit",
    "BasePose",
    "ToolPose",
    "ClearanceMargin",
    "CavityOffset",
    "CavityTilt",
    "KINDS",
    "AnyParameter",
    "parameter",
    "from_builtins",
    "FORMS",
]

_XYZ = Annotated[int, Meta(ge=0, le=2, description="the axis: 0, 1, 2 for x, y, z (or r, p, y)")]
_AXES = {"xyz": "xyz", "rpy": "rpy"}
#: A kind's fields read from a name: a joint, a DH field or a bound, a part, an axis.
Fields = dict[str, str | int]


class Parameter(Table, tag_field="kind", frozen=True):
    """A design variable in [lower, upper] (m or rad); a subclass per kind says what it changes."""

    name: Annotated[str, Meta(description="what varies, e.g. joint3.d")]
    lower: Annotated[float, Meta(description="the smallest value (m or rad)")]
    upper: Annotated[float, Meta(description="the largest value (m or rad)")]

    #: The names of this kind, as the accepted forms of an error message.
    forms: ClassVar[str] = ""

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        """This kind's fields for a name split at its dots, or None when the name is not of this kind.

        Raises:
            InvalidInput: the name is of this kind, but the robot does not have it (no such joint, a URDF's DH field).
        """
        raise NotImplementedError

    def apply(self, draft: Draft, value: float) -> None:
        """Record ``value`` (m or rad) in the candidate's draft."""
        raise NotImplementedError

    def value(self, u: float) -> float:
        """The value at the normalised coordinate u in [0, 1]."""
        return self.lower + u * (self.upper - self.lower)


def _joints(robot: RobotSource) -> tuple[str, ...]:
    if robot.table is not None:
        return robot.table.joint_names
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot.urdf or "")
    return tuple(j.get("name", "") for j in root.findall("joint") if j.get("type") in ("revolute", "prismatic", "continuous"))


def _joint(name: str, robot: RobotSource) -> str:
    joints = _joints(robot)
    if name not in joints:
        raise InvalidInput("no such joint", expected="one of " + ", ".join(joints))
    return name


class DHField(Parameter, tag="dh_field", frozen=True):
    """A DH field of one joint (d, a in m; alpha, theta in rad): the value itself."""

    joint: str
    field: Literal["d", "a", "alpha", "theta"]
    forms: ClassVar[str] = "JOINT.d|a|alpha|theta"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        if len(parts) != 2 or parts[1] not in ("d", "a", "alpha", "theta"):
            return None
        joint = _joint(parts[0], robot)
        if robot.table is None:
            raise InvalidInput(
                "only the limits of a URDF robot's joints can vary",
                expected="JOINT.lower or JOINT.upper (or a [robot] dh for the DH fields)",
            )
        return {"joint": joint, "field": parts[1]}

    def apply(self, draft: Draft, value: float) -> None:
        draft.joints.setdefault(self.joint, {})[self.field] = value


class JointLimit(Parameter, tag="limit", frozen=True):
    """A joint's lower or upper limit (rad or m), of a DH table or a URDF."""

    joint: str
    bound: Literal["lower", "upper"]
    forms: ClassVar[str] = "JOINT.lower|upper"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        if len(parts) != 2 or parts[1] not in ("lower", "upper"):
            return None
        return {"joint": _joint(parts[0], robot), "bound": parts[1]}

    def apply(self, draft: Draft, value: float) -> None:
        if draft.table is not None:
            draft.joints.setdefault(self.joint, {})[self.bound] = value
            return
        from ...model.urdf_edit import set_joint_limits

        set_joint_limits(draft.urdf(), self.joint, **{self.bound: value})


def _pose(parts: list[str], which: str) -> Fields | None:
    if len(parts) == 3 and parts[0] == which and parts[1] in _AXES and parts[2] in _AXES[parts[1]]:
        return {"part": parts[1], "axis": _AXES[parts[1]].index(parts[2])}
    return None


class BasePose(Parameter, tag="base", frozen=True):
    """A component of the base's placement: ``xyz`` (m) or ``rpy`` (rad), world -> frame 0."""

    part: Literal["xyz", "rpy"]
    axis: _XYZ
    forms: ClassVar[str] = "base.xyz.x|y|z, base.rpy.r|p|y"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        return _pose(parts, "base")

    def apply(self, draft: Draft, value: float) -> None:
        draft.move_base(self.part, self.axis, value)


class ToolPose(Parameter, tag="tool", frozen=True):
    """A component of the tool frame's placement (frame N -> tool): ``xyz`` (m) or ``rpy`` (rad); a DH robot only."""

    part: Literal["xyz", "rpy"]
    axis: _XYZ
    forms: ClassVar[str] = "tool.xyz.x|y|z, tool.rpy.r|p|y"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        fields = _pose(parts, "tool")
        if fields is not None and robot.table is None:
            raise InvalidInput("a URDF robot's tool cannot vary", expected="a [robot] dh")
        return fields

    def apply(self, draft: Draft, value: float) -> None:
        draft.move_tool(self.part, self.axis, value)


class ClearanceMargin(Parameter, tag="clearance", frozen=True):
    """c_cl of (4.21) (m): the clearance margin of every task's cone."""

    forms: ClassVar[str] = "cavity.clearance_margin"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        return {} if parts == ["cavity", "clearance_margin"] else None

    def apply(self, draft: Draft, value: float) -> None:
        draft.cone["clearance_margin"] = value


class CavityOffset(Parameter, tag="offset", frozen=True):
    """An offset (m) of every task's cone origin o_s from where its task file puts it, along a world axis."""

    axis: _XYZ
    forms: ClassVar[str] = "cavity.origin.x|y|z"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        ok = len(parts) == 3 and parts[:2] == ["cavity", "origin"] and parts[2] in "xyz" and len(parts[2]) == 1
        return {"axis": "xyz".index(parts[2])} if ok else None

    def apply(self, draft: Draft, value: float) -> None:
        draft.origin[self.axis] = value


class CavityTilt(Parameter, tag="tilt", frozen=True):
    """A turn (rad) of every task's cone about its own x_s (axis 0) or y_s (axis 1): R_s Rx(a) Ry(b)."""

    axis: Annotated[int, Meta(ge=0, le=1, description="0: about x_s, 1: about y_s")]
    forms: ClassVar[str] = "cavity.tilt.x|y"

    @classmethod
    def match(cls, parts: list[str], robot: RobotSource) -> Fields | None:
        ok = len(parts) == 3 and parts[:2] == ["cavity", "tilt"] and parts[2] in "xy" and len(parts[2]) == 1
        return {"axis": "xy".index(parts[2])} if ok else None

    def apply(self, draft: Draft, value: float) -> None:
        draft.tilt[self.axis] = value


#: Every kind, in the order a name is tried.
KINDS: tuple[type[Parameter], ...] = (DHField, JointLimit, BasePose, ToolPose, ClearanceMargin, CavityOffset, CavityTilt)
AnyParameter = Union[DHField, JointLimit, BasePose, ToolPose, ClearanceMargin, CavityOffset, CavityTilt]  # noqa: UP007
#: The accepted names, for messages.
FORMS = ", ".join(kind.forms for kind in KINDS)


def parameter(name: str, lower: float, upper: float, robot: RobotSource, field: str = "parameter.name") -> AnyParameter:
    """The parameter called ``name`` (of the kind its form gives), in [lower, upper].

    Raises:
        InvalidInput: no kind has this name's form (the message lists the forms), or the robot has no such
            joint, or the kind cannot vary on this robot (a URDF robot's DH fields and tool); it names ``field``.
    """
    parts = name.split(".")
    for kind in KINDS:
        try:
            fields = kind.match(parts, robot)
        except InvalidInput as exc:
            raise InvalidInput(exc.message, field=field, value=name, expected=exc.expected) from None
        if fields is not None:
            made: AnyParameter = kind(name=name, lower=lower, upper=upper, **fields)  # type: ignore[assignment]
            return made
    raise InvalidInput("unknown parameter", field=field, value=name, expected=FORMS)


def from_builtins(raw: Any, where: str = "parameter") -> AnyParameter:
    """A parameter from its msgspec form (``{"kind": "dh_field", "name": ..., ...}``, as ``msgspec.to_builtins`` gives).

    Raises:
        InvalidInput: an unknown ``kind`` (the message lists the kinds), a missing or unknown key, a wrong type.
    """
    table: AnyParameter = parse(AnyParameter, raw, where=where)  # type: ignore[arg-type]
    return table
