"""A checked study (``robosculpt optimize STUDY.toml``): robot, parameters, tasks, objectives, constraints, search.

The file is parsed into typed tables (:mod:`~robosculpt.analysis.study.file`), then built here, before any work
starts: the rules that join several keys, the robot and task files read, the parameters' names resolved to their
kinds (:mod:`~robosculpt.analysis.study.parameters`). The :class:`Study` then holds every text a worker needs
(the DH table or URDF, each task file's document), so that workers share no file with the client. The format
is in docs/FORMATS.md ("Design studies").
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..._validate import MAX_TOML_BYTES, parse_toml, read_text
from ...errors import InvalidInput
from .file import METHODS, SearchSettings, read_study_file
from .goals import Constraint, Objective, constraint, objectives
from .metrics import QUANTILE_SUFFIX
from .parameters import AnyParameter, parameter
from .robot import RobotSource, robot_source
from .tasks import StudyTask, cohort_tasks, study_task

__all__ = ["Study", "METHODS"]


@dataclass(frozen=True)
class Study:
    """A checked study file. ``text`` is its TOML (its sha256 identifies a study in its folder).

    ``objectives``: one, or several (a Pareto front), the ``maximize`` ones first; :attr:`objective` is the first.
    """

    robot: RobotSource
    parameters: tuple[AnyParameter, ...]
    tasks: tuple[StudyTask, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    search: SearchSettings
    text: str
    source: str
    name: str = "study"
    quantile: float = 0.1  # of the *_quantile metrics over the feasible anatomies

    @property
    def anatomies(self) -> tuple[StudyTask, ...]:
        """The cohort's tasks (``[[cohort]]``), in order; empty without a cohort."""
        return tuple(t for t in self.tasks if t.anatomy)

    @property
    def has_cohort(self) -> bool:
        return any(t.anatomy for t in self.tasks)

    @property
    def objective(self) -> Objective:
        """The first objective: the one the ``best`` design is best in (the only one of a single-objective study)."""
        return self.objectives[0]

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    def inputs(self) -> dict[str, str]:
        """sha256 of everything the evaluations are made of besides the study's text: the robot and each task file."""
        import json

        robot = self.robot.urdf if self.robot.urdf is not None else repr(self.robot.table)
        out = {"robot": hashlib.sha256(f"{robot}\n{self.robot.tool_frame}".encode()).hexdigest()}
        for task in self.tasks:
            digest = hashlib.sha256(json.dumps(task.doc, sort_keys=True, default=str).encode())
            for path in _named_files(task.doc, task.base):  # a segmentation, a mesh, a registration the task reads
                digest.update(f"\n{path.name}\n".encode())
                digest.update(hashlib.sha256(path.read_bytes()).digest())
            out[f"task {task.label}"] = digest.hexdigest()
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
        """Check a study file's text (``folder`` resolves its relative paths).

        Raises:
            InvalidInput: the first mistake, naming its key (``parameter[0].name``), the value and what was expected.
        """
        keys = read_study_file(parse_toml(text, source))
        folder = Path(folder)
        robot = robot_source(keys.robot, folder)
        if not keys.parameter:
            raise InvalidInput("missing", field="parameter", expected="at least one [[parameter]]")
        parameters = []
        for i, row in enumerate(keys.parameter):
            if not row.lower < row.upper:
                raise InvalidInput(
                    "bounds reversed or equal",
                    field=f"parameter[{i}] ({row.name})",
                    value=(row.lower, row.upper),
                    expected="lower < upper",
                )
            parameters.append(parameter(row.name, row.lower, row.upper, robot, field=f"parameter[{i}].name"))
        names = [p.name for p in parameters]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise InvalidInput("parameter named twice", field=f"parameter[{i}].name", value=name, expected="each once")
        if not keys.task and not keys.cohort:
            raise InvalidInput("missing", field="task", expected="at least one [[task]] or [[cohort]]")
        tasks = tuple(study_task(i, row, folder) for i, row in enumerate(keys.task))
        tasks += tuple(t for i, row in enumerate(keys.cohort) for t in cohort_tasks(i, row, folder))
        labels = [t.label for t in tasks]
        if len(set(labels)) != len(labels):
            raise InvalidInput("two tasks share a name", field="task.name", value=labels, expected="distinct names")
        constraints = tuple(constraint(i, row) for i, row in enumerate(keys.constraint))
        goals = objectives(keys.objective)
        if not keys.cohort:
            _check_no_cohort_metric(goals, constraints)
        _check_search(keys.search, len(parameters), len(goals))
        name = keys.name if keys.name is not None else (Path(source).stem or "study")
        if not re.fullmatch(r"[\w.-]{1,64}", name):
            raise InvalidInput("must be a short name", field="name", value=name, expected="letters, digits, _ . -")
        return cls(robot, tuple(parameters), tasks, goals, constraints, keys.search, text, source, name, keys.quantile)


def _named_files(doc: object, base: Path | None) -> list[Path]:
    """The files a task file's values name (relative to its folder), in a stable order: what its runs read."""
    if base is None:
        return []
    found: set[Path] = set()

    def walk(value: object) -> None:
        if isinstance(value, dict):
            for v in value.values():
                walk(v)
        elif isinstance(value, list):
            for v in value:
                walk(v)
        elif isinstance(value, str) and 0 < len(value) < 4096 and ("/" in value or "." in value):
            path = Path(value) if Path(value).is_absolute() else base / value
            try:
                if path.is_file():
                    found.add(path.resolve())
            except OSError:  # a name too long or not a path: not a file
                pass

    walk(doc)
    return sorted(found)


def _check_no_cohort_metric(goals: tuple[Objective, ...], constraints: tuple[Constraint, ...]) -> None:
    """A ``*_quantile`` metric is over a cohort's anatomies: refused in a study without one."""
    named = [("objective", g.metric) for g in goals] + [(f"constraint[{i}].metric", c.metric) for i, c in enumerate(constraints)]
    for field, m in named:
        if m.name.endswith(QUANTILE_SUFFIX):
            raise InvalidInput(
                "a quantile over anatomies needs a cohort", field=field, value=m.name, expected="a [[cohort]] (or the metric)"
            )


def _check_search(search: SearchSettings, dimension: int, goals: int) -> None:
    """The rules of ``[search]`` that involve the parameters and objectives: CMA-ES needs two parameters and one
    objective; its first step is within each range."""
    if search.method == "cmaes" and goals > 1:
        raise InvalidInput(
            "CMA-ES optimises one objective",
            field="search.method",
            value=search.method,
            expected='"nsga2", "random" or "grid" for several objectives',
        )
    if search.method == "cmaes" and dimension < 2:
        raise InvalidInput(
            "CMA-ES needs at least two parameters", field="search.method", value=search.method, expected="random or grid for one"
        )
    if search.sigma > 1.0:
        raise InvalidInput(
            "the initial step is in units of each parameter's range",
            field="search.sigma",
            value=search.sigma,
            expected="in (0, 1]",
        )
