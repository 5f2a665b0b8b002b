"""Task files of segmented cavities: ``[cavity]`` with ``kind = "mesh"`` or ``"label"``, ``[[critical]]``, ``[tool]``.

::

    [cavity]
    kind = "mesh"                 # a closed mesh (STL, OBJ, PLY); "label": a NIfTI label map (label = 1)
    file = "cavity.stl"           # relative to the task file
    units = "mm"                  # or "m"
    access = [0.0, 0.0, 1.0]      # out of the cavity, in the file's frame (z_s)
    origin = [-0.15, 0.0, 0.15]   # where the file's origin sits in the base frame, m
    rotation = [["y", 1.2217], ["z", 1.5708]]
    clearance_margin = 0.005      # c_cl of (4.21), m
    [[critical]]
    file = "nerve.stl"            # same units and frame as the cavity
    margin = 0.0004               # m
    [tool]                        # robosculpt.task.mesh.tool.Tool
    [path]
    kind = "layers"               # or a section path of the thesis (side_to_side, ...) with cavity.section_depth
    pattern = "contour"           # or "raster"
    rate = 200.0
    [orientation]
    max_inclination = 0.5236      # rad, the bound of the axis search
    clearance_target = 0.0005     # m: the shaft's clearance beyond which the search does not lean the tool

With a top-level ``[registration]`` (fiducials, :mod:`robosculpt.task.registration`) the file is in image
coordinates (LPS; mm, or ``units = "m"``), the fiducials' fit places it instead of ``origin`` / ``rotation``
(refused together), and each ``[[critical]]`` margin becomes ``margin + k TRE_rms``
(:mod:`robosculpt.task.mesh.registered`).

A section path (``side_to_side``, ``up_and_down``, ``spiral``, ``raster``) on a mesh mills the section
at ``cavity.section_depth`` below the opening as the thesis does, on the cone fitted there
(:meth:`~robosculpt.task.mesh.cavity.MeshCavity.fitted_cone`), with the edge clearance measured to the
mesh's rim.

Each table is a :class:`~robosculpt._tables.Table` (types, signs, unknown keys); the rules joining
several values (a label only in a label map, the files' contents, the opening) are checked as the cavity
and the task are built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput
from ...model.rotations import rotation_from_spec
from ..arrays import AnyTaskSpec
from ..cone.spec import TaskSpec
from ..cone.tables import Rotation, orientation_from_table, path_from_table
from ..imaging.surface import CAVITY_SMOOTHING, MAX_SMOOTHING
from .axis_search import AxisSearch
from .cavity import MeshCavity
from .io import load_volume
from .layers import PATTERNS
from .registered import registered_fit, registered_margins
from .spec import MeshTaskSpec
from .tool import tool_from_table

__all__ = [
    "MeshCavityTable",
    "CriticalTable",
    "LayersPathTable",
    "AxisSearchTable",
    "mesh_cavity_from_tables",
    "mesh_task",
    "task_of_cavity",
]


#: The keys every mesh-like ``[cavity]`` shares (mesh, label, segmentation).
ClearanceMargin = Annotated[float, Meta(ge=0, description="c_cl of the clearance sphere (4.21) (m)")]
XAxis = Annotated[
    list[float] | None,
    Meta(
        description="x_s in the base frame, projected across the access: the tool's roll about its axis follows it "
        "(default: the file's (image's) frame's x turned onto the access)"
    ),
]
SectionDepth = Annotated[
    Annotated[float, Meta(gt=0)] | None,
    Meta(description="with a section path (`side_to_side`, ...): the section's depth below the opening (m)"),
]


class MeshCavityTable(Table, frozen=True):
    """``[cavity]`` of kind ``mesh`` or ``label``: a segmented volume placed at the patient."""

    kind: Annotated[
        Literal["mesh", "label"], Meta(description="`mesh` (closed STL, OBJ, PLY) or `label` (NIfTI `.nii` / `.nii.gz`)")
    ]
    file: Annotated[str, Meta(min_length=1, description="the volume to remove, relative to the task file")]
    origin: Annotated[
        list[float] | None,
        Meta(description="where the file's origin sits in the base frame (m); not with `[registration]`, which places it"),
    ] = None
    rotation: Annotated[
        Rotation | None, Meta(description="the file frame's orientation, as `[cone] rotation`; not with `[registration]`")
    ] = None
    access: Annotated[
        list[float] | None,
        Meta(
            description="out of the cavity, in the file's frame (z_s); the opening holds >= 10 % of the largest section "
            "(default: the normal of its flat cap, the one its file has)"
        ),
    ] = None
    label: Annotated[int | None, Meta(description="the label of the volume in a label map (default 1)")] = None
    units: Annotated[str, Meta(description='`"mm"` or `"m"`, of the file\'s coordinates (a label map\'s affine)')] = "mm"
    smoothing: Annotated[
        Annotated[float, Meta(ge=0, le=MAX_SMOOTHING)] | None,
        Meta(
            description="a label map's Gaussian blur before its surface is taken (sigma, voxels; default 0: the "
            f"voxels' staircase, whose opening the planner reads exactly; {CAVITY_SMOOTHING} as a segmentation's); "
            "a mesh has none"
        ),
    ] = None
    clearance_margin: ClearanceMargin = 0.005
    x_axis: XAxis = None
    section_depth: SectionDepth = None


class CriticalTable(Table, frozen=True):
    """``[[critical]]``: a structure the burr and the shaft keep away from, same units and frame as the cavity."""

    file: Annotated[str, Meta(min_length=1, description="its mesh or label map, relative to the task file")]
    label: Annotated[int | None, Meta(description="its label in a label map (default 1)")] = None
    margin: Annotated[float, Meta(ge=0, description="from the burr and the shaft (m)")] = 0.0004
    name: Annotated[str | None, Meta(description="for messages (default the file's stem)")] = None


class LayersPathTable(Table, frozen=True):
    """``[path] kind = "layers"``: the cavity milled layer by layer."""

    kind: Annotated[Literal["layers"], Meta(description="layer by layer from the opening plane down")]
    rate: Annotated[
        float, Meta(gt=0, description="samples per second of the timed path; the duration follows from the path and the feed")
    ]
    pattern: Annotated[str, Meta(description="`contour` (rings) or `raster` (lines and a finishing ring)")] = "contour"


class AxisSearchTable(Table, frozen=True):
    """``[orientation]`` of a layered mesh task: the bounds of the tool axis's search."""

    max_inclination: Annotated[
        float, Meta(ge=0, lt=math.pi / 2, description="the bound (rad) of the tool axis from the access direction, pi/6")
    ] = AxisSearch.max_inclination
    self_rotation: Annotated[str, Meta(description='`"minus_approach"` (4.8): the only self-rotation of a mesh task')] = (
        "minus_approach"
    )
    smoothing: Annotated[float, Meta(ge=0, description="the axis's smoothing along the path (s)")] = AxisSearch.smoothing
    clearance_target: Annotated[
        float, Meta(gt=0, description="the shaft's clearance (m) beyond which the search does not lean the tool")
    ] = AxisSearch.saturation


def _relative(base: Path | None, name: str) -> Path:
    p = Path(name)
    return p if p.is_absolute() or base is None else base / p


def mesh_cavity_from_tables(
    cavity: MeshCavityTable, critical: list[Any], base: Path | None, tables: Mapping[str, Any] | None = None
) -> MeshCavity:
    """``[cavity]`` (mesh or label, parsed) and ``[[critical]]``: the cavity placed at the patient, by ``origin`` and
    ``rotation`` or by the task file's ``[registration]`` (in ``tables``; the file then in image coordinates, LPS mm)."""
    registered = registered_fit(tables or {}, cavity.origin, cavity.rotation)
    if registered is None and (cavity.origin is None or cavity.rotation is None):
        raise InvalidInput(
            "where the file sits at the robot is not given",
            field="cavity.origin" if cavity.origin is None else "cavity.rotation",
            expected="[cavity] origin and rotation, or [registration] (fiducials)",
        )
    if cavity.kind == "mesh" and cavity.label is not None:
        raise InvalidInput("a mesh has no labels", field="cavity.label", value=cavity.label, expected='kind = "label"')
    path = _relative(base, cavity.file)
    if cavity.kind == "mesh" and cavity.smoothing is not None:
        raise InvalidInput("a mesh is read as it is", field="cavity.smoothing", value=cavity.smoothing, expected='kind = "label"')
    smoothing = 0.0 if cavity.smoothing is None else cavity.smoothing
    mesh = load_volume(path, "cavity.file", units=cavity.units, label=cavity.label, kind=cavity.kind, smoothing=smoothing)
    structures = []
    for i, raw_c in enumerate(critical):
        where = f"critical[{i}]"
        c = parse(CriticalTable, raw_c, where=where)
        cpath = _relative(base, c.file)
        cmesh = load_volume(cpath, f"{where}.file", units=cavity.units, label=c.label)
        structures.append((c.name if c.name is not None else cpath.stem, cmesh, c.margin))
    record = None
    if registered is not None:
        fiducials, fit = registered
        record, planned = registered_margins(fiducials, fit, structures, mesh)
        structures, origin, rotation = list(planned), fit.translation, fit.rotation
    else:
        origin, rotation = np.asarray(cavity.origin, dtype=float), rotation_from_spec(cavity.rotation, "cavity.rotation")
    placed = MeshCavity.place(
        mesh,
        origin=origin,
        rotation=rotation,
        access=cavity.access,
        clearance_margin=cavity.clearance_margin,
        x_axis=cavity.x_axis,
        critical=tuple(structures),
        source=str(path),
        registration=record,
    )
    return replace(placed, smoothed=smoothing > 0.0)  # a blurred label map: the rim's rule (rim.py)


def mesh_task(tables: Mapping[str, Any], *, name: str, base: Path | None) -> AnyTaskSpec:
    """The task of a ``[cavity]`` of kind ``mesh`` or ``label``: milled in layers (``[path] kind = "layers"``),
    or a section path of the thesis on the cone fitted at ``cavity.section_depth``."""
    table = parse(MeshCavityTable, tables["cavity"], where="cavity")
    cavity = mesh_cavity_from_tables(table, tables.get("critical") or [], base, tables)
    return task_of_cavity(tables, cavity, table.section_depth, name=name)


def task_of_cavity(tables: Mapping[str, Any], cavity: MeshCavity, section_depth: float | None, *, name: str) -> AnyTaskSpec:
    """The task milling a placed cavity (of any kind read as a mesh): in layers (``[path] kind = "layers"``),
    or a section path of the thesis on the cone fitted at ``section_depth``."""
    path = tables["path"]
    ik, patient = dict(tables.get("ik") or {}), dict(tables.get("patient") or {})
    if path.get("kind", "side_to_side") == "layers":
        return layered_spec(tables, cavity, name)
    if section_depth is None:
        raise InvalidInput("a section path on a mesh needs the section's depth", field="cavity.section_depth")
    cone = cavity.fitted_cone(section_depth)
    section, rate = path_from_table(path, cone.section_radius)
    law = orientation_from_table(tables.get("orientation") or {})
    return TaskSpec(cone, section, law, rate, name=name, ik=ik, patient=patient, mesh=cavity)


def layered_spec(tables: Mapping[str, Any], cavity: MeshCavity, name: str) -> MeshTaskSpec:
    """A ``kind = "layers"`` task: ``[tool]``, ``[path]`` and ``[orientation]`` of the module docstring."""
    path = parse(LayersPathTable, tables["path"], where="path")
    if path.pattern not in PATTERNS:
        raise InvalidInput("unknown pattern", field="path.pattern", value=path.pattern, expected=" | ".join(PATTERNS))
    ori = parse(AxisSearchTable, tables.get("orientation") or {}, where="orientation")
    if ori.self_rotation != "minus_approach":
        raise InvalidInput(
            "a mesh task's self-rotation follows (4.8)",
            field="orientation.self_rotation",
            value=ori.self_rotation,
            expected="'minus_approach' (free self-rotation: the constrained IK's axis rows)",
        )
    search = AxisSearch(max_inclination=ori.max_inclination, smoothing=ori.smoothing, saturation=ori.clearance_target)
    tool = tool_from_table(tables.get("tool") or {})
    ik, patient = dict(tables.get("ik") or {}), dict(tables.get("patient") or {})
    return MeshTaskSpec(cavity, tool, path.pattern, path.rate, search, name=name, ik=ik, patient=patient)
