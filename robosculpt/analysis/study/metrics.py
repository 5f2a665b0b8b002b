"""The measures a design study judges a run by, and how several tasks combine: the worst.

Each metric is named by what it keeps: ``min_*`` is the smallest value along a run (higher is
better for a designer: mu1, sigma, distances), ``max_*`` the largest (lower is better:
errors, rates). Over several tasks a metric is the worst over them: the minimum of the
``min_*``, the maximum of the ``max_*``, so a constraint that holds for the study holds for
every task.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ... import schema
from ...errors import InvalidInput

if TYPE_CHECKING:
    from ...ik.result import IKResult
    from ..collisions import CollisionReport

__all__ = ["Metric", "METRICS", "FEASIBLE_FRACTION", "QUANTILE_SUFFIX", "metric", "quantile_metric", "run_metrics", "worst"]


class Metric(NamedTuple):
    """A measure of one run: its name, unit, what it is, and its direction (``min`` or ``max`` along the run)."""

    name: str
    unit: str
    description: str
    kind: str  # "min": the smallest along the run, a worse task has less; "max": the largest, a worse task has more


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
METRICS: dict[str, Metric] = {m.name: m for m, _ in _TABLE}
_VALUE = {m.name: f for m, f in _TABLE}

#: Of a candidate over its tasks (robosculpt.analysis.study.cohort): the share of its anatomies that are feasible.
FEASIBLE_FRACTION = Metric(
    "feasible_fraction", "", "share of the anatomies whose run completes and meets every per-run constraint", "min"
)
QUANTILE_SUFFIX = "_quantile"


def quantile_metric(name: str) -> Metric | None:
    """The metric ``<run metric>_quantile``: the run metric at the study's quantile over the feasible anatomies."""
    base = METRICS.get(name.removesuffix(QUANTILE_SUFFIX)) if name.endswith(QUANTILE_SUFFIX) else None
    if base is None:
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


def run_metrics(result: IKResult, report: CollisionReport | None) -> dict[str, float]:
    """Every metric of one run (and its collision report; None: distances are inf), by name."""
    return {name: f(result, report) for name, f in _VALUE.items()}


def worst(per_task: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Each metric's worst value over the tasks: min of the ``min`` kind, max of the ``max`` kind."""
    rows = list(per_task)
    if not rows:
        raise InvalidInput("no task to combine", field="task", expected="at least one [[task]]")
    out = {}
    for name, m in METRICS.items():
        values = [row[name] for row in rows]
        out[name] = min(values) if m.kind == "min" else max(values)
    return out
