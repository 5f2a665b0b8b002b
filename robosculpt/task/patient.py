"""The patient next to the arm: a head (an ellipsoid, or a mesh) at the cavity, and optionally the operating table.

A task file's ``[patient]`` table (all optional)::

    [patient]
    kind = "ellipsoid"               # or "mesh": file = "head.stl", units = "mm" (robosculpt.task.head)
    semi_axes = [0.08, 0.10, 0.12]   # head ellipsoid, m, along x_s, y_s, z_s
    margin = 0.005                   # safety margin (m): distances below it are violations
    table = false                    # add the operating table as a box
    table_size = [0.6, 0.5, 0.05]    # m
    table_gap = 0.0                  # m between the head's lowest point and the table top

The head is an ellipsoid with its axes along the section frame, placed so the
cavity opening o_b lies on its surface where the normal is z_s (the cone axis):
centre = o_b - c z_s with c the semi-axis along z_s. It is a placeholder of plausible
size (an adult head is about 0.16 x 0.20 x 0.24 m), not a segmented patient.

A mesh head (``kind = "mesh"``, or a :class:`~robosculpt.task.head.HeadMesh` given as ``mesh`` in the table
by code: a segmented skin) is kept in the opening frame (o_b, R_s) and placed with the cone; its pairs
are measured by its signed-distance field (:func:`robosculpt.task.head.head_field`, the error bound there).
A run file records it (``patient_head_*``), and a later command judges the run with that surface.

The table (``table = true``) is a box centred under the head, its top at the lower of
the head's lowest point (less ``table_gap``) and the robot's base plane z = 0 (where
robosculpt's ``base_link`` stands): the robot stands on the table or on a mount on it,
so the table never cuts through its base, and the head rests on a cushion when its
lowest point is above the base plane (Tasks 1 and 2: 13 mm). The robot's fixed base
geometry is not paired with the table (it is mounted there).

Note that the thesis's Task 2 starts in contact with this head: at t = 0 link 6's
housing is 0.23 mm inside it (the thesis has no patient model; the IK cannot avoid it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np

from .. import schema
from .._tables import Meta, Table, parse
from .._validate import finite_number, finite_vector
from ..errors import InvalidInput
from ..model.collision import DEFAULT_MARGIN, Obstacle
from ..model.rotations import check_rotation
from .head import HeadMesh

if TYPE_CHECKING:
    from .cone.cavity import Cone

__all__ = ["PatientModel", "PatientTable", "PATIENT_KEYS", "DEFAULT_MARGIN", "BASE_PLANE_Z"]

#: World height (m) of the robot's base plane: the table top is never above it.
BASE_PLANE_Z = 0.0
#: Largest semi-axis, table side, table gap and margin (m): a head is decimetres, a table a metre or two
#: (beyond, the ellipsoid's terms overflow: semi_axes = 1e308).
MAX_PATIENT_LENGTH = 10.0
_Length = Annotated[float, Meta(gt=0, le=MAX_PATIENT_LENGTH)]
_Gap = Annotated[float, Meta(ge=0, le=MAX_PATIENT_LENGTH)]


class PatientTable(Table, frozen=True):
    """A task file's ``[patient]`` (module docstring); lengths m, at most 10 m. The cavity's depth is checked
    when the head is placed (:meth:`PatientModel.for_cone`)."""

    kind: Annotated[
        Literal["ellipsoid", "mesh", "segmentation"],
        Meta(
            description="the head: `ellipsoid` (`semi_axes`), `mesh` (`file`, `units`) or `segmentation` (`file`, "
            "`segment`: an image's segment, in LPS, placed like a segmentation cavity)"
        ),
    ] = "ellipsoid"
    segment: Annotated[
        str | int | None, Meta(description="a segmentation head: its segment's name or label value (e.g. `skin`)")
    ] = None
    file: Annotated[
        Annotated[str, Meta(min_length=1)] | None,
        Meta(
            description="a mesh head: its closed STL, OBJ or PLY, relative to the task file, in the cavity file's frame "
            "(a cone task: the opening frame o_b, R_s)"
        ),
    ] = None
    units: Annotated[Literal["mm", "m"], Meta(description="a mesh head: its file's length unit")] = "mm"

    semi_axes: Annotated[
        tuple[_Length, _Length, _Length], Meta(description="the head ellipsoid's semi-axes along x_s, y_s, z_s (z > hbar_s)")
    ] = (0.08, 0.10, 0.12)
    margin: Annotated[_Gap, Meta(description="safety margin: distances below it are violations (exit 4)")] = DEFAULT_MARGIN
    table: Annotated[
        bool,
        Meta(
            description="add the operating table: a box under the head, its top at the lower of the head's lowest point "
            "less `table_gap` and the robot's base plane z = 0"
        ),
    ] = False
    table_size: Annotated[tuple[_Length, _Length, _Length], Meta(description="the table's size")] = (0.6, 0.5, 0.05)
    table_gap: Annotated[_Gap, Meta(description="between the head's lowest point and the table top")] = 0.0


#: Keys of a task file's ``[patient]`` table.
PATIENT_KEYS = set(PatientTable.__struct_fields__)


@dataclass(frozen=True)
class PatientModel:
    """Head ellipsoid or mesh (``surface``; then centre and rotation are its frame's, semi_axes its bounding box's
    half sides) and the optional table, placed at a task's cavity."""

    centre: np.ndarray
    rotation: np.ndarray
    semi_axes: np.ndarray
    margin: float = 0.005
    table_centre: np.ndarray | None = None
    table_size: np.ndarray | None = None
    head: HeadMesh | None = None  # a mesh head in its frame (centre, rotation: the opening frame); None: the ellipsoid

    @property
    def surface(self) -> HeadMesh | None:
        """The mesh head placed at the robot (world, m), or None for the ellipsoid."""
        return None if self.head is None else self.head.placed(self.centre, self.rotation)

    @staticmethod
    def check_table(patient: dict[str, Any] | None) -> dict[str, Any]:
        """A task's ``[patient]`` table checked, defaults filled in (the cavity's depth is checked by :meth:`for_cone`).

        Called when the task file is read, so that ``table = "no"`` or ``table_size = [0, 0, 0]`` is refused by
        every command, not only by those that place the patient.
        """
        raw = dict(patient or {})
        mesh = raw.pop("mesh", None)
        if mesh is not None and not isinstance(mesh, HeadMesh):
            raise InvalidInput("not a head mesh", field="patient.mesh", value=type(mesh).__name__, expected="a HeadMesh")
        t = parse(PatientTable, raw, where="patient")
        if t.kind == "ellipsoid" and (t.file is not None or mesh is not None):
            raise InvalidInput("an ellipsoid head has no file", field="patient.file", value=t.file, expected='kind = "mesh"')
        if t.kind == "mesh" and t.file is None and mesh is None:
            raise InvalidInput("a mesh head needs its file", field="patient.file", expected='file = "head.stl"')
        if t.kind == "segmentation" and mesh is None and (t.file is None or t.segment is None):
            field = "patient.file" if t.file is None else "patient.segment"
            raise InvalidInput(
                "a segmentation head needs its image and segment",
                field=field,
                expected='file = "head.seg.nrrd", segment = "skin"',
            )
        if t.kind != "segmentation" and t.segment is not None:
            raise InvalidInput(
                "only a segmentation head has a segment",
                field="patient.segment",
                value=t.segment,
                expected='kind = "segmentation"',
            )
        out: dict[str, Any] = {"semi_axes": np.array(t.semi_axes, dtype=float), "margin": t.margin, "table": t.table}
        out["table_size"] = np.array(t.table_size, dtype=float)
        out["table_gap"] = t.table_gap
        out.update(kind=t.kind, file=t.file, units=t.units, segment=t.segment, mesh=mesh)
        return out

    @classmethod
    def for_cone(cls, cone: Cone, patient: dict[str, Any] | None = None) -> PatientModel:
        """Place the head at ``cone`` from a task's ``[patient]`` table (defaults in the module docstring)."""
        checked = cls.check_table(patient)
        axes, margin = checked["semi_axes"], checked["margin"]
        if checked["kind"] in ("mesh", "segmentation"):
            return cls._mesh_at(cone, checked)
        if axes[2] <= cone.section_depth:
            raise InvalidInput(
                "the head must be deeper than the cavity section",
                field="patient.semi_axes",
                value=axes.tolist(),
                expected=f"c > section_depth = {cone.section_depth}",
            )
        centre = cone.opening_centre - axes[2] * cone.z_axis
        table_c = table_s = None
        if checked["table"]:
            table_s, gap = checked["table_size"], checked["table_gap"]
            # lowest point of the ellipsoid along world z; the table top never rises above the base plane
            M = cone.rotation @ np.diag(axes)
            low = centre[2] - float(np.linalg.norm(M[2]))
            top = min(low - gap, BASE_PLANE_Z)
            table_c = np.array([centre[0], centre[1], top - 0.5 * table_s[2]])
        return cls(centre, cone.rotation, axes, margin, table_c, table_s)

    @classmethod
    def _mesh_at(cls, cone: Cone, checked: dict[str, Any]) -> PatientModel:
        """A mesh head (kept in the opening frame) placed at ``cone``: its frame o_b, R_s, its bounding box's half sides."""
        local: HeadMesh | None = checked["mesh"]
        if local is None:
            raise InvalidInput(
                "the head mesh is read with its task file (robosculpt.task.load_spec)",
                field="patient.file",
                value=checked["file"],
            )
        world = local.placed(cone.opening_centre, cone.rotation)
        half = 0.5 * (local.vertices.max(axis=0) - local.vertices.min(axis=0))
        centre = np.array(cone.opening_centre, dtype=float)
        table_c = table_s = None
        if checked["table"]:
            table_s = checked["table_size"]
            top = min(float(world.vertices[:, 2].min()) - checked["table_gap"], BASE_PLANE_Z)
            middle = 0.5 * (world.vertices.max(axis=0) + world.vertices.min(axis=0))
            table_c = np.array([middle[0], middle[1], top - 0.5 * table_s[2]])
        return cls(centre, cone.rotation, half, checked["margin"], table_c, table_s, local)

    def obstacles(self) -> list[Obstacle]:
        """The head (group ``arm_head``) and the table (``arm_table``) as obstacles of a collision scene."""
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = self.rotation, self.centre
        if self.head is not None:
            from .head import head_field

            field = head_field(self.head).placed(self.rotation, self.centre)  # built once in the head's frame
            out = [Obstacle("head", "arm_head", np.eye(4), "field", np.zeros(3), field)]
        else:
            out = [Obstacle("head", "arm_head", pose, "ellipsoid", np.asarray(self.semi_axes, dtype=float))]
        if self.table_centre is not None and self.table_size is not None:
            box = np.eye(4)
            box[:3, 3] = self.table_centre
            out.append(Obstacle("table", "arm_table", box, "box", np.asarray(self.table_size, dtype=float)))
        return out

    def arrays(self) -> dict[str, np.ndarray]:
        """The patient model a run was checked against, as result-file arrays (:mod:`robosculpt.schema`)."""
        out = {
            schema.PATIENT_CENTRE: self.centre,
            schema.PATIENT_ROTATION: self.rotation,
            schema.PATIENT_SEMI_AXES: self.semi_axes,
            schema.PATIENT_MARGIN: np.array(self.margin),
        }
        if self.table_centre is not None and self.table_size is not None:
            out[schema.PATIENT_TABLE_CENTRE] = self.table_centre
            out[schema.PATIENT_TABLE_SIZE] = self.table_size
        surface = self.surface
        if surface is not None:
            out[schema.PATIENT_HEAD_VERTICES] = surface.vertices
            out[schema.PATIENT_HEAD_FACES] = surface.faces
            out[schema.PATIENT_HEAD_SHA256] = np.array(surface.sha256)
            out[schema.PATIENT_HEAD_SOURCE] = np.array(surface.source)
        return out

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str = "file") -> PatientModel | None:
        """The patient recorded in a run file, or None when the file records none."""
        if schema.PATIENT_CENTRE not in data:
            return None
        table = schema.PATIENT_TABLE_CENTRE in data
        centre = finite_vector(data[schema.PATIENT_CENTRE], f"{source}: {schema.PATIENT_CENTRE}", 3)
        rotation = check_rotation(data[schema.PATIENT_ROTATION], f"{source}: {schema.PATIENT_ROTATION}")
        surface = _recorded_head(data, source) if schema.PATIENT_HEAD_VERTICES in data else None
        return cls(
            centre,
            rotation,
            finite_vector(data[schema.PATIENT_SEMI_AXES], f"{source}: {schema.PATIENT_SEMI_AXES}", 3),
            finite_number(float(data[schema.PATIENT_MARGIN]), f"{source}: {schema.PATIENT_MARGIN}", nonneg=True),
            finite_vector(data[schema.PATIENT_TABLE_CENTRE], f"{source}: {schema.PATIENT_TABLE_CENTRE}", 3) if table else None,
            finite_vector(data[schema.PATIENT_TABLE_SIZE], f"{source}: {schema.PATIENT_TABLE_SIZE}", 3) if table else None,
            None if surface is None else surface.in_frame(centre, rotation),
        )

    def first_difference(self, other: PatientModel, atol: float = 1e-9) -> tuple[str, Any, Any] | None:
        """The first array of :meth:`arrays` that differs from ``other``'s beyond ``atol`` (m), as
        (name, this value, other's value); None when they are the same patient."""
        mine, theirs = self.arrays(), other.arrays()
        for name in dict.fromkeys([*mine, *theirs]):
            a, b = mine.get(name), theirs.get(name)
            if name == schema.PATIENT_HEAD_SOURCE:  # where it was read from: the surface itself is compared
                continue
            if name == schema.PATIENT_HEAD_SHA256:
                if a is None or b is None or str(a) != str(b):
                    return name, None if a is None else str(a), None if b is None else str(b)
                continue
            if a is None or b is None or np.shape(a) != np.shape(b) or not np.allclose(a, b, rtol=0.0, atol=atol):
                shown = [None if v is None else np.round(np.asarray(v, dtype=float), 6).tolist() for v in (a, b)]
                return name, shown[0], shown[1]
        return None

    def summary(self) -> dict[str, Any]:
        """The patient model as JSON (``summary.json``)."""
        out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.arrays().items()}
        if self.head is not None:  # the surface by its size and hash (the run file holds it)
            out[schema.PATIENT_HEAD_VERTICES] = len(self.head.vertices)
            out[schema.PATIENT_HEAD_FACES] = len(self.head.faces)
        return out


def _recorded_head(data: Mapping[str, Any], source: str) -> HeadMesh:
    """The mesh head a run file records (its vertices finite, its faces indices of them)."""
    vname, fname = schema.PATIENT_HEAD_VERTICES, schema.PATIENT_HEAD_FACES
    vertices = np.asarray(data[vname])
    faces = np.asarray(data[fname]) if fname in data else np.zeros((0, 3))
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.dtype.kind != "f" or not np.all(np.isfinite(vertices)):
        raise InvalidInput("not a head's vertices", field=f"{source}: {vname}", value=vertices.shape, expected="finite (V, 3) m")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu" or len(faces) == 0:
        raise InvalidInput("not a head's triangles", field=f"{source}: {fname}", value=faces.shape, expected="(F, 3) integers")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InvalidInput("a triangle names a vertex the head lacks", field=f"{source}: {fname}", expected=f"< {len(vertices)}")
    sha = str(data[schema.PATIENT_HEAD_SHA256]) if schema.PATIENT_HEAD_SHA256 in data else ""
    where = str(data[schema.PATIENT_HEAD_SOURCE]) if schema.PATIENT_HEAD_SOURCE in data else source
    return HeadMesh(vertices.astype(float), faces.astype(np.int64), sha, where)
