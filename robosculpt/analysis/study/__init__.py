"""Design studies (``robosculpt optimize``): a study file, its designs, their evaluation on an executor, the search.

The data flows file -> study -> design -> evaluation -> table -> run:

* :mod:`.file`: the study file's keys, typed tables (parse); :mod:`.study`: the checked :class:`Study` (build),
  of :mod:`.robot` (``[robot]``), :mod:`.parameters` (the design variables, one class a kind), :mod:`.tasks`
  (``[[task]]``) and :mod:`.goals` (objective, constraints);
* :mod:`.draft` and :mod:`.design`: a candidate's robot and tasks, built in memory;
* :mod:`.metrics`: what a run is judged by (the design measures in :mod:`.measures`, the dexterous volume's
  IK in :mod:`.dexterity`); :mod:`.evaluate`: one candidate in a worker, and the losses; :mod:`.outcome`: one
  task's outcome; :mod:`.cohort`: over a cohort's anatomies (feasible_fraction, quantiles, early rejection);
* :mod:`.search`: random, grid, CMA-ES or NSGA-II candidates; :mod:`.table`: ``evaluations.csv``;
  :mod:`.task_table`: ``tasks.csv``; :mod:`.folder`: the study's folder; :mod:`.run`: :func:`run_study` over an
  :class:`~robosculpt.analysis.executor.Executor`; :mod:`.pareto`: the Pareto front of several objectives.

Each name is imported on first use (:mod:`robosculpt._lazy`).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_exports

if TYPE_CHECKING:
    from .design import Design, build_design
    from .evaluate import Evaluation, evaluate, loss, losses
    from .file import SearchSettings, StudyFile
    from .folder import StudyFolder
    from .goals import Constraint, Objective
    from .metrics import METRICS, Metric
    from .parameters import (
        KINDS,
        AnyParameter,
        BasePose,
        CavityOffset,
        CavityTilt,
        ClearanceMargin,
        DHField,
        JointLimit,
        Parameter,
        ToolPose,
    )
    from .pareto import dominates, pareto_front
    from .robot import RobotSource
    from .run import StudyResult, best_of, run_study, time_one_evaluation, write_best_design, write_front
    from .search import Candidate, candidate_count, make_search
    from .study import Study
    from .table import EvaluationTable
    from .tasks import StudyTask

#: Each name and the module that defines it, imported on first use.
_EXPORTS = {
    "Study": ".study",
    "StudyFile": ".file",
    "SearchSettings": ".file",
    "RobotSource": ".robot",
    "StudyTask": ".tasks",
    "Objective": ".goals",
    "Constraint": ".goals",
    "Parameter": ".parameters",
    "AnyParameter": ".parameters",
    "KINDS": ".parameters",
    "DHField": ".parameters",
    "JointLimit": ".parameters",
    "BasePose": ".parameters",
    "ToolPose": ".parameters",
    "ClearanceMargin": ".parameters",
    "CavityOffset": ".parameters",
    "CavityTilt": ".parameters",
    "Design": ".design",
    "build_design": ".design",
    "Metric": ".metrics",
    "METRICS": ".metrics",
    "Evaluation": ".evaluate",
    "evaluate": ".evaluate",
    "loss": ".evaluate",
    "losses": ".evaluate",
    "pareto_front": ".pareto",
    "dominates": ".pareto",
    "Candidate": ".search",
    "candidate_count": ".search",
    "make_search": ".search",
    "EvaluationTable": ".table",
    "StudyFolder": ".folder",
    "StudyResult": ".run",
    "run_study": ".run",
    "best_of": ".run",
    "time_one_evaluation": ".run",
    "write_best_design": ".run",
    "write_front": ".run",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
