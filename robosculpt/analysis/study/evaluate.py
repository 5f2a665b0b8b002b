"""One evaluation of a study: candidate -> design -> each task's IK -> collisions -> metrics -> feasible or why not.

:func:`evaluate` runs in a worker: it builds the candidate's URDF in memory, runs every task
(:func:`robosculpt.ik.run_spec`, the task's ``[ik]`` settings), measures the distances along
each run (:func:`robosculpt.analysis.collision_report`, every ``stride``-th sample) and
combines the metrics over the tasks (the worst, :func:`~robosculpt.analysis.study.metrics.worst`).
A task that fails (an unreachable cone, an infeasible task, a run that stops) makes the
candidate infeasible with the reason; it never raises for a candidate.

Constraint rule (what the search ranks by, :func:`loss`): feasible candidates by the
objective; after every feasible one, those that miss constraints, by the sum of their
relative violations; after those, the candidates whose tasks failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ...errors import RobosculptError
from ..executor import worker_name
from .metrics import METRICS, design_metrics, run_metrics, worst
from .study import Study

if TYPE_CHECKING:
    from ...model.robot import Robot
    from ...task.arrays import AnyTaskSpec

__all__ = ["Evaluation", "evaluate", "loss", "PENALTY", "STATUSES"]

#: Loss of a candidate missing its constraints: PENALTY * (1 + violation); a failed one: PENALTY**2.
PENALTY = 1e12
STATUSES = ("ok", "infeasible", "failed")


@dataclass(frozen=True)
class Evaluation:
    """One row of the evaluations table.

    Attributes:
        index: The candidate's index (its seed and its row).
        values: The parameters' values, in the study's order (m, rad).
        metrics: Every metric (:data:`~robosculpt.analysis.study.metrics.METRICS`), worst over the tasks, but
            the on-demand ones the study does not name (:func:`named_metrics`); empty when a task failed.
        status: ``ok`` (feasible), ``infeasible`` (a constraint missed) or ``failed`` (a task failed).
        reason: Why it is not feasible ("" when it is).
        violation: Sum of the relative constraint violations (0 when met; inf when failed).
        seconds: Wall time of the evaluation (s); worker: ``host:pid`` that ran it.
    """

    index: int
    values: tuple[float, ...]
    metrics: dict[str, float] = field(default_factory=dict)
    status: str = "ok"
    reason: str = ""
    violation: float = 0.0
    seconds: float = 0.0
    worker: str = ""

    @property
    def feasible(self) -> bool:
        return self.status == "ok"


def named_metrics(study: Study) -> set[str]:
    """The metrics the study names (its objective and constraints): the on-demand ones it computes."""
    return {study.objective.metric.name, *(c.metric.name for c in study.constraints)}


def required_metrics(study: Study) -> set[str]:
    """The metrics every non-failed evaluation of ``study`` has: all but the on-demand ones it does not name."""
    return {name for name, m in METRICS.items() if not m.on_demand} | named_metrics(study)


def judge(study: Study, metrics: dict[str, float]) -> tuple[str, str, float]:
    """Status, reason and violation of a candidate's metrics (ok only with every constraint met and a finite objective).

    Only the named metrics are judged; a named one missing counts as NaN (not measured).
    """
    missed = [(c, metrics.get(c.metric.name, math.nan)) for c in study.constraints]
    missed = [(c, v) for c, v in missed if c.violation(v) > 0 or math.isnan(v)]
    if not missed:
        if not math.isfinite(metrics.get(study.objective.metric.name, math.nan)):  # NaN, or inf (no table): nothing was measured
            return "infeasible", f"{study.objective.metric.name} is not a finite number", math.inf
        return "ok", "", 0.0
    violation = sum(c.violation(v) if not math.isnan(v) else math.inf for c, v in missed)
    return "infeasible", "; ".join(c.describe(v) for c, v in missed), violation


def _run_task(robot: Robot, spec: AnyTaskSpec, stride: int, names: set[str]) -> tuple[dict[str, float] | None, str]:
    from ...ik.integrators import run_spec
    from ..collisions import collision_report

    run = run_spec(robot, spec)
    result = run.result
    if result.failure is not None:
        return None, f"the run stopped ({result.failure.kind}) at t = {result.failure.time:.6g} s: {result.failure.message}"
    report = collision_report(robot, result, stride=stride)
    return run_metrics(result, report, robot=robot, spec=spec, names=names), ""


def evaluate(item: tuple[Study, int, tuple[float, ...]]) -> Evaluation:
    """Evaluate candidate ``index`` at ``values`` of ``study`` (a worker's work item); never raises for a candidate."""
    from .design import build_design

    study, index, values = item
    t0 = time.perf_counter()
    per_task: list[dict[str, float]] = []
    reason, stage = "", "design"
    try:
        design = build_design(study, values)
        robot = design.robot(source=f"<{study.name} candidate {index}>")
        for task, spec in zip(study.tasks, design.specs, strict=True):
            stage = task.label
            metrics, why = _run_task(robot, spec, task.stride, named_metrics(study))
            if metrics is None:
                reason = f"{task.label}: {why}"
                break
            per_task.append(metrics)
    except RobosculptError as exc:
        reason = f"{stage}: {type(exc).__name__}: {exc}"
    seconds = time.perf_counter() - t0
    if reason:
        return Evaluation(index, tuple(values), {}, "failed", " ".join(reason.split()), math.inf, seconds, worker_name())
    metrics = worst(per_task) | design_metrics(design)
    status, why, violation = judge(study, metrics)
    return Evaluation(index, tuple(values), metrics, status, why, violation, seconds, worker_name())


def loss(study: Study, ev: Evaluation) -> float:
    """The search's loss of an evaluation (lower is better), by the module's constraint rule."""
    if ev.status == "failed":
        return PENALTY**2
    if ev.status == "infeasible":
        return PENALTY * (1.0 + min(ev.violation, PENALTY))
    return study.objective.loss(ev.metrics[study.objective.metric.name])
