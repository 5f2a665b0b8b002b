"""Task files and presets (chapter 4, section 4.2): one function per TOML table.

A task file is TOML with the tables ``[cone]``, ``[path]``, ``[orientation]``
and optionally ``[ik]`` (read by :mod:`robosculpt.ik`) and ``[patient]``
(read by :mod:`robosculpt.analysis.collisions`)::

    [cone]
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

:meth:`TaskSpec.sample` gives a :class:`~robosculpt.task.sampling.Task` of arrays;
:meth:`TaskSpec.evaluate` the continuous-time desired state at any times.
"""

from __future__ import annotations

import math
import os
import pathlib
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from .._resources import preset_path
from .._validate import MAX_TOML_BYTES, check_keys, finite_number, parse_toml, read_text
from ..errors import InvalidInput
from ..model.rotations import rotation_from_spec
from .cavity import Cone
from .cavity_mesh import MeshCavity
from .mesh_file import CAVITY_KINDS, layered_spec_from_dict, mesh_cavity_from_tables
from .orientation import OrientationLaw
from .paths import Path as SectionPath
from .paths import Raster, SideToSide, Spiral, UpAndDown
from .patient import PatientModel
from .sampling import DesiredState, Task, evaluate, sample
from .spec_protocol import AnyTaskSpec

if TYPE_CHECKING:
    from ..model.robot import Robot


__all__ = ["TaskSpec", "load_task", "with_rate", "DEFAULT_STROKE", "PATH_KINDS", "MAX_SAMPLES"]

#: Most samples a task may have (duration * rate + 1): about 40 min at 800 Hz, some 2 GB of arrays.
MAX_SAMPLES = 2_000_000
#: Prismatic stroke (m) assumed when no robot is given: 0..0.080 (CONVENTIONS.md, (6.4)).
DEFAULT_STROKE = (0.0, 0.080)

PATH_KINDS = ("side_to_side", "up_and_down", "spiral", "raster")
_CONE_KEYS = {"origin", "rotation", "section_radius", "opening_radius", "section_depth", "clearance_margin", "height"}
_PATH_KEYS = {"kind", "turns", "duration", "rate", "radial_step", "angular_step", "layers", "step"}
_PATH_PARAMETERS = {
    "side_to_side": {"turns"},
    "up_and_down": {"turns"},
    "spiral": {"radial_step", "angular_step"},
    "raster": {"layers", "step"},
}
_ORI_KEYS = {"approach", "inclination", "nominal_inclination", "self_rotation"}
_TOP_KEYS = {"name", "cone", "cavity", "critical", "tool", "path", "orientation", "ik", "patient"}


def _table(doc: dict[str, Any], key: str, required: bool) -> dict[str, Any]:
    value = doc.get(key)
    if value is None and not required:
        return {}
    if not isinstance(value, dict):
        raise InvalidInput("missing table" if value is None else "must be a table", field=f"[{key}]")
    return value


def cone_from_table(c: dict[str, Any]) -> Cone:
    """``[cone]``: the cavity of section 4.1.1."""
    check_keys(c, _CONE_KEYS, "cone")
    for key in ("origin", "rotation"):
        if key not in c:
            raise InvalidInput("missing key", field=f"cone.{key}")
    kwargs = {k: finite_number(c[k], f"cone.{k}") for k in _CONE_KEYS - {"origin", "rotation"} if k in c}
    return Cone(origin=c["origin"], rotation=rotation_from_spec(c["rotation"], "cone.rotation"), **kwargs)


def check_whole_steps(duration: float, rate: float) -> None:
    """Raise unless duration (s) * rate (Hz) is a whole number of steps (to 1e-6 relative)."""
    steps = duration * rate
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise InvalidInput(
            "duration * rate must be a whole number of steps",
            field="path.rate",
            value=rate,
            expected=f"a rate making duration*rate an integer (got {steps})",
        )


def path_from_table(p: dict[str, Any], section_radius: float) -> tuple[SectionPath, float]:
    """``[path]``: the section path of section 4.1.2 and the sampling rate (Hz)."""
    check_keys(p, _PATH_KEYS, "path")
    kind = p.get("kind", "side_to_side")
    if kind not in PATH_KINDS:
        raise InvalidInput("unknown path kind", field="path.kind", value=kind, expected=" | ".join(PATH_KINDS))
    for key in ("duration", "rate"):
        if key not in p:
            raise InvalidInput("missing key", field=f"path.{key}")
    duration = finite_number(p["duration"], "path.duration", positive=True)
    rate = finite_number(p["rate"], "path.rate", positive=True)
    steps = duration * rate
    if not math.isfinite(steps) or steps > MAX_SAMPLES - 1:
        raise InvalidInput(
            "too many samples (duration * rate + 1)",
            field="path.rate",
            value=steps,
            expected=f"at most {MAX_SAMPLES} samples (lower the rate or the duration)",
        )
    check_whole_steps(duration, rate)
    allowed = _PATH_PARAMETERS[kind]
    extra = sorted((set(p) - {"kind", "duration", "rate"}) - allowed)
    if extra:
        raise InvalidInput(f"not a parameter of a {kind} path", field=f"path.{extra[0]}", expected=", ".join(sorted(allowed)))
    r = section_radius
    path: SectionPath
    if kind in ("side_to_side", "up_and_down"):
        turns = p.get("turns", 10)
        if isinstance(turns, float) and turns.is_integer():
            turns = int(turns)
        path = (SideToSide if kind == "side_to_side" else UpAndDown)(r, turns, duration)
    elif kind == "spiral":
        path = Spiral(
            r,
            duration,
            finite_number(p.get("radial_step", 4e-6), "path.radial_step"),
            finite_number(p.get("angular_step", 0.01), "path.angular_step"),
        )
    else:
        path = Raster(r, p.get("layers", 5), duration, finite_number(p.get("step", 0.001), "path.step"))
    return path, rate


def _law_value(table: dict[str, Any], key: str, default: str) -> str | float:
    v = table.get(key, default)
    return v if isinstance(v, str) else finite_number(v, f"orientation.{key}")


def orientation_from_table(o: dict[str, Any]) -> OrientationLaw:
    """``[orientation]``: the orientation law of section 4.1.3."""
    check_keys(o, _ORI_KEYS, "orientation")
    return OrientationLaw(
        approach=_law_value(o, "approach", "geometric"),
        inclination=_law_value(o, "inclination", "tanh"),
        nominal_inclination=finite_number(o.get("nominal_inclination", math.pi / 6), "orientation.nominal_inclination"),
        self_rotation=_law_value(o, "self_rotation", "minus_approach"),
    )


@dataclass(frozen=True)
class TaskSpec:
    """A task as specified in chapter 4: cavity, path, orientation law, sampling.

    Attributes:
        cone: The cavity.
        path: Position path on the section (:mod:`robosculpt.task.paths`).
        orientation: The orientation law.
        rate: Sampling rate (Hz).
        stroke: Allowed q7_d range (m).
        name: For titles and messages.
        ik: The raw ``[ik]`` table, validated by :mod:`robosculpt.ik`.
        patient: The raw ``[patient]`` table, validated by :mod:`robosculpt.analysis.collisions`.
        check: Whether :meth:`sample` raises on an infeasible sample.
        mesh: The mesh cavity the cone was fitted to (a section path on a mesh), or None.
    """

    cone: Cone
    path: SectionPath
    orientation: OrientationLaw
    rate: float
    stroke: tuple[float, float] = DEFAULT_STROKE
    name: str = "task"
    ik: dict[str, Any] = field(default_factory=dict)
    patient: dict[str, Any] = field(default_factory=dict)
    check: bool = True
    mesh: MeshCavity | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInput("must be a non-empty string", field="name", value=self.name, expected="a task name")
        steps = self.duration * self.rate
        if not math.isfinite(steps) or steps > MAX_SAMPLES - 1:
            raise InvalidInput(
                "too many samples (duration * rate + 1)",
                field="path.rate",
                value=steps,
                expected=f"at most {MAX_SAMPLES} (lower the rate or split the task)",
            )
        check_whole_steps(self.duration, self.rate)
        if round(steps) < 1:
            raise InvalidInput(
                "too few samples: a task needs at least two (duration * rate >= 1)",
                field="path.rate",
                value=self.rate,
                expected=f">= {1.0 / self.duration:.6g} Hz for a duration of {self.duration:g} s",
            )

    @property
    def duration(self) -> float:
        return float(self.path.duration)

    @property
    def samples(self) -> int:
        return int(round(self.duration * self.rate)) + 1

    # ----------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, doc: dict[str, Any], name: str = "task", base: pathlib.Path | None = None) -> AnyTaskSpec:
        """Build from a parsed task TOML document; every key is checked.

        A ``[cavity]`` of kind ``mesh`` or ``label`` with a ``layers`` path gives a
        :class:`~robosculpt.task.mesh_task.MeshTaskSpec` (files relative to ``base``); with a section
        path, a TaskSpec on the cone fitted to the mesh (:mod:`robosculpt.task.mesh_file`).
        """
        check_keys(doc, _TOP_KEYS, "")
        ik = _table(doc, "ik", required=False)
        patient = _table(doc, "patient", required=False)
        PatientModel.check_table(patient)
        mesh = None
        if "cavity" in doc:
            cavity = _table(doc, "cavity", required=True)
            if "cone" in doc:
                raise InvalidInput("give the cavity once", field="[cavity]", expected="[cavity] or [cone], not both")
            kind = cavity.get("kind")
            if kind not in CAVITY_KINDS:
                raise InvalidInput("unknown cavity kind", field="cavity.kind", value=kind, expected=" | ".join(CAVITY_KINDS))
            if kind == "cone":
                cone = cone_from_table({k: v for k, v in cavity.items() if k != "kind"})
            else:
                mesh = mesh_cavity_from_tables(cavity, doc.get("critical", []), base)
                if _table(doc, "path", required=True).get("kind", "side_to_side") == "layers":
                    return layered_spec_from_dict(doc, mesh, doc.get("name", name))
                if "section_depth" not in cavity:
                    raise InvalidInput("a section path on a mesh needs the section's depth", field="cavity.section_depth")
                cone = mesh.fitted_cone(finite_number(cavity["section_depth"], "cavity.section_depth", positive=True))
        else:
            for key in ("critical", "tool"):
                if key in doc:
                    raise InvalidInput(
                        f"[{key}] belongs to a mesh cavity", field=f"[{key}]", expected='[cavity] kind = "mesh" or "label"'
                    )
            cone = cone_from_table(_table(doc, "cone", required=True))
        path, rate = path_from_table(_table(doc, "path", required=True), cone.section_radius)
        law = orientation_from_table(_table(doc, "orientation", required=False))
        return cls(cone, path, law, rate, name=doc.get("name", name), ik=dict(ik), patient=dict(patient), mesh=mesh)

    @classmethod
    def load(cls, file_or_preset: str | os.PathLike[str]) -> AnyTaskSpec:
        """Load a task TOML file or a preset name (``task1``, ``task2``, ``mastoid``)."""
        path = preset_path(file_or_preset)
        text = read_text(path, "task", MAX_TOML_BYTES, "task file")
        doc = parse_toml(text, str(path))
        return cls.from_dict(doc, name=path.stem, base=path.resolve().parent)

    def with_cone(self, **changes: Any) -> TaskSpec:
        """A copy with cone fields replaced (placement studies)."""
        return replace(self, cone=replace(self.cone, **changes))

    def with_rate(self, rate: float) -> TaskSpec:
        """The same task sampled at another rate (Hz)."""
        return replace(self, rate=finite_number(rate, "rate", positive=True))

    def with_ik(self, ik: dict[str, Any]) -> TaskSpec:
        """The same task with another ``[ik]`` table."""
        return replace(self, ik=dict(ik))

    def for_robot(self, robot: Robot) -> TaskSpec:
        """The same task with the prismatic stroke of ``robot``'s last joint for the check of (4.20)."""
        if robot.nq and robot.is_prismatic[-1]:
            return replace(self, stroke=(float(robot.limits.lower[-1]), float(robot.limits.upper[-1])))
        return self

    # ---------------------------------------------------------- evaluation
    def evaluate(self, t: Any) -> DesiredState:
        """The continuous-time desired task at times ``t`` (s), vectorised."""
        return evaluate(self, t)

    def sample(self, check: bool | None = None) -> Task:
        """Sample the task at ``rate``; raise :class:`InfeasibleTask` unless every sample is feasible."""
        return sample(self, check)


def with_rate(spec: TaskSpec, rate: float) -> TaskSpec:
    """The same task sampled at another rate (Hz)."""
    return spec.with_rate(rate)


def load_task(file_or_preset: str | os.PathLike[str], **overrides: Any) -> Task:
    """Load and sample a task file or preset in one call."""
    spec: Any = TaskSpec.load(file_or_preset)
    if overrides:
        spec = replace(spec, **overrides)
    return spec.sample()
