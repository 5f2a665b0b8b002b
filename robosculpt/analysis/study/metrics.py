"""The measures a design study judges a run by, and how several tasks combine: the worst.

Each metric is named by what it keeps: ``min_*`` is the smallest value along a run (higher is
better for a designer: mu1, sigma, distances), ``max_*`` the largest (lower is better:
errors, rates). Over several tasks a metric is the worst over them: the minimum of the
``min_*``, the maximum of the ``max_*``, so a constraint that holds for the study holds for
every task.

A metric's ``kind`` says which way is worse: ``min`` (higher is better; the worst over tasks is the
least), ``max`` (lower is better; the largest). Its ``scope`` says what it measures: ``run``, one task's
run (combined over the tasks by the worst), or ``design``, the robot alone (:func:`design_metrics`, the
same for every task). An ``on_demand`` metric costs too much to compute for every candidate: it is
computed only when the study names it (objective or constraint), else its cell is empty.

The design measures of issue 26 (:mod:`~robosculpt.analysis.study.measures`):

* ``gci``: the global conditioning index over the cavity, mean of 1/kappa(J_aug) over the run's samples;
* ``dexterous_volume`` (m^3, on demand): the volume over the cavity reachable with every tool axis within the
  task's inclination bound (:mod:`~robosculpt.analysis.study.dexterity`);
* ``min_head_distance`` (m): the closest approach of the arm's collision geometry to the patient's head
  (the ``arm_head`` pairs of :func:`robosculpt.analysis.collision_report`, every ``stride``-th sample of
  the run), the least over every task's path: the issue's "minimum distance to the head along every path";
* ``max_qdot`` (rad/s for a revolute joint, m/s for the prismatic): the largest |qdot_i| over the joints
  and the samples, the worst over the tasks: the issue's "worst joint speed";
* ``link_length_sum`` (m, design): the robot's size, sum of |a| + |d| over a DH table's rows (the URDF's
  joint origins' lengths for a URDF robot).
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ... import schema
from ...errors import InvalidInput

if TYPE_CHECKING:
    from ...ik.result import IKResult
    from ...model.robot import Robot
    from ...task.arrays import AnyTaskSpec
    from ..collisions import CollisionReport
    from .measures import DesignParts

__all__ = [
    "Metric",
    "METRICS",
    "SCOPES",
    "FEASIBLE_FRACTION",
    "QUANTILE_SUFFIX",
    "metric",
    "quantile_metric",
    "run_metrics",
    "design_metrics",
    "worst",
]

#: What a metric measures: one task's run, or the robot alone.
SCOPES = ("run", "design")


class Metric(NamedTuple):
    """A measure: its name, unit, what it is, its direction, its scope, and whether it is computed only when named.

    Attributes:
        kind: ``min`` (higher is better: a worse task has less) or ``max`` (lower is better).
        scope: ``run`` (of one task's run, the worst over the tasks) or ``design`` (of the robot alone).
        on_demand: Computed only when the study names it (its objective or a constraint): it costs too much
            for every candidate. Else its cell of the evaluations table is empty.
    """

    name: str
    unit: str
    description: str
    kind: str  # "min": the smallest along the run, a worse task has less; "max": the largest, a worse task has more
    scope: str = "run"
    on_demand: bool = False


def _distance(report: CollisionReport | None, group: str) -> float:
    if report is None:
        return float("inf")
    return float(np.min(report.min_distance[group])) if report.min_distance[group].size else float("inf")


def _alpha(r: IKResult) -> float:
    alpha = r.extras.get(schema.SPEED_SCALE)
    return float(np.min(alpha)) if alpha is not None and alpha.size else 1.0


_M = Metric
#: Every metric a study may name: (metric, its value of (run, collision report)).
_TABLE: tuple[tuple[Metric, Callable[[IKResult, CollisionReport | None], float]], ...] = (
    (_M("min_mu1", "", "smallest mu1 = |det J_aug| (6.1) along the run", "min"), lambda r, c: float(r.manipulability.min())),
    (_M("mean_mu1", "", "mean mu1 along the run", "min"), lambda r, c: float(r.manipulability.mean())),
    (_M("min_sigma", "", "smallest singular value of J_aug along the run", "min"), lambda r, c: float(r.sigma[:, -1].min())),
    (_M("max_condition", "", "largest condition number of J_aug", "max"), lambda r, c: float(r.condition.max())),
    (_M("min_head_distance", "m", "closest arm-head approach", "min"), lambda r, c: _distance(c, "arm_head")),
    (
        _M("min_table_distance", "m", "closest arm-table approach (inf without a table)", "min"),
        lambda r, c: _distance(c, "arm_table"),
    ),
    (_M("min_self_distance", "m", "closest approach of two non-adjacent links", "min"), lambda r, c: _distance(c, "self")),
    (_M("max_err_pos", "m", "largest tool position error |e_p|", "max"), lambda r, c: float(r.err_pos_norm.max())),
    (_M("max_err_ori", "rad", "largest orientation error |e_o| (A.27)", "max"), lambda r, c: float(r.err_ori_norm.max())),
    (_M("max_err_prismatic", "m", "largest |q7_d - q7|", "max"), lambda r, c: float(np.abs(r.err_prismatic).max())),
    (_M("max_qdot", "rad/s or m/s", "largest joint rate |qdot_i|", "max"), lambda r, c: float(np.abs(r.qdot).max())),
    (_M("max_qddot", "rad/s^2 or m/s^2", "largest joint acceleration", "max"), lambda r, c: float(np.abs(r.qddot).max())),
    (_M("min_alpha", "", "smallest path-speed scaling (1 for the thesis formulation)", "min"), lambda r, c: _alpha(r)),
)
_GCI = _M("gci", "", "global conditioning index: mean of 1/kappa(J_aug) over the run (Gosselin & Angeles)", "min")
_DEXTEROUS = _M(
    "dexterous_volume", "m^3", "volume over the cavity reachable with every axis within max_inclination", "min", "run", True
)
_LINKS = _M("link_length_sum", "m", "the robot's size: sum of |a| + |d| of its DH rows (URDF: joint origins)", "max", "design")
METRICS: dict[str, Metric] = {m.name: m for m in (*(m for m, _ in _TABLE), _GCI, _DEXTEROUS, _LINKS)}
_VALUE = {m.name: f for m, f in _TABLE}

#: Of a candidate over its tasks (robosculpt.analysis.study.cohort): the share of its anatomies that are feasible.
FEASIBLE_FRACTION = Metric(
    "feasible_fraction", "", "share of the anatomies whose run completes and meets every per-run constraint", "min"
)
QUANTILE_SUFFIX = "_quantile"


def quantile_metric(name: str) -> Metric | None:
    """The metric ``<run metric>_quantile``: the run metric at the study's quantile over the feasible anatomies."""
    base = METRICS.get(name.removesuffix(QUANTILE_SUFFIX)) if name.endswith(QUANTILE_SUFFIX) else None
    if base is None or base.scope != "run":  # a design metric is the same for every anatomy
        return None
    return Metric(name, base.unit, f"{base.name} at the study's quantile over the feasible anatomies (worst side)", base.kind)


def metric(name: object, field: str) -> Metric:
    """The metric called ``name``.

    Raises:
        InvalidInput: no such metric (the message lists them).
    """
    if isinstance(name, str) and name == FEASIBLE_FRACTION.name:
        return FEASIBLE_FRACTION
    found = quantile_metric(name) if isinstance(name, str) else None
    if found is not None:
        return found
    if not isinstance(name, str) or name not in METRICS:
        names = [*METRICS, FEASIBLE_FRACTION.name, f"METRIC{QUANTILE_SUFFIX}"]
        raise InvalidInput("unknown metric", field=field, value=name, expected="one of " + ", ".join(names))
    return METRICS[name]


def run_metrics(
    result: IKResult,
    report: CollisionReport | None,
    *,
    robot: Robot | None = None,
    spec: AnyTaskSpec | None = None,
    names: Collection[str] = (),
) -> dict[str, float]:
    """The ``run`` metrics of one run (and its collision report; None: distances are inf), by name.

    Args:
        result: The run.
        report: Its collision report, or None.
        robot: The robot it ran (needed by an on-demand metric named in ``names``).
        spec: The task it ran (default the run's own, ``result.task.spec``).
        names: The on-demand metrics to compute as well (``dexterous_volume``); the others are always computed.

    Raises:
        InvalidInput: an on-demand metric named without the robot.
    """
    from .measures import gci, run_dexterous_volume

    out = {name: f(result, report) for name, f in _VALUE.items()}
    out[_GCI.name] = gci(result)
    if _DEXTEROUS.name in names:
        if robot is None:
            raise InvalidInput("needs the robot", field=_DEXTEROUS.name, expected="run_metrics(..., robot=ROBOT)")
        out[_DEXTEROUS.name] = run_dexterous_volume(robot, spec if spec is not None else result.task.spec, result)
    return out


def design_metrics(design: DesignParts) -> dict[str, float]:
    """The ``design`` metrics of a candidate's design (its robot alone), by name."""
    from .measures import design_link_length_sum

    return {_LINKS.name: design_link_length_sum(design)}


def worst(per_task: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Each metric's worst value over the tasks: min of the ``min`` kind, max of the ``max`` kind.

    A metric missing from a task's row (an on-demand metric not computed) is missing from the result.
    """
    rows = list(per_task)
    if not rows:
        raise InvalidInput("no task to combine", field="task", expected="at least one [[task]]")
    out = {}
    for name, m in METRICS.items():
        if not all(name in row for row in rows):
            continue
        values = [row[name] for row in rows]
        out[name] = min(values) if m.kind == "min" else max(values)
    return out
