"""The cone's tables of a task file (section 4.2): ``[cone]``, ``[path]`` and ``[orientation]``, parsed then built.

::

    [cone]                    # or [cavity] kind = "cone" with the same keys
    origin = [-0.15, 0.0, 0.15]                                        # o_s, m
    rotation = [["y", 1.2217304763960306], ["z", 1.5707963267948966]]  # R_s = Ry(a) Rz(b); or a 3x3 matrix
    section_radius = 0.020
    opening_radius = 0.030
    section_depth = 0.020
    clearance_margin = 0.005
    height = 0.060
    [path]
    kind = "side_to_side"     # up_and_down | spiral | raster
    turns = 10                # side_to_side, up_and_down
    duration = 60.0           # s
    rate = 800.0              # Hz; samples = duration * rate + 1
    # spiral: radial_step (m), angular_step (rad); raster: layers, step (m)
    [orientation]
    approach = "geometric"    # or a number (rad)
    inclination = "tanh"      # or a number (rad)
    nominal_inclination = 0.5235987755982988
    self_rotation = "minus_approach"  # or a number (rad)

Each table is a :class:`~robosculpt._tables.Table` (types, signs, unknown keys); the rules joining
several values (r_b > r_s, a whole number of steps, a rotation) are checked as the cone, the path and
the task are built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, cast

import numpy as np

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput
from ...model.rotations import rotation_from_spec
from .cavity import Cone
from .orientation import OrientationLaw
from .paths import Path as SectionPath
from .paths import Raster, SideToSide, Spiral, UpAndDown
from .spec import TaskSpec, check_whole_steps

__all__ = [
    "ConeTable",
    "SideToSideTable",
    "UpAndDownTable",
    "SpiralTable",
    "RasterTable",
    "OrientationTable",
    "PATH_KINDS",
    "PATH_TABLES",
    "cone_from_table",
    "path_from_table",
    "orientation_from_table",
    "cone_task",
]

Positive = Annotated[float, Meta(gt=0)]
#: A rotation: ``[axis, angle]`` pairs multiplied left to right, or a 3x3 matrix (checked by ``rotation_from_spec``).
Rotation = list[list[str | float]]


class ConeTable(Table, frozen=True):
    """``[cone]`` (or ``[cavity] kind = "cone"``): the cavity of section 4.1.1; lengths m, at most 10 m."""

    origin: Annotated[list[float], Meta(description="o_s, the section frame's origin in the base frame, 3 numbers (m)")]
    rotation: Annotated[
        Rotation,
        Meta(
            description='R_s: `[axis, angle]` pairs multiplied left to right (`[["y", 1.2217], ["z", 1.5708]]`), or a 3x3 matrix'
        ),
    ]
    section_radius: Annotated[float, Meta(gt=0, description="r_s, radius of the milled section (m)")] = Cone.section_radius
    opening_radius: Annotated[float, Meta(gt=0, description="r_b, radius of the cavity opening, > r_s (m)")] = Cone.opening_radius
    section_depth: Annotated[float, Meta(gt=0, description="hbar_s, from the section up to the opening (m)")] = Cone.section_depth
    clearance_margin: Annotated[float, Meta(ge=0, description="c_cl of the clearance sphere (4.21) (m)")] = Cone.clearance_margin
    height: Annotated[float, Meta(gt=0, description="h_c, depth of the drawn cone below the opening, >= hbar_s (m)")] = (
        Cone.height
    )


class _SectionPathTable(Table, frozen=True):
    duration: Annotated[float, Meta(gt=0, description="T (s)")]
    rate: Annotated[
        float, Meta(gt=0, description="samples per second; duration x rate whole and >= 1, at most 2,000,000 samples (Hz)")
    ]


class SideToSideTable(_SectionPathTable, frozen=True):
    """``[path] kind = "side_to_side"``: (4.1)."""

    kind: Annotated[Literal["side_to_side"], Meta(description="(4.1)")] = "side_to_side"
    turns: Annotated[int | float, Meta(description="n_t, a positive even integer")] = 10


class UpAndDownTable(_SectionPathTable, frozen=True):
    """``[path] kind = "up_and_down"``: (4.1) turned by pi/2 (Task 2)."""

    kind: Annotated[Literal["up_and_down"], Meta(description="(4.1) turned by pi/2")] = "up_and_down"
    turns: Annotated[int | float, Meta(description="n_t, a positive even integer")] = 10


class SpiralTable(_SectionPathTable, frozen=True):
    """``[path] kind = "spiral"``: figure 4.5."""

    kind: Annotated[Literal["spiral"], Meta(description="figure 4.5")] = "spiral"
    radial_step: Annotated[float, Meta(description="spacing of the spiral's points in radius (m)")] = 4e-6
    angular_step: Annotated[float, Meta(description="spacing of the spiral's points in angle (rad)")] = 0.01


class RasterTable(_SectionPathTable, frozen=True):
    """``[path] kind = "raster"``: figure 4.3."""

    kind: Annotated[Literal["raster"], Meta(description="figure 4.3")] = "raster"
    layers: Annotated[int, Meta(description="number of lines")] = 5
    step: Annotated[float, Meta(description="point spacing along a line (m)")] = 0.001


#: The section paths of the thesis, by ``[path] kind``.
PATH_TABLES: dict[str, type[_SectionPathTable]] = {
    "side_to_side": SideToSideTable,
    "up_and_down": UpAndDownTable,
    "spiral": SpiralTable,
    "raster": RasterTable,
}
PATH_KINDS = tuple(PATH_TABLES)


class OrientationTable(Table, frozen=True):
    """``[orientation]``: the orientation law of section 4.1.3 (rad)."""

    approach: Annotated[str | float, Meta(description='theta: `"geometric"` (4.4)-(4.5) or a number')] = "geometric"
    inclination: Annotated[str | float, Meta(description='phi: `"tanh"` (4.7) or a number')] = "tanh"
    nominal_inclination: Annotated[float, Meta(description="phibar of (4.7), pi/6")] = math.pi / 6
    self_rotation: Annotated[str | float, Meta(description='alpha: `"minus_approach"` (4.8) or a number')] = "minus_approach"


def cone_from_table(raw: dict[str, Any], where: str = "cone") -> Cone:
    """``[cone]``: the cavity of section 4.1.1."""
    c = parse(ConeTable, raw, where=where)
    return Cone(
        origin=np.asarray(c.origin, dtype=float),
        rotation=rotation_from_spec(c.rotation, f"{where}.rotation"),
        section_radius=c.section_radius,
        opening_radius=c.opening_radius,
        section_depth=c.section_depth,
        clearance_margin=c.clearance_margin,
        height=c.height,
    )


def path_from_table(raw: dict[str, Any], section_radius: float) -> tuple[SectionPath, float]:
    """``[path]``: the section path of section 4.1.2 and the sampling rate (Hz)."""
    kind = raw.get("kind", "side_to_side")
    if not isinstance(kind, str) or kind not in PATH_TABLES:
        raise InvalidInput("unknown path kind", field="path.kind", value=kind, expected=" | ".join(PATH_KINDS))
    p = parse(PATH_TABLES[kind], raw, where="path")
    check_whole_steps(p.duration, p.rate)
    r = section_radius
    path: SectionPath
    if isinstance(p, (SideToSideTable, UpAndDownTable)):
        # an integral number is the int it means; any other is refused by the path (an even integer, (4.1))
        turns = int(p.turns) if float(p.turns).is_integer() else p.turns
        path = (SideToSide if isinstance(p, SideToSideTable) else UpAndDown)(r, cast(int, turns), p.duration)
    elif isinstance(p, SpiralTable):
        path = Spiral(r, p.duration, p.radial_step, p.angular_step)
    else:
        assert isinstance(p, RasterTable)
        path = Raster(r, p.layers, p.duration, p.step)
    return path, p.rate


def orientation_from_table(raw: dict[str, Any]) -> OrientationLaw:
    """``[orientation]``: the orientation law of section 4.1.3."""
    o = parse(OrientationTable, raw, where="orientation")
    return OrientationLaw(o.approach, o.inclination, o.nominal_inclination, o.self_rotation)


def cone_task(tables: Mapping[str, Any], *, name: str, base: Path | None = None) -> TaskSpec:
    """The task of a ``[cone]`` (``[cavity] kind = "cone"``): the thesis's, on a section of the cone.

    Args:
        tables: The task file's tables by name (``cavity`` with its ``kind``, ``path``, ``orientation``, ``ik``,
            ``patient``), their top level checked (:mod:`robosculpt.task.files`).
        name: The task's name.
        base: The task file's folder (a cone reads no file).
    """
    where = "cavity" if "cone" not in tables else "cone"
    cone = cone_from_table({k: v for k, v in tables["cavity"].items() if k != "kind"}, where)
    path, rate = path_from_table(tables["path"], cone.section_radius)
    law = orientation_from_table(tables.get("orientation") or {})
    ik, patient = dict(tables.get("ik") or {}), dict(tables.get("patient") or {})
    return TaskSpec(cone, path, law, rate, name=name, ik=ik, patient=patient)
