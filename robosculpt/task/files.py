"""The task file: one loader above every cavity kind, dispatching on ``[cavity] kind`` (parse, then build).

A task file is TOML with a cavity (``[cone]``, or ``[cavity]`` with a ``kind``), ``[path]``,
optionally ``[orientation]``, ``[ik]`` (read by :mod:`robosculpt.ik`) and ``[patient]`` (the patient
as obstacle, :mod:`robosculpt.task.patient`), ``[registration]`` (an image cavity placed by fiducials,
:mod:`robosculpt.task.registration`), and the tables a kind adds (a mesh's ``[[critical]]`` and
``[tool]``). The top level is the typed table :class:`TaskFile`; the cavity kind then builds its task
from its tables: :mod:`robosculpt.task.cone.tables` (the thesis's cone, chapter 4) or
:mod:`robosculpt.task.mesh.tables` (segmented cavities). A new kind is one folder and one line of
:data:`CAVITY_KINDS`.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Annotated, Any

import msgspec
import numpy as np

from .._resources import preset_path
from .._tables import Meta, Table, parse
from .._validate import MAX_TOML_BYTES, finite_vector, parse_toml, read_text
from ..errors import InvalidInput
from .arrays import AnyTaskSpec, Task
from .cone.tables import cone_task
from .head import HeadMesh, load_head_file
from .mesh.segments import segmentation_task
from .mesh.tables import mesh_task
from .patient import PatientModel
from .registration import registration_from_table

__all__ = ["TaskFile", "CavityKind", "CAVITY_KINDS", "HEAD_KINDS", "spec_from_dict", "load_spec", "load_task", "with_head"]

#: A table of the task file as read (its keys are checked by the table's owner).
_Raw = dict[str, Any]


class TaskFile(Table, frozen=True):
    """The top level of a task file: its tables, each checked by the kind or the subpackage that owns it."""

    name: Annotated[
        Annotated[str, Meta(min_length=1)] | None, Meta(description="task name (titles, messages); default the file's name")
    ] = None
    cone: Annotated[_Raw | None, Meta(description='the thesis\'s cone (section 4.1.1), as `[cavity] kind = "cone"`')] = None
    cavity: Annotated[
        _Raw | None, Meta(description="the cavity: its `kind` (`cone`, `mesh`, `label`, `segmentation`) and its keys")
    ] = None
    path: Annotated[_Raw | None, Meta(description="the path: a section path of the thesis, or a mesh's layers")] = None
    orientation: Annotated[_Raw | None, Meta(description="the orientation law, or a mesh's axis search")] = None
    critical: Annotated[list[_Raw] | None, Meta(description="mesh cavities: the structures to keep away from")] = None
    tool: Annotated[_Raw | None, Meta(description="mesh cavities: the burr and the shaft")] = None
    ik: Annotated[_Raw, Meta(description="the IK settings, read by `robosculpt.ik`")] = msgspec.field(default_factory=dict)
    patient: Annotated[_Raw, Meta(description="the patient as obstacle")] = msgspec.field(default_factory=dict)
    registration: Annotated[
        _Raw | None,
        Meta(description="image cavities: the fiducials placing the image at the robot (`robosculpt.task.registration`)"),
    ] = None


@dataclass(frozen=True)
class CavityKind:
    """A kind of ``[cavity]``: the function building its task from the file's tables, and the top-level
    tables it owns besides the common ones (others refuse them)."""

    build: Callable[..., AnyTaskSpec]
    tables: tuple[str, ...] = ()


#: The cavity kinds, by ``[cavity] kind``: each builds ``build(tables, name=, base=)`` from the file's tables.
CAVITY_KINDS: dict[str, CavityKind] = {
    "cone": CavityKind(cone_task),
    "mesh": CavityKind(mesh_task, ("critical", "tool")),
    "label": CavityKind(mesh_task, ("critical", "tool")),
    "segmentation": CavityKind(segmentation_task, ("critical", "tool")),
}
_KIND_TABLES = {t for kind in CAVITY_KINDS.values() for t in kind.tables}


def _required(value: _Raw | None, key: str) -> _Raw:
    if value is None:
        raise InvalidInput("missing table", field=f"[{key}]")
    return value


def spec_from_dict(doc: Mapping[str, Any], name: str = "task", base: pathlib.Path | None = None) -> AnyTaskSpec:
    """The task of a parsed task TOML document; every key is checked, files are relative to ``base``.

    Raises:
        InvalidInput: naming the field, the value and what was expected.
    """
    top = parse(TaskFile, dict(doc), where="")
    PatientModel.check_table(top.patient)
    if top.registration is not None:
        registration_from_table(top.registration)  # every command refuses a bad table before building anything
    if top.cavity is not None and top.cone is not None:
        raise InvalidInput("give the cavity once", field="[cavity]", expected="[cavity] or [cone], not both")
    cavity = top.cavity if top.cavity is not None else {"kind": "cone", **_required(top.cone, "cone")}
    kind_name = cavity.get("kind")
    kind = CAVITY_KINDS.get(kind_name) if isinstance(kind_name, str) else None
    if kind is None:
        raise InvalidInput("unknown cavity kind", field="cavity.kind", value=kind_name, expected=" | ".join(CAVITY_KINDS))
    if top.registration is not None and kind_name == "cone":
        raise InvalidInput(
            "[registration] places an image at the robot; the cone has none",
            field="[registration]",
            expected='[cavity] kind = "mesh", "label" or "segmentation"',
        )
    for key in sorted(_KIND_TABLES - set(kind.tables)):
        if getattr(top, key) is not None:
            owners = " or ".join(f'"{k}"' for k, v in CAVITY_KINDS.items() if key in v.tables)
            raise InvalidInput(f"[{key}] belongs to another cavity kind", field=f"[{key}]", expected=f"[cavity] kind = {owners}")
    tables = {f: getattr(top, f) for f in top.__struct_fields__ if getattr(top, f) is not None}
    tables["cavity"] = cavity
    tables["path"] = _required(top.path, "path")
    return with_head(kind.build(tables, name=top.name or name, base=base), top.patient, cavity, base)


def _mesh_head(patient: Mapping[str, Any], base: pathlib.Path | None) -> HeadMesh:
    name = pathlib.Path(patient["file"])
    return load_head_file(name if name.is_absolute() or base is None else base / name, patient["units"], "patient.file")


#: A head segmentation finer than this (mm) is meshed on blocks of voxels about this size: the head's distance field
#: has a 2 mm pitch, and a 0.25 mm CT's skin would exceed :data:`~robosculpt.task.head.MAX_HEAD_FACES` triangles.
HEAD_VOXEL_MM = 1.0


def _segment_head(patient: Mapping[str, Any], base: pathlib.Path | None) -> HeadMesh:
    """A segment of an image (LPS, m), smoothed as a cavity is, on blocks of voxels up to :data:`HEAD_VOXEL_MM`."""
    from .imaging import load_segment, segment_surface
    from .imaging.surface import CAVITY_SMOOTHING

    name = pathlib.Path(patient["file"])
    path = name if name.is_absolute() or base is None else base / name
    segment = load_segment(path, patient["segment"], "patient.file", "patient.segment")
    surface = segment_surface(segment, "patient.segment", CAVITY_SMOOTHING, coarsest=HEAD_VOXEL_MM)
    return HeadMesh.from_trimesh(surface, sha256=segment.sha256, source=f"{path} [{segment.name}]", field="patient.segment")


#: The head kinds read from a file, by ``[patient] kind``: each gives the closed head (m) in its file's frame,
#: which the cavity's ``origin`` and ``rotation`` place (a cone task: the file is in the opening frame).
HEAD_KINDS: dict[str, Callable[[Mapping[str, Any], pathlib.Path | None], HeadMesh]] = {
    "mesh": _mesh_head,
    "segmentation": _segment_head,
}


def with_head(spec: AnyTaskSpec, patient: Mapping[str, Any], cavity: Mapping[str, Any], base: pathlib.Path | None) -> AnyTaskSpec:
    """The task with its ``[patient]`` head read (:data:`HEAD_KINDS`) and kept in the opening frame (o_b, R_s), as
    ``patient["mesh"]`` (:mod:`robosculpt.task.head`); the task itself when its head is the ellipsoid."""
    checked = PatientModel.check_table(dict(patient))
    read = HEAD_KINDS.get(checked["kind"])
    if read is None or checked["mesh"] is not None:
        return spec
    head = read(checked, base)
    rim: Any = getattr(spec, "cavity", None) or getattr(spec, "mesh", None)
    frame = getattr(rim, "image_frame", None)  # the cavity file's frame at the robot: typed, or by [registration]
    if rim is not None and frame is not None:
        world = head.placed(np.asarray(frame[:, 3], dtype=float), np.asarray(frame[:, :3], dtype=float))
        head = world.in_frame(rim.opening_centre, rim.rotation)
    elif rim is not None and "origin" in cavity and "rotation" in cavity:
        from ..model.rotations import rotation_from_spec

        origin = finite_vector(cavity["origin"], "cavity.origin", 3)
        world = head.placed(origin, rotation_from_spec(cavity["rotation"], "cavity.rotation"))
        head = world.in_frame(rim.opening_centre, rim.rotation)
    return replace(spec, patient={**spec.patient, "mesh": head})  # type: ignore[type-var]


def load_spec(file_or_preset: str | os.PathLike[str]) -> AnyTaskSpec:
    """Load a task TOML file or a preset name (``task1``, ``task2``, ``mastoid``)."""
    path = preset_path(file_or_preset)
    text = read_text(path, "task", MAX_TOML_BYTES, "task file")
    doc = parse_toml(text, str(path))
    return spec_from_dict(doc, name=path.stem, base=path.resolve().parent)


def load_task(file_or_preset: str | os.PathLike[str], **overrides: Any) -> Task:
    """Load and sample a task file or preset in one call."""
    spec: Any = load_spec(file_or_preset)
    if overrides:
        spec = replace(spec, **overrides)
    return spec.sample()
