"""The study file's keys, declared as typed tables (parse, then build: :mod:`robosculpt._tables`).

``robosculpt optimize STUDY.toml``: the file is parsed here into a :class:`StudyFile` (types, ranges,
unknown keys, each error naming its key), then built into a :class:`~robosculpt.analysis.study.study.Study`
(the rules that join several keys, the files read, the names resolved). docs/FORMATS.md's key tables of
"Design studies" are generated from these declarations (``scripts/gen_formats.py``)::

    [robot]
    dh = "urdf/robosculpt_dh.toml"    # or urdf = "robot.urdf" (then only limits and base.* vary); default: the committed table
    [[parameter]]
    name = "joint3.d"                 # the kinds of robosculpt.analysis.study.parameters
    lower = 0.05
    upper = 0.12
    [[task]]
    file = "task1"                    # a preset or a task file (relative to the study file)
    rate = 100                        # Hz; any [ik] key too (integrator, formulation, rows, clearance, gains, ...)
    [[cohort]]
    files = "cohort/case_*.toml"      # a cohort: each matching task file is an anatomy (rate, stride, [ik] keys as a task)
    [objective]
    maximize = "min_mu1"              # or minimize = "max_err_pos"; a list of either, or both: a Pareto front
    [[constraint]]
    metric = "min_head_distance"
    at_least = 0.005
    [search]
    method = "cmaes"                  # random | grid | cmaes | nsga2
    budget = 200
    seed = 0
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from ..._tables import Meta, Table, parse
from ...errors import InvalidInput

__all__ = [
    "StudyFile",
    "RobotKeys",
    "ParameterKeys",
    "TaskKeys",
    "CohortKeys",
    "ObjectiveKeys",
    "ConstraintKeys",
    "SearchSettings",
    "METHODS",
    "MAX_BUDGET",
    "MAX_PARAMETER_VALUE",
    "read_study_file",
    "study_path",
]

METHODS = ("cmaes", "random", "grid", "nsga2")
#: Most evaluations a study may ask for.
MAX_BUDGET = 1_000_000
#: Largest |bound| of a design variable (m or rad): a robot is metres, an angle a few radians; upper - lower is finite.
MAX_PARAMETER_VALUE = 1e3
_Bound = Annotated[float, Meta(ge=-MAX_PARAMETER_VALUE, le=MAX_PARAMETER_VALUE)]


class RobotKeys(Table, frozen=True):
    """``[robot]``: a DH table (every parameter can vary) or a URDF (limits and base only)."""

    dh: Annotated[str | None, Meta(description="a DH table (TOML), relative to the study file; default: the committed table")] = (
        None
    )
    urdf: Annotated[str | None, Meta(description="a URDF instead (then only the joint limits and base.* vary)")] = None
    tool_frame: Annotated[str | None, Meta(description="the tool's frame (default: the robot's)")] = None


class ParameterKeys(Table, frozen=True):
    """``[[parameter]]``: one design variable (one or more)."""

    name: Annotated[str, Meta(description="what varies: a kind of robosculpt.analysis.study.parameters (below)")]
    lower: Annotated[_Bound, Meta(description="its smallest value (m or rad); lower < upper")]
    upper: Annotated[_Bound, Meta(description="its largest value (m or rad)")]


class TaskKeys(Table, frozen=True):
    """``[[task]]`` (one or more), besides the ``[ik]`` keys a row may also give."""

    file: Annotated[str, Meta(description="a preset or a task file (a mesh cavity too), relative to the study file")]
    name: Annotated[str | None, Meta(description="the task's label (letters, digits, _ . -; default: the file's stem)")] = None
    rate: Annotated[Annotated[float, Meta(gt=0)] | None, Meta(description="the sampling rate (Hz; default: the file's)")] = None
    stride: Annotated[int, Meta(ge=1, le=1_000_000, description="collision distances at every stride-th sample")] = 1


class CohortKeys(Table, frozen=True):
    """``[[cohort]]`` (zero or more): many anatomies, one task file each, besides the ``[ik]`` keys a row may also give."""

    files: Annotated[
        str, Meta(description="a glob of task files relative to the study file (case_*.toml): each match is an anatomy")
    ]
    rate: Annotated[Annotated[float, Meta(gt=0)] | None, Meta(description="the sampling rate (Hz; default: each file's)")] = None
    stride: Annotated[int, Meta(ge=1, le=1_000_000, description="collision distances at every stride-th sample")] = 1


class ObjectiveKeys(Table, frozen=True):
    """``[objective]``: one goal, or several (then the study's result is their Pareto front)."""

    maximize: Annotated[
        str | list[str] | None, Meta(description="the metric to maximise, or a list of them (several objectives: a Pareto front)")
    ] = None
    minimize: Annotated[str | list[str] | None, Meta(description="the metric(s) to minimise (with or instead of maximize)")] = (
        None
    )


class ConstraintKeys(Table, frozen=True):
    """``[[constraint]]`` (zero or more): a metric and one bound."""

    metric: Annotated[str, Meta(description="a metric (below)")]
    at_least: Annotated[float | None, Meta(description="metric >= at_least")] = None
    at_most: Annotated[float | None, Meta(description="or metric <= at_most")] = None


class SearchSettings(Table, frozen=True):
    """``[search]``: how candidates are drawn (:mod:`~robosculpt.analysis.study.search`)."""

    method: Annotated[
        Literal["cmaes", "random", "grid", "nsga2"],
        Meta(
            description="cmaes (2+ parameters, one objective), random, grid (n values a parameter, the largest n with "
            "n^d <= budget), or nsga2 (NSGA-II, for several objectives)"
        ),
    ] = "cmaes"
    budget: Annotated[int, Meta(ge=1, le=MAX_BUDGET, description="evaluations")] = 100
    seed: Annotated[int, Meta(ge=0, le=2**32 - 1, description="the random search's, CMA-ES's and NSGA-II's seed")] = 0
    population: Annotated[
        Annotated[int, Meta(ge=2, le=10_000)] | None,
        Meta(description="a generation's size: CMA-ES's (default 4 + 3 ln d), NSGA-II's (default 20)"),
    ] = None
    sigma: Annotated[float, Meta(gt=0, description="CMA-ES's first step, in units of each range; at most 1")] = 0.3
    early_rejection: Annotated[
        bool,
        Meta(description="stop evaluating a candidate's anatomies once feasible_fraction's at_least can no longer be met"),
    ] = True


class StudyFile(Table, frozen=True):
    """The study file's top level."""

    name: Annotated[str | None, Meta(description="the study's name: letters, digits, _ . - (default: the file's stem)")] = None
    robot: Annotated[RobotKeys, Meta(description="[robot]")] = msgspec.field(default_factory=RobotKeys)
    parameter: Annotated[list[ParameterKeys], Meta(description="[[parameter]], one or more")] = msgspec.field(
        default_factory=list
    )
    task: Annotated[list[dict[str, Any]], Meta(description="[[task]], one or more (or a [[cohort]])")] = msgspec.field(
        default_factory=list
    )
    cohort: Annotated[list[dict[str, Any]], Meta(description="[[cohort]], zero or more")] = msgspec.field(default_factory=list)
    quantile: Annotated[
        float,
        Meta(ge=0, le=0.5, description="the quantile of each *_quantile metric over the feasible anatomies (worst side)"),
    ] = 0.1
    objective: Annotated[ObjectiveKeys, Meta(description="[objective]")] = msgspec.field(default_factory=ObjectiveKeys)
    constraint: Annotated[list[ConstraintKeys], Meta(description="[[constraint]], zero or more")] = msgspec.field(
        default_factory=list
    )
    search: Annotated[SearchSettings, Meta(description="[search]")] = msgspec.field(default_factory=SearchSettings)


def read_study_file(doc: dict[str, Any]) -> StudyFile:
    """The study file's document (as TOML gives it) as typed tables.

    Raises:
        InvalidInput: an unknown or missing key, a value of the wrong type or out of range, naming the key.
    """
    return parse(StudyFile, doc, where="")


def study_path(value: str, field: str, folder: Path) -> Path:
    """A file named in the study: relative to the study file's ``folder`` when it is there, else as given.

    Raises:
        InvalidInput: the name is empty.
    """
    if not value:
        raise InvalidInput("must be a file name", field=field, value=value)
    p = Path(value)
    return p if p.is_absolute() or not (folder / p).is_file() else folder / p
