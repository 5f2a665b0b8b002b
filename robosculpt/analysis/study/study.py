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
from .parameters import AnyParameter, parameter
from .robot import RobotSource, robot_source
from .tasks import StudyTask, study_task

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
        if not keys.task:
            raise InvalidInput("missing", field="task", expected="at least one [[task]]")
        tasks = tuple(study_task(i, row, folder) for i, row in enumerate(keys.task))
        labels = [t.label for t in tasks]
        if len(set(labels)) != len(labels):
            raise InvalidInput("two tasks share a name", field="task.name", value=labels, expected="distinct names")
        constraints = tuple(constraint(i, row) for i, row in enumerate(keys.constraint))
        goals = objectives(keys.objective)
        _check_search(keys.search, len(parameters), len(goals))
        name = keys.name if keys.name is not None else (Path(source).stem or "study")
        if not re.fullmatch(r"[\w.-]{1,64}", name):
            raise InvalidInput("must be a short name", field="name", value=name, expected="letters, digits, _ . -")
        return cls(robot, tuple(parameters), tasks, goals, constraints, keys.search, text, source, name)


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
