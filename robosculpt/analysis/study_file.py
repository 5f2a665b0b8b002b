"""The study file (``robosculpt optimize STUDY.toml``): robot, parameters, tasks, objective, constraints, search.

Everything is read and checked here, before any work starts; the :class:`Study` then holds
every text a worker needs (the DH table or URDF, each task file's document), so that workers
share no file with the client. The format is in docs/FORMATS.md ("Design studies")::

    [robot]
    dh = "urdf/robosculpt_dh.toml"    # or urdf = "robot.urdf" (then only limits and base.* vary); default: the committed table
    [[parameter]]
    name = "joint3.d"                 # JOINT.d|a|alpha|theta|lower|upper, base.xyz.x|y|z, base.rpy.r|p|y, tool.xyz.x|y|z,
    lower = 0.05                      # cavity.clearance_margin, cavity.origin.x|y|z (an offset, m), cavity.tilt.x|y (rad)
    upper = 0.12
    [[task]]
    file = "task1"                    # a preset or a task file (relative to the study file)
    rate = 100                        # Hz; any [ik] key too (integrator, formulation, rows, clearance, gains, ...)
    [objective]
    maximize = "min_mu1"              # or minimize = "max_err_pos"
    [[constraint]]
    metric = "min_head_distance"
    at_least = 0.005
    [search]
    method = "cmaes"                  # random | grid | cmaes
    budget = 200
    seed = 0
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._resources import default_table_path, preset_path
from .._validate import MAX_TOML_BYTES, MAX_URDF_BYTES, bounded_int, check_keys, finite_number, parse_toml, read_text
from ..errors import InvalidInput
from ..model.dh import DHTable
from ..model.urdf_check import check_urdf
from ..task.arrays import AnyTaskSpec
from ..task.files import IK_KEYS, spec_from_dict
from .study_metrics import Metric, metric

__all__ = ["Study", "Parameter", "StudyTask", "Objective", "Constraint", "SearchSettings", "RobotSource", "METHODS", "MAX_BUDGET"]

METHODS = ("cmaes", "random", "grid")
#: Most evaluations a study may ask for.
MAX_BUDGET = 1_000_000
#: Largest |bound| of a design variable (m or rad): a robot is metres, an angle a few radians.
MAX_PARAMETER_VALUE = 1e3
_DH_FIELDS = ("d", "a", "alpha", "theta", "lower", "upper")
_AXES = {"xyz": "xyz", "rpy": "rpy"}
_PARAMETER_FORMS = (
    "JOINT.d|a|alpha|theta|lower|upper, base.xyz.x|y|z, base.rpy.r|p|y, tool.xyz.x|y|z, tool.rpy.r|p|y, "
    "cavity.clearance_margin, cavity.origin.x|y|z, cavity.tilt.x|y"
)
_TOP_KEYS = {"robot", "parameter", "task", "objective", "constraint", "search", "name"}
_TASK_KEYS = {"file", "rate", "stride", "name"} | IK_KEYS


@dataclass(frozen=True)
class RobotSource:
    """The study's robot: a DH table (every parameter can vary) or a URDF's text (limits and base only)."""

    table: DHTable | None
    urdf: str | None
    source: str
    tool_frame: str | None = None
    package_dirs: tuple[str, ...] = ()


@dataclass(frozen=True)
class Parameter:
    """A design variable in [lower, upper]: ``target`` is (``dh``, joint, field), (``base``|``tool``, xyz|rpy, axis),
    (``cavity``, ``origin``|``tilt``, axis) or (``cavity``, ``clearance_margin``, 0)."""

    name: str
    lower: float
    upper: float
    target: tuple[str, str, Any]

    def value(self, u: float) -> float:
        """The value at the normalised coordinate u in [0, 1]."""
        return self.lower + u * (self.upper - self.lower)


@dataclass(frozen=True)
class StudyTask:
    """One task of the study: its file's document, rate (Hz), ``[ik]`` overrides, collision stride."""

    label: str
    doc: dict[str, Any]
    name: str
    rate: float | None
    ik: dict[str, Any]
    stride: int
    base: Path | None = None  # the task file's folder: a mesh cavity's files are relative to it

    def spec(self) -> AnyTaskSpec:
        """The task as the study runs it (before the cavity parameters move it)."""
        spec = spec_from_dict(self.doc, self.name, base=self.base)
        if self.rate is not None:
            spec = spec.with_rate(self.rate)
        return spec.with_ik({**spec.ik, **self.ik})


@dataclass(frozen=True)
class Objective:
    """The metric to maximise (``maximize=True``) or minimise."""

    metric: Metric
    maximize: bool

    def loss(self, value: float) -> float:
        """The value as a loss (lower is better)."""
        return -value if self.maximize else value


@dataclass(frozen=True)
class Constraint:
    """``metric >= bound`` (``at_least``) or ``metric <= bound`` (``at_most``)."""

    metric: Metric
    bound: float
    at_least: bool

    def violation(self, value: float) -> float:
        """0 when met, else by how much it is missed, relative to |bound| (absolute when the bound is 0)."""
        miss = (self.bound - value) if self.at_least else (value - self.bound)
        return max(0.0, miss) / (abs(self.bound) or 1.0)

    def describe(self, value: float) -> str:
        sign = ">=" if self.at_least else "<="
        return f"{self.metric.name} = {value:.6g} (needs {sign} {self.bound:g})"


@dataclass(frozen=True)
class SearchSettings:
    """How candidates are drawn: ``method``, ``budget`` evaluations, ``seed``; CMA-ES population and initial sigma."""

    method: str
    budget: int
    seed: int
    population: int | None = None
    sigma: float = 0.3


@dataclass(frozen=True)
class Study:
    """A checked study file. ``text`` is its TOML (its sha256 identifies a study in its folder)."""

    robot: RobotSource
    parameters: tuple[Parameter, ...]
    tasks: tuple[StudyTask, ...]
    objective: Objective
    constraints: tuple[Constraint, ...]
    search: SearchSettings
    text: str
    source: str
    name: str = "study"

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    def inputs(self) -> dict[str, str]:
        """sha256 of everything the evaluations are made of besides the study's text: the robot and each task file."""
        import json

        robot = self.robot.urdf if self.robot.urdf is not None else repr(self.robot.table)
        out = {"robot": hashlib.sha256(f"{robot}\n{self.robot.tool_frame}".encode()).hexdigest()}
        for task in self.tasks:
            doc = json.dumps(task.doc, sort_keys=True, default=str)
            out[f"task {task.label}"] = hashlib.sha256(doc.encode()).hexdigest()
        return out

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Study:
        """Read and check a study file; relative paths in it are relative to its folder."""
        text = read_text(path, "study", MAX_TOML_BYTES, "study file")
        return cls.from_text(text, Path(path).resolve().parent, str(path))

    @classmethod
    def from_text(cls, text: str, folder: str | os.PathLike[str] = ".", source: str = "<study>") -> Study:
        """Check a study file's text (``folder`` resolves its relative paths)."""
        doc = parse_toml(text, source)
        check_keys(doc, _TOP_KEYS, "")
        folder = Path(folder)
        robot = _robot(_table(doc, "robot"), folder)
        params = _list(doc, "parameter", required=True)
        parameters = tuple(_parameter(i, p, robot) for i, p in enumerate(params))
        names = [p.name for p in parameters]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise InvalidInput("parameter named twice", field=f"parameter[{i}].name", value=name, expected="each once")
        tasks = tuple(_task(i, t, folder) for i, t in enumerate(_list(doc, "task", required=True)))
        labels = [t.label for t in tasks]
        if len(set(labels)) != len(labels):
            raise InvalidInput("two tasks share a name", field="task.name", value=labels, expected="distinct names")
        constraints = tuple(_constraint(i, c) for i, c in enumerate(_list(doc, "constraint", required=False)))
        search = _search(_table(doc, "search"), len(parameters))
        name = doc.get("name", Path(source).stem or "study")
        if not isinstance(name, str) or not re.fullmatch(r"[\w.-]{1,64}", name):
            raise InvalidInput("must be a short name", field="name", value=name, expected="letters, digits, _ . -")
        return cls(robot, parameters, tasks, _objective(_table(doc, "objective")), constraints, search, text, source, name)


def _table(doc: dict[str, Any], key: str) -> dict[str, Any]:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise InvalidInput("must be a table", field=key, value=value, expected=f"[{key}]")
    return value


def _list(doc: dict[str, Any], key: str, *, required: bool) -> list[dict[str, Any]]:
    rows = doc.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise InvalidInput("must be an array of tables", field=key, value=rows, expected=f"[[{key}]]")
    if required and not rows:
        raise InvalidInput("missing", field=key, expected=f"at least one [[{key}]]")
    return rows


def _path(value: Any, field: str, folder: Path) -> Path:
    if not isinstance(value, str) or not value:
        raise InvalidInput("must be a file name", field=field, value=value)
    p = Path(value)
    return p if p.is_absolute() or not (folder / p).is_file() else folder / p


def _robot(table: dict[str, Any], folder: Path) -> RobotSource:
    check_keys(table, {"dh", "urdf", "tool_frame"}, "robot")
    tool = table.get("tool_frame")
    if tool is not None and (not isinstance(tool, str) or not tool):
        raise InvalidInput("must be a frame name", field="robot.tool_frame", value=tool)
    if "dh" in table and "urdf" in table:
        raise InvalidInput("a robot is a DH table or a URDF", field="robot", expected="dh or urdf, not both")
    if "urdf" in table:
        path = _path(table["urdf"], "robot.urdf", folder)
        text = read_text(path, "robot.urdf", MAX_URDF_BYTES, "URDF file")
        check_urdf(text, str(path))
        return RobotSource(None, text, str(path), tool, (str(path.resolve().parent),))
    path = _path(table["dh"], "robot.dh", folder) if "dh" in table else default_table_path()
    return RobotSource(DHTable.load(path), None, str(path), tool)


def _target(name: str, robot: RobotSource) -> tuple[str, str, Any]:
    parts = name.split(".")
    if parts == ["cavity", "clearance_margin"]:
        return ("cavity", "clearance_margin", 0)
    if len(parts) == 3 and parts[0] == "cavity" and parts[1] in ("origin", "tilt"):
        axes = "xyz" if parts[1] == "origin" else "xy"
        if parts[2] in axes:
            return ("cavity", parts[1], axes.index(parts[2]))
    if len(parts) == 3 and parts[0] in ("base", "tool") and parts[1] in _AXES:
        axes = "xyz" if parts[1] == "xyz" else "rpy"
        if parts[2] in axes:
            if parts[0] == "tool" and robot.table is None:
                raise InvalidInput("a URDF robot's tool cannot vary", field="parameter.name", value=name, expected="a [robot] dh")
            return (parts[0], parts[1], axes.index(parts[2]))
    if len(parts) == 2 and parts[1] in _DH_FIELDS:
        joints = robot.table.joint_names if robot.table is not None else _urdf_joints(robot.urdf or "")
        if parts[0] in joints:
            if robot.table is None and parts[1] not in ("lower", "upper"):
                raise InvalidInput(
                    "only the limits of a URDF robot's joints can vary",
                    field="parameter.name",
                    value=name,
                    expected="JOINT.lower or JOINT.upper (or a [robot] dh for the DH fields)",
                )
            return ("dh", parts[0], parts[1])
        raise InvalidInput("no such joint", field="parameter.name", value=name, expected="one of " + ", ".join(joints))
    raise InvalidInput("unknown parameter", field="parameter.name", value=name, expected=_PARAMETER_FORMS)


def _urdf_joints(text: str) -> tuple[str, ...]:
    import xml.etree.ElementTree as ET

    root = ET.fromstring(text)
    return tuple(j.get("name", "") for j in root.findall("joint") if j.get("type") in ("revolute", "prismatic", "continuous"))


def _parameter(i: int, row: dict[str, Any], robot: RobotSource) -> Parameter:
    where = f"parameter[{i}]"
    check_keys(row, {"name", "lower", "upper"}, where)
    for key in ("name", "lower", "upper"):
        if key not in row:
            raise InvalidInput("missing field", field=f"{where}.{key}")
    name = row["name"]
    if not isinstance(name, str):
        raise InvalidInput("must be a parameter name", field=f"{where}.name", value=name, expected=_PARAMETER_FORMS)
    lo = finite_number(row["lower"], f"{where}.lower")
    hi = finite_number(row["upper"], f"{where}.upper")
    for key, v in (("lower", lo), ("upper", hi)):
        if abs(v) > MAX_PARAMETER_VALUE:  # upper - lower must be finite: candidates are lower + u (upper - lower)
            raise InvalidInput(
                "bound out of range", field=f"{where}.{key}", value=v, expected=f"|{key}| <= {MAX_PARAMETER_VALUE:g} (m or rad)"
            )
    if not lo < hi:
        raise InvalidInput("bounds reversed or equal", field=f"{where} ({name})", value=(lo, hi), expected="lower < upper")
    try:
        target = _target(name, robot)
    except InvalidInput as exc:
        raise InvalidInput(exc.message, field=f"{where}.name", value=name, expected=exc.expected) from exc
    return Parameter(name, lo, hi, target)


def _task(i: int, row: dict[str, Any], folder: Path) -> StudyTask:
    where = f"task[{i}]"
    check_keys(row, _TASK_KEYS, where)
    if "file" not in row:
        raise InvalidInput("missing field", field=f"{where}.file", expected="a preset name or a task file")
    path = preset_path(_path(row["file"], f"{where}.file", folder))
    text = read_text(path, f"{where}.file", MAX_TOML_BYTES, "task file")
    doc = parse_toml(text, f"{where}.file {path}")
    rate = None if row.get("rate") is None else finite_number(row["rate"], f"{where}.rate", positive=True)
    stride = bounded_int(row.get("stride", 1), f"{where}.stride", 1_000_000)
    label = row.get("name", path.stem)
    if not isinstance(label, str) or not re.fullmatch(r"[\w.-]{1,64}", label):
        raise InvalidInput("must be a short name", field=f"{where}.name", value=label, expected="letters, digits, _ . -")
    ik = {k: v for k, v in row.items() if k in IK_KEYS}
    task = StudyTask(label, doc, path.stem, rate, ik, stride, path.resolve().parent)
    try:
        _check_ik(task.spec())
    except InvalidInput as exc:
        raise InvalidInput(exc.message, field=f"{where}.{exc.field}", value=exc.value, expected=exc.expected) from exc
    return task


def _check_ik(spec: AnyTaskSpec) -> None:
    """The task's IK settings, as :func:`robosculpt.ik.run_spec` will read them."""
    from ..ik.constrained import ConstrainedSettings, check_formulation
    from ..ik.settings import check_integrator, gains_from_task

    formulation = check_formulation(spec.ik.get("formulation", "augmented"))
    gains_from_task(spec)
    if formulation == "constrained":
        ConstrainedSettings.from_table(spec.ik)
        if spec.ik.get("integrator", "thesis") != "thesis":
            raise InvalidInput(
                "the constrained formulation steps q += qdot dt itself",
                field="integrator",
                value=spec.ik.get("integrator"),
                expected="none",
            )
    else:
        check_integrator(spec.ik.get("integrator", "thesis"))


def _objective(table: dict[str, Any]) -> Objective:
    check_keys(table, {"maximize", "minimize"}, "objective")
    if len(table) != 1:
        raise InvalidInput(
            "needs one goal", field="objective", value=sorted(table), expected="maximize = METRIC or minimize = METRIC"
        )
    ((sense, name),) = table.items()
    return Objective(metric(name, f"objective.{sense}"), sense == "maximize")


def _constraint(i: int, row: dict[str, Any]) -> Constraint:
    where = f"constraint[{i}]"
    check_keys(row, {"metric", "at_least", "at_most"}, where)
    m = metric(row.get("metric"), f"{where}.metric")
    bounds = [k for k in ("at_least", "at_most") if k in row]
    if len(bounds) != 1:
        raise InvalidInput("needs one bound", field=where, value=bounds, expected="at_least = X or at_most = X")
    return Constraint(m, finite_number(row[bounds[0]], f"{where}.{bounds[0]}"), bounds[0] == "at_least")


def _search(table: dict[str, Any], dimension: int) -> SearchSettings:
    check_keys(table, {"method", "budget", "seed", "population", "sigma"}, "search")
    method = table.get("method", "cmaes")
    if method not in METHODS:
        raise InvalidInput("unknown search method", field="search.method", value=method, expected=" | ".join(METHODS))
    if method == "cmaes" and dimension < 2:
        raise InvalidInput(
            "CMA-ES needs at least two parameters", field="search.method", value=method, expected="random or grid for one"
        )
    budget = bounded_int(table.get("budget", 100), "search.budget", MAX_BUDGET)
    seed = bounded_int(table.get("seed", 0), "search.seed", 2**32 - 1, lower=0)
    population = table.get("population")
    if population is not None:
        population = bounded_int(population, "search.population", 10_000, lower=2)
    sigma = finite_number(table.get("sigma", 0.3), "search.sigma", positive=True)
    if sigma > 1.0:
        raise InvalidInput(
            "the initial step is in units of each parameter's range", field="search.sigma", value=sigma, expected="in (0, 1]"
        )
    return SearchSettings(method, budget, seed, population, sigma)
