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
    [tool]                        # robosculpt.task.tool.Tool
    [path]
    kind = "layers"               # or a section path of the thesis (side_to_side, ...) with cavity.section_depth
    pattern = "contour"           # or "raster"
    rate = 200.0
    [orientation]
    max_inclination = 0.5236      # rad, the bound of the axis search
    clearance_target = 0.0005     # m: the shaft's clearance beyond which the search does not lean the tool

A section path (``side_to_side``, ``up_and_down``, ``spiral``, ``raster``) on a mesh mills the section
at ``cavity.section_depth`` below the opening as the thesis does, on the cone fitted there
(:meth:`~robosculpt.task.cavity_mesh.MeshCavity.fitted_cone`), with the edge clearance measured to the
mesh's rim.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .._validate import check_keys, finite_number
from ..errors import InvalidInput
from ..model.rotations import rotation_from_spec
from .axis_search import AxisSearch
from .cavity_io import load_volume
from .cavity_mesh import MeshCavity
from .layers import PATTERNS
from .mesh_task import MeshTaskSpec
from .tool import tool_from_table

__all__ = ["CAVITY_KINDS", "mesh_cavity_from_tables", "layered_spec_from_dict", "MESH_CAVITY_KEYS"]

CAVITY_KINDS = ("cone", "mesh", "label")
MESH_CAVITY_KEYS = {"kind", "file", "label", "units", "access", "origin", "rotation", "clearance_margin", "section_depth"}
_CRITICAL_KEYS = {"file", "label", "margin", "name"}
_LAYER_PATH_KEYS = {"kind", "pattern", "rate"}
_SEARCH_KEYS = {"max_inclination", "self_rotation", "smoothing", "clearance_target"}


def _relative(base: Path | None, name: Any, field: str) -> Path:
    if not isinstance(name, str) or not name:
        raise InvalidInput("must be a file name", field=field, value=name, expected="a path relative to the task file")
    p = Path(name)
    return p if p.is_absolute() or base is None else base / p


def mesh_cavity_from_tables(cavity: dict[str, Any], critical: Any, base: Path | None) -> MeshCavity:
    """``[cavity]`` (mesh or label) and ``[[critical]]``: the cavity placed at the patient."""
    check_keys(cavity, MESH_CAVITY_KEYS, "cavity")
    kind = cavity["kind"]
    for key in ("file", "access", "origin", "rotation"):
        if key not in cavity:
            raise InvalidInput("missing key", field=f"cavity.{key}")
    units = cavity.get("units", "mm")
    label = cavity.get("label")
    if kind == "mesh" and label is not None:
        raise InvalidInput("a mesh has no labels", field="cavity.label", value=label, expected='kind = "label"')
    path = _relative(base, cavity["file"], "cavity.file")
    mesh = load_volume(path, "cavity.file", units=units, label=label, kind=kind)
    if not isinstance(critical, list):
        raise InvalidInput("must be an array of tables ([[critical]])", field="critical")
    structures = []
    for i, c in enumerate(critical):
        where = f"critical[{i}]"
        if not isinstance(c, dict):
            raise InvalidInput("must be a table", field=where)
        check_keys(c, _CRITICAL_KEYS, where)
        if "file" not in c:
            raise InvalidInput("missing key", field=f"{where}.file")
        cpath = _relative(base, c["file"], f"{where}.file")
        clabel = c.get("label")
        cmesh = load_volume(cpath, f"{where}.file", units=units, label=clabel)
        margin = finite_number(c.get("margin", 0.0004), f"{where}.margin", nonneg=True)
        structures.append((str(c.get("name", cpath.stem)), cmesh, margin))
    return MeshCavity.place(
        mesh,
        origin=cavity["origin"],
        rotation=rotation_from_spec(cavity["rotation"], "cavity.rotation"),
        access=cavity["access"],
        clearance_margin=finite_number(cavity.get("clearance_margin", 0.005), "cavity.clearance_margin", nonneg=True),
        critical=tuple(structures),
        source=str(path),
    )


def layered_spec_from_dict(doc: dict[str, Any], cavity: MeshCavity, name: str) -> MeshTaskSpec:
    """A ``kind = "layers"`` task: ``[tool]``, ``[path]`` and ``[orientation]`` of the module docstring."""
    path = doc.get("path", {})
    check_keys(path, _LAYER_PATH_KEYS, "path")
    pattern = path.get("pattern", "contour")
    if pattern not in PATTERNS:
        raise InvalidInput("unknown pattern", field="path.pattern", value=pattern, expected=" | ".join(PATTERNS))
    if "rate" not in path:
        raise InvalidInput("missing key", field="path.rate")
    rate = finite_number(path["rate"], "path.rate", positive=True)
    ori = doc.get("orientation", {})
    if not isinstance(ori, dict):
        raise InvalidInput("must be a table", field="[orientation]")
    check_keys(ori, _SEARCH_KEYS, "orientation")
    if ori.get("self_rotation", "minus_approach") != "minus_approach":
        raise InvalidInput(
            "a mesh task's self-rotation follows (4.8)",
            field="orientation.self_rotation",
            value=ori["self_rotation"],
            expected="'minus_approach' (free self-rotation: the constrained IK's axis rows)",
        )
    max_inc = finite_number(ori.get("max_inclination", math.pi / 6), "orientation.max_inclination", nonneg=True)
    if max_inc >= math.pi / 2:
        raise InvalidInput(
            "the axis must point into the cavity", field="orientation.max_inclination", value=max_inc, expected="< pi/2"
        )
    search = AxisSearch(
        max_inclination=max_inc,
        smoothing=finite_number(ori.get("smoothing", 0.5), "orientation.smoothing", nonneg=True),
        saturation=finite_number(ori.get("clearance_target", 0.0005), "orientation.clearance_target", positive=True),
    )
    tool = tool_from_table(doc.get("tool", {}))
    return MeshTaskSpec(
        cavity, tool, pattern, rate, search, name=name, ik=dict(doc.get("ik", {})), patient=dict(doc.get("patient", {}))
    )
