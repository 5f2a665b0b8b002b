"""Task files of image segments: ``[cavity] kind = "segmentation"`` and ``[[critical]] segment = ...`` (issue 24).

::

    [cavity]
    kind = "segmentation"
    file = "patient.seg.nrrd"     # a .seg.nrrd segmentation, or a .nrrd / .nii / .nii.gz label map
    segment = "mastoid"           # a segment's name, or its label value (an integer)
    access = [0.0, 0.0, 1.0]      # out of the cavity, in image coordinates (LPS); required, as for kind = "mesh"
    origin = [-0.13, 0.0, 0.16]   # where the image's origin (LPS, m) sits in the robot's base frame
    rotation = [["y", 1.2217], ["z", 1.5708]]
    [[critical]]
    segment = "facial_nerve"      # of the cavity's file, or give file = "other.seg.nrrd"
    margin = 0.0004

Each segment's voxels (:mod:`robosculpt.task.imaging`) become a closed surface in the image's LPS frame, in
metres (:func:`~robosculpt.task.imaging.surface.segment_surface`), and the task is then that of a ``mesh``
cavity in that frame (opening, layers, axis search, critical margins). The images' SHA-256 and the segments'
names are recorded in the task's arrays (``segment_*``). Where the image sits at the robot is
:func:`image_placement`'s one decision: ``origin`` and ``rotation``, or the fiducials' fit of a top-level
``[registration]`` (refused together), which also inflates each critical margin to ``margin + k TRE_rms``
(:mod:`robosculpt.task.mesh.registered`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput
from ...model.rotations import rotation_from_spec
from ..arrays import AnyTaskSpec
from ..cone.tables import Rotation
from ..imaging import Segment, load_segment, segment_surface
from ..imaging.surface import CAVITY_SMOOTHING, MAX_SMOOTHING
from .cavity import MeshCavity
from .io import MAX_VOLUME_SIZE
from .registered import registered_fit, registered_margins
from .tables import ClearanceMargin, SectionDepth, XAxis, task_of_cavity

__all__ = ["SegmentationCavityTable", "SegmentCriticalTable", "image_placement", "segmentation_task"]

#: A segment: its name, or its label value.
SegmentRef = str | int


class SegmentationCavityTable(Table, frozen=True):
    """``[cavity]`` of kind ``segmentation``: a segment of an image, placed at the patient."""

    kind: Annotated[Literal["segmentation"], Meta(description="a segment of an image (3D Slicer `.seg.nrrd`, NRRD, NIfTI)")]
    file: Annotated[str, Meta(min_length=1, description="the image, relative to the task file")]
    segment: Annotated[SegmentRef, Meta(description="the segment to remove: its name, or its label value")]
    access: Annotated[
        list[float] | None,
        Meta(description="out of the cavity, in image coordinates (LPS) (default: the normal of the segment's flat cap)"),
    ] = None
    origin: Annotated[
        list[float] | None, Meta(description="where the image's origin (LPS 0, 0, 0) sits in the base frame (m)")
    ] = None
    rotation: Annotated[Rotation | None, Meta(description="the image frame's (LPS) orientation, as `[cone] rotation`")] = None
    smoothing: Annotated[
        float,
        Meta(
            ge=0, le=MAX_SMOOTHING, description="the segment's Gaussian blur before its surface is taken (sigma, voxels; 0: none)"
        ),
    ] = CAVITY_SMOOTHING
    clearance_margin: ClearanceMargin = 0.005
    x_axis: XAxis = None
    section_depth: SectionDepth = None


class SegmentCriticalTable(Table, frozen=True):
    """``[[critical]]`` of a segmentation task: a segment the burr and the shaft keep away from."""

    segment: Annotated[SegmentRef, Meta(description="the structure's segment: its name, or its label value")]
    file: Annotated[
        Annotated[str, Meta(min_length=1)] | None, Meta(description="its image (default the cavity's), relative to the task file")
    ] = None
    margin: Annotated[float, Meta(ge=0, description="from the burr and the shaft (m)")] = 0.0004
    name: Annotated[str | None, Meta(description="for messages (default the segment's name)")] = None


def _relative(base: Path | None, name: str) -> Path:
    p = Path(name)
    return p if p.is_absolute() or base is None else base / p


def image_placement(cavity: SegmentationCavityTable, tables: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Where the image frame (LPS, m) sits at the robot: (origin (3,) m, rotation (3, 3)) of the base frame.

    ``[cavity] origin`` and ``rotation``, or the rigid fit of the fiducials of ``[registration]`` in ``tables``.

    Raises:
        InvalidInput: origin or rotation missing, given with ``[registration]``, or a bad ``[registration]``.
    """
    registered = registered_fit(tables, cavity.origin, cavity.rotation)
    if registered is not None:
        return registered[1].translation.copy(), registered[1].rotation.copy()
    if cavity.origin is None or cavity.rotation is None:
        raise InvalidInput(
            "where the image sits at the robot is not given",
            field="cavity.origin" if cavity.origin is None else "cavity.rotation",
            expected="[cavity] origin and rotation: the image's origin (m) and orientation in the base frame",
        )
    return np.asarray(cavity.origin, dtype=float), rotation_from_spec(cavity.rotation, "cavity.rotation")


def _surface(segment: Segment, field: str, smoothing: float = 0.0) -> Any:
    mesh = segment_surface(segment, field, smoothing)
    size = float(np.max(mesh.extents))
    if size > MAX_VOLUME_SIZE:
        raise InvalidInput(
            f"segment {segment.name!r} is {size:.4g} m across",
            field=field,
            value=segment.source,
            expected=f"a volume at most {MAX_VOLUME_SIZE:g} m across (a cavity or a structure of the ear)",
        )
    return mesh


def segmentation_cavity(cavity: SegmentationCavityTable, tables: Mapping[str, Any], base: Path | None) -> MeshCavity:
    """``[cavity]`` (parsed) and ``[[critical]]`` of a segmentation task: the cavity placed at the patient."""
    path = _relative(base, cavity.file)
    seg = load_segment(path, cavity.segment, "cavity.file", "cavity.segment")
    mesh = _surface(seg, "cavity.segment", cavity.smoothing)
    used = [("cavity", seg.name, seg.source, seg.sha256)]
    structures = []
    for i, raw in enumerate(tables.get("critical") or []):
        where = f"critical[{i}]"
        c = parse(SegmentCriticalTable, raw, where=where)
        cpath = path if c.file is None else _relative(base, c.file)
        cseg = load_segment(cpath, c.segment, f"{where}.file" if c.file is not None else "cavity.file", f"{where}.segment")
        structures.append((c.name if c.name is not None else cseg.name, _surface(cseg, f"{where}.segment"), c.margin))
        used.append((where, cseg.name, cseg.source, cseg.sha256))
    origin, rotation = image_placement(cavity, tables)
    record = None
    registered = registered_fit(tables, None, None)
    if registered is not None:
        record, planned = registered_margins(*registered, structures, mesh)
        structures = list(planned)
    placed = MeshCavity.place(
        mesh,
        origin=origin,
        rotation=rotation,
        access=cavity.access,
        clearance_margin=cavity.clearance_margin,
        x_axis=cavity.x_axis,
        critical=tuple(structures),
        source=f"{path} [{seg.name}]",
        registration=record,
    )
    return replace(placed, segments=tuple(used), smoothed=cavity.smoothing > 0.0)  # blurred: the rim's rule (rim.py)


def segmentation_task(tables: Mapping[str, Any], *, name: str, base: Path | None) -> AnyTaskSpec:
    """The task of a ``[cavity] kind = "segmentation"``: as a mesh cavity's, on the segment's surface."""
    table = parse(SegmentationCavityTable, tables["cavity"], where="cavity")
    cavity = segmentation_cavity(table, tables, base)
    return task_of_cavity(tables, cavity, table.section_depth, name=name)
