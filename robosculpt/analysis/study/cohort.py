"""A study over a cohort of anatomies (``[[cohort]]``): its task files, its metrics, and when a candidate is rejected early.

A robot is built once and used on many patients: a cohort is a list of task files, one per anatomy (a patient's
segmentation, or a generated case of ``scripts/make_cohort.py``), each run by every candidate. Over a cohort:

* each anatomy is judged on its own: it is *feasible* when its run completes and meets every per-run
  constraint (``min_head_distance >= 0.005``, ...);
* ``feasible_fraction`` is the share of the cohort's anatomies that are feasible;
* each per-run metric is its worst over the feasible anatomies (and the study's ``[[task]]`` rows, which every
  candidate must pass), and ``<metric>_quantile`` its ``quantile`` over the feasible anatomies, on the worst
  side (the q-quantile of a ``min_*`` metric, the (1 - q)-quantile of a ``max_*``): "mu1 for 90 % of the
  patients" rather than for the worst one;
* **early rejection**: with ``feasible_fraction >= f``, at most ``allowed = floor(N (1 - f))`` anatomies may
  fail; the anatomies run in the cohort's order, and once ``allowed + 1`` have failed the candidate cannot be
  feasible, so the rest are not run (``skipped``); its ``feasible_fraction`` then counts them as not
  feasible (a lower bound; the most it could have is ``(N - allowed - 1) / N``, below the bound).

Why the ranking stays exact: a rejected candidate is infeasible whether or not its other anatomies run, so the
feasible candidates, their metrics, the best design and the front are the same. Among infeasible candidates, the
search's loss of one that misses ``feasible_fraction`` is ranked by :func:`rejection_violation`: how early it
missed (``(N - k + 1) / N``, k the anatomy at which ``allowed + 1`` had failed), which a full evaluation finds
at the same k. So the losses, and therefore CMA-ES's next candidates, do not depend on ``early_rejection``
(``tests/analysis/study/test_cohort.py`` runs both).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .metrics import FEASIBLE_FRACTION, METRICS, QUANTILE_SUFFIX, Metric, quantile_metric, worst
from .outcome import TaskOutcome
from .tasks import StudyTask

if TYPE_CHECKING:
    from .study import Study

__all__ = [
    "Rejection",
    "candidate_metrics",
    "combine",
    "allowed_failures",
    "rejection_violation",
    "worst_side_quantile",
]


def allowed_failures(count: int, at_least: float) -> int:
    """How many of ``count`` anatomies may fail with ``feasible_fraction >= at_least``: floor(N (1 - f)), exactly."""
    allowed = 0
    while allowed < count and (count - allowed - 1) / count >= at_least:  # the share itself, as the constraint reads it
        allowed += 1
    return allowed


def rejection_violation(count: int, decided_at: int) -> float:
    """The violation a candidate that missed ``feasible_fraction`` is ranked by: (N - k + 1) / N (earlier is worse)."""
    return (count - decided_at + 1) / count


def worst_side_quantile(values: Sequence[float], q: float, metric: Metric) -> float:
    """``values``' q-quantile for a ``min`` metric, (1 - q)-quantile for a ``max`` one (NaN when empty).

    The quantile is an order statistic on the worst side (numpy's ``lower`` for a ``min`` metric, ``higher`` for a
    ``max``): the value of one anatomy, such that at most a share q of the feasible anatomies are worse.
    """
    if not len(values):
        return math.nan
    if metric.kind == "min":  # an anatomy's own value (no interpolation: an inf distance stays inf)
        return float(np.quantile(np.asarray(values, dtype=float), q, method="lower"))
    return float(np.quantile(np.asarray(values, dtype=float), 1.0 - q, method="higher"))


def candidate_metrics(study: Study) -> tuple[Metric, ...]:
    """The metrics of a candidate, in the evaluations table's order: each metric of METRICS, feasible_fraction, and
    (with a cohort) each run metric's quantile."""
    runs = [name for name, m in METRICS.items() if m.scope == "run"]
    quantiles = [quantile_metric(name + QUANTILE_SUFFIX) for name in runs] if study.has_cohort else []
    return (*METRICS.values(), FEASIBLE_FRACTION, *(m for m in quantiles if m is not None))


def feasible_fraction_bound(study: Study) -> float:
    """The share of the anatomies that must be feasible: the largest ``feasible_fraction >= f`` (1 without one)."""
    bounds = [c.bound for c in study.constraints if c.metric.name == FEASIBLE_FRACTION.name and c.at_least]
    return max(bounds) if bounds else 1.0


class Rejection:
    """Counts a candidate's failed anatomies in the cohort's order; says when feasible_fraction can no longer be met."""

    def __init__(self, study: Study) -> None:
        self.count = len(study.anatomies)
        self.allowed = allowed_failures(self.count, feasible_fraction_bound(study)) if self.count else 0
        self.failed = 0
        self.seen = 0
        self.decided_at = 0  # the anatomy (1-based) at which allowed + 1 had failed; 0: not (yet)

    def record(self, feasible: bool) -> None:
        """One more anatomy's outcome."""
        self.seen += 1
        self.failed += not feasible
        if not self.decided_at and self.failed > self.allowed:
            self.decided_at = self.seen


def combine(study: Study, tasks: Sequence[StudyTask], outcomes: Sequence[TaskOutcome]) -> dict[str, float]:
    """A candidate's metrics from its tasks' outcomes (every task ran or was skipped; none of the [[task]] rows failed).

    Without a cohort: each run metric's worst over the tasks (as every task must pass), and feasible_fraction
    the share of the tasks whose run met every per-run constraint. With one: the worst over the [[task]] rows
    and the feasible anatomies (NaN when there is none), feasible_fraction over the anatomies, and each
    ``*_quantile`` over the feasible anatomies.
    """
    ran = [(t, o) for t, o in zip(tasks, outcomes, strict=True) if o.metrics]
    if not study.has_cohort:
        out = worst(o.metrics for _, o in ran)
        out[FEASIBLE_FRACTION.name] = sum(o.feasible for _, o in ran) / len(tasks)
        return out
    anatomies = [o for t, o in zip(tasks, outcomes, strict=True) if t.anatomy]
    feasible = [o for o in anatomies if o.feasible]
    pool = [o.metrics for t, o in ran if not t.anatomy or o.feasible]
    computed = ran[0][1].metrics.keys() if ran else {n for n, m in METRICS.items() if m.scope == "run" and not m.on_demand}
    out = worst(pool) if pool else dict.fromkeys(computed, math.nan)
    out[FEASIBLE_FRACTION.name] = len(feasible) / len(anatomies)
    for name in out.keys() - {FEASIBLE_FRACTION.name}:
        values = [o.metrics[name] for o in feasible]
        out[name + QUANTILE_SUFFIX] = worst_side_quantile(values, study.quantile, METRICS[name])
    return out
