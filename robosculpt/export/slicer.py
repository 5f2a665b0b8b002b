"""The plan for 3D Slicer: the burr's path as a Markups curve and the cut region's surfaces as models, in image
coordinates (LPS, mm), in one folder.

The folder holds:

* ``burr_path.mrk.json``: a Markups curve (schema ``markups-schema-v1.0.3``, ``"type": "Curve"``,
  ``"coordinateSystem": "LPS"``, ``"coordinateUnits": "mm"``), one control point every ``every``-th sample of the run
  and the last one (so the curve ends where the burr does), each at the burr's centre (the tool frame's origin,
  FK of q), its ``orientation`` the tool frame's axes in image coordinates (Slicer's order: columns x, y, z,
  row-major), its ``description`` the sample's time;
* one model per surface, ASCII PLY with ``comment SPACE=LPS`` (the header comment Slicer itself writes and reads
  to know a model's coordinate system; PLY rather than legacy VTK because an independent reader, trimesh,
  reads it back, and rather than STL because its vertices are shared and written as float64):
  ``cavity.ply`` (a mesh task's cavity, the region to mill), or ``removed.ply`` (the volume a cut file says the
  burr removed, ``--cut``), and ``critical_<name>.ply`` per critical structure;
* ``provenance.json``: the provenance, the image frame used, and the files written.

A run with no image frame (a cone task, or a mesh task whose frame is neither recorded nor given) is refused,
unless the caller asks for the robot's base frame (``frame=None``): then the coordinates are the base frame's,
in mm, under the same ``"LPS"`` label (Slicer's format knows only LPS and RAS), and every file says so.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from ..errors import InvalidInput
from .image_frame import MM, ImageFrame
from .run import ExportRun

__all__ = [
    "MAX_CURVE_POINTS",
    "MARKUPS_SCHEMA",
    "Surface",
    "default_every",
    "curve_indices",
    "markups_curve",
    "ply_text",
    "surfaces_of",
    "write_slicer",
    "check_cut",
]

#: The most control points the default ``every`` gives a curve (Slicer stays responsive with a few thousand).
MAX_CURVE_POINTS = 2000
#: The schema URL exactly as Slicer writes it in its own .mrk.json files (its reader takes the version from it).
MARKUPS_SCHEMA = (
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#"
)


def default_every(n: int) -> int:
    """The smallest k that keeps a curve of ``n`` samples to at most :data:`MAX_CURVE_POINTS` points (the last added)."""
    return max(1, math.ceil((n - 1) / (MAX_CURVE_POINTS - 1))) if n > 1 else 1


def curve_indices(n: int, every: int) -> np.ndarray:
    """The samples a curve keeps: 0, k, 2k, ... and the last one."""
    idx = np.arange(0, n, every, dtype=np.int64)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def markups_curve(
    points_mm: np.ndarray, orientations: np.ndarray, times: np.ndarray, name: str, description: str
) -> dict[str, Any]:
    """A Markups JSON document of one curve through ``points_mm`` (LPS, mm), its points' orientations (k, 3, 3) and
    times (s)."""
    controls = []
    for i, (p, R, t) in enumerate(zip(points_mm.tolist(), orientations, times.tolist(), strict=True)):
        controls.append(
            {
                "id": str(i + 1),
                "label": f"{name}-{i + 1}",
                "description": f"t = {t!r} s",
                "associatedNodeID": "",
                "position": p,
                "orientation": np.asarray(R, dtype=float).ravel().tolist(),
                "selected": True,
                "locked": True,
                "visibility": True,
                "positionStatus": "defined",
            }
        )
    return {
        "@schema": MARKUPS_SCHEMA,
        "markups": [
            {
                "type": "Curve",
                "name": name,
                "description": description,
                "coordinateSystem": "LPS",
                "coordinateUnits": "mm",
                "locked": True,
                "fixedNumberOfControlPoints": False,
                "labelFormat": "%N-%d",
                "lastUsedControlPointNumber": len(controls),
                "controlPoints": controls,
                "measurements": [],
            }
        ],
    }


def ply_text(vertices: np.ndarray, faces: np.ndarray, comments: tuple[str, ...]) -> str:
    """An ASCII PLY of a triangle mesh, float64 vertices (``repr``: exact), with ``comment SPACE=LPS`` first."""
    lines = ["ply", "format ascii 1.0", "comment SPACE=LPS", *(f"comment {c}" for c in comments)]
    lines += [f"element vertex {len(vertices)}", "property double x", "property double y", "property double z"]
    lines += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(map(repr, v)) for v in np.asarray(vertices, dtype=np.float64).tolist()]
    lines += ["3 " + " ".join(map(str, f)) for f in np.asarray(faces, dtype=np.int64).tolist()]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Surface:
    """A surface to show in Slicer: its file stem, what it is, and its mesh in the base frame (m)."""

    stem: str
    what: str
    vertices: np.ndarray
    faces: np.ndarray


def _mesh(data: Mapping[str, Any], vkey: str, fkey: str, source: str) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(data[vkey], dtype=np.float64)
    f = np.asarray(data[fkey], dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= len(v))):
        raise InvalidInput("not a triangle mesh", field=f"{source}: {vkey}, {fkey}", expected="(v, 3) vertices, (f, 3) indices")
    if not np.all(np.isfinite(v)):
        raise InvalidInput("the mesh holds a non-finite vertex", field=f"{source}: {vkey}", expected="finite numbers")
    return v, f


def surfaces_of(
    data: Mapping[str, Any], source: str, cut: Mapping[str, Any] | None = None, cut_source: str = ""
) -> list[Surface]:
    """The surfaces of a run: the removed volume of ``cut`` when given, else a mesh task's cavity; then each critical
    structure (split by ``critical_face_owner``, its vertices renumbered)."""
    out = []
    if cut is not None:
        v, f = _mesh(cut, schema.REMOVED_VERTICES, schema.REMOVED_FACES, cut_source)
        out.append(Surface("removed", f"the volume the burr removes ({Path(cut_source).name})", v, f))
    elif schema.CAVITY_VERTICES in data:
        v, f = _mesh(data, schema.CAVITY_VERTICES, schema.CAVITY_FACES, source)
        out.append(Surface("cavity", "the cavity to mill", v, f))
    if schema.CRITICAL_VERTICES in data and schema.CRITICAL_FACE_OWNER in data:
        v, f = _mesh(data, schema.CRITICAL_VERTICES, schema.CRITICAL_FACES, source)
        owner = np.asarray(data[schema.CRITICAL_FACE_OWNER], dtype=np.int64)
        names = [str(n) for n in np.atleast_1d(data.get(schema.CRITICAL_NAMES, np.array([], dtype=str)))]
        for i in np.unique(owner).tolist():
            name = names[i] if i < len(names) else f"structure {i}"
            used, inverse = np.unique(f[owner == i], return_inverse=True)
            stem = "critical_" + (re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_") or str(i))
            out.append(Surface(stem, f"critical structure: {name}", v[used], inverse.reshape(-1, 3)))
    return out


def write_slicer(
    run: ExportRun,
    folder: str | os.PathLike[str],
    prov: dict[str, Any],
    frame: ImageFrame | None,
    every: int | None = None,
    cut: tuple[Mapping[str, Any], str] | None = None,
) -> list[Path]:
    """Write the Slicer folder (module docstring) as the new folder ``folder``; ``frame=None``: the base frame.

    Raises:
        InvalidInput: ``every`` is not a positive integer.
    """
    n = len(run.t)
    if every is None:
        every = default_every(n)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise InvalidInput("not a positive whole number", field="every", value=every, expected="1, 2, ...")
    idx = curve_indices(n, every)
    poses = run.tool_poses[idx]
    if frame is None:
        space = "the robot's base frame (mm), not image coordinates: the run records no image frame"
        points, turns = poses[:, :3, 3] / MM, poses[:, :3, :3]
        to_mm = lambda p: np.asarray(p) / MM  # noqa: E731
    else:
        space = f"image coordinates (LPS, mm); image frame from {frame.source}"
        points, turns = frame.to_image(poses[:, :3, 3]), np.einsum("ji,njk->nik", frame.rotation, poses[:, :3, :3])
        to_mm = frame.to_image
    target = Path(folder)
    target.mkdir()
    robot = prov["robot"]
    description = (
        f"robosculpt: the burr's path of {Path(run.source).name} (sha256 {prov['run']['sha256'][:12]}), one point every "
        f"{every} samples of {n}, robot {robot['source']} (sha256 {robot['sha256'][:12]}); {space}"
    )
    written = [target / "burr_path.mrk.json"]
    doc = markups_curve(points, turns, run.t[idx], "burr path", description)
    written[0].write_text(json.dumps(doc, indent=1), encoding="utf-8")
    surfaces = surfaces_of(run.data, run.source, *(cut if cut is not None else (None, "")))
    for s in surfaces:
        path = target / f"{s.stem}.ply"
        path.write_text(
            ply_text(to_mm(s.vertices), s.faces, (f"robosculpt: {s.what}", f"coordinates: {space}")), encoding="utf-8"
        )
        written.append(path)
    record = dict(prov)
    record["slicer"] = {
        "coordinates": space,
        "image_frame": frame.record() if frame is not None else None,
        "every": every,
        "control_points": len(idx),
        "files": [p.name for p in written],
        "surfaces": {f"{s.stem}.ply": s.what for s in surfaces},
    }
    (target / "provenance.json").write_text(json.dumps(record, indent=1, sort_keys=True), encoding="utf-8")
    return [*written, target / "provenance.json"]


def check_cut(cut: Mapping[str, Any], run: ExportRun, cut_source: str) -> None:
    """A cut file for ``--cut``: a cut (its kind checked), simulated along this run (same robot, same times).

    Raises:
        InvalidInput: not a cut file, or one of another robot or another run (the differing field named).
    """
    kind = schema.validate(cut, cut_source)
    if kind is not schema.CUT:
        raise InvalidInput(
            f"not a cut file (a {kind.name} file)", field=f"{cut_source}: {schema.KIND}", value=kind.name, expected="cut"
        )
    mine, theirs = run.data.get(schema.ROBOT_SHA256), cut.get(schema.ROBOT_SHA256)
    if mine is not None and theirs is not None and str(mine) != str(theirs):
        raise InvalidInput(
            "the cut file was simulated with another robot than the run's",
            field=f"{cut_source}: {schema.ROBOT_SHA256}",
            value=str(theirs)[:12],
            expected=str(mine)[:12],
        )
    t = np.asarray(cut[schema.T], dtype=np.float64)
    if t.shape != run.t.shape or not np.array_equal(t, run.t):
        raise InvalidInput(
            "the cut file was not simulated along this run (its times differ)",
            field=f"{cut_source}: {schema.T}",
            value=len(t),
            expected=f"the run's {len(run.t)} times",
        )
    for key in (schema.REMOVED_VERTICES, schema.REMOVED_FACES):
        if key not in cut:
            raise InvalidInput("the cut file has no removed volume", field=f"{cut_source}: {key}", expected="present")
