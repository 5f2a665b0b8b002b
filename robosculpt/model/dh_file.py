"""The DH table's TOML file as typed tables (section 3.1, B.2): parsed here, built by :meth:`~.dh.DHTable.from_dict`.

The keys, their types, ranges and defaults are declared here once; ``docs/FORMATS.md`` shows them
(``scripts/gen_formats.py``). What joins several keys stays as code: a continuous joint has no limits,
lower < upper, names are unique and do not clash with the generated URDF's (:class:`~.dh.DHTable` checks).
"""

from __future__ import annotations

from typing import Annotated, Literal

from .._tables import Meta, Table, parse
from .._validate import MAX_JOINTS
from ..errors import InvalidInput, RobosculptError

__all__ = ["DHFile", "JointRow", "PlacementTable", "read_dh_file", "MAX_LENGTH"]

#: Largest |d| and |a| (m) of a row: a robot is metres, not kilometres (and longer links overflow the geometry).
MAX_LENGTH = 100.0

Length = Annotated[float, Meta(ge=-MAX_LENGTH, le=MAX_LENGTH)]
Triple = tuple[float, float, float]


class PlacementTable(Table, frozen=True):
    """``[base]`` or ``[tool]``: a fixed transform."""

    xyz: Annotated[Triple, Meta(description="translation (m)")] = (0.0, 0.0, 0.0)
    rpy: Annotated[Triple, Meta(description="roll, pitch, yaw (rad), URDF order")] = (0.0, 0.0, 0.0)


class JointRow(Table, frozen=True):
    """One ``[[joint]]`` row, base to tip (Table 3.1)."""

    type: Annotated[Literal["revolute", "prismatic"], Meta(description="q_i is theta_i (revolute) or d_i (prismatic)")]
    d: Annotated[Length, Meta(description="d_i (m), the prismatic joint's offset added to q")]
    a: Annotated[Length, Meta(description="a_i (m); Craig's a_{i-1} in the modified convention")]
    alpha: Annotated[float, Meta(description="alpha_i (rad); Craig's alpha_{i-1} in the modified convention")]
    name: Annotated[
        str | None,
        Meta(
            description="the URDF joint name, unique; not world, universe, base_link, base_fixed, tool, tool_fixed, "
            "linkN, frameN or frameN_fixed (the generated URDF's); jointN when left out"
        ),
    ] = None
    theta: Annotated[float, Meta(description="theta_i's offset (rad), added to q of a revolute joint")] = 0.0
    lower: Annotated[
        float | None,
        Meta(description="lower limit of q_i (rad or m), below upper; left out (and required otherwise) when continuous"),
    ] = None
    upper: Annotated[
        float | None, Meta(description="upper limit of q_i (rad or m); left out (and required otherwise) when continuous")
    ] = None
    flip: Annotated[bool, Meta(description="the joint moves about -z: q enters with the opposite sign")] = False
    continuous: Annotated[bool, Meta(description="a revolute joint without limits (URDF limits -/+1000 rad)")] = False


class DHFile(Table, frozen=True):
    """The DH table file: a robot's design."""

    joint: Annotated[
        list[JointRow], Meta(min_length=1, max_length=MAX_JOINTS, description="the rows, base to tip ([[joint]] tables)")
    ]
    name: Annotated[str, Meta(min_length=1, description="robot name written into the URDF")] = "robosculpt"
    convention: Annotated[
        Literal["standard", "modified"],
        Meta(
            description="standard: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (3.1); "
            "modified (Craig): T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)"
        ),
    ] = "standard"
    base: Annotated[PlacementTable, Meta(description="world -> frame 0 (a [base] table)")] = PlacementTable()
    tool: Annotated[PlacementTable, Meta(description="frame N -> the end effector tool (a [tool] table)")] = PlacementTable()


def read_dh_file(data: object) -> DHFile:
    """A parsed TOML document's keys as a :class:`DHFile` (types and ranges checked; rules joining keys are the builder's).

    Raises:
        InvalidInput: naming the key (``joint[2] ('joint3').d``), the value and what was expected.
    """
    if not isinstance(data, dict):
        raise InvalidInput("a DH table must be a TOML document", value=type(data).__name__)
    rows = data.get("joint")
    if rows is None or rows == []:
        raise InvalidInput("the table has no joints", field="joint", expected="at least one [[joint]]")
    if isinstance(rows, list) and len(rows) > MAX_JOINTS:
        raise InvalidInput("the table has too many joints", field="joint", value=len(rows), expected=f"1 to {MAX_JOINTS} joints")
    try:
        return parse(DHFile, data, where="")
    except InvalidInput as exc:
        raise _named(exc, rows) from None


def _named(exc: InvalidInput, rows: object) -> RobosculptError:
    """``exc`` with a row's name beside its index (``joint[0] ('j1').type``), as the builder's errors name rows."""
    field = exc.field or ""
    if field.startswith("joint[") and "]" in field and isinstance(rows, list):
        index = int(field[6 : field.index("]")])
        row = rows[index] if index < len(rows) else None
        name = row.get("name") if isinstance(row, dict) else None
        if isinstance(name, str) and name:
            field = f"joint[{index}] ({name!r}){field[field.index(']') + 1 :]}"
        elif isinstance(row, dict):
            field = f"joint[{index}] ('joint{index + 1}'){field[field.index(']') + 1 :]}"
    return exc.named(field or None)
