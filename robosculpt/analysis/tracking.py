"""The constrained run's tracking goal as verdict checks: the tool tip within 1e-5 m, the tool axis within 1e-4 rad.

The constrained formulation trades none of its safety for tracking, so a run can keep every margin
and still leave its path (a rate too low for the gains, an option that does not do what it says).
Such a run is not ``safe`` and silent: :func:`tracking_checks` gives two goal checks
(:attr:`~robosculpt.analysis.verdict.Check.goal`), and :func:`judge_run` is
:func:`~robosculpt.analysis.verdict.judge` with them: listed among the checks, never deciding the
status (a goal is not a margin), and a missed one named at the end of the verdict's reason. A
thesis-mode run (the augmented formulation) is judged as the thesis judged it, by its margins only:
it gets no goal checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import schema
from .verdict import Check, Verdict, judge

__all__ = ["TIP_GOAL", "AXIS_GOAL", "tracking_checks", "judge_run"]

#: The largest tool-tip error (m) of a constrained run that meets its goal (issue 25).
TIP_GOAL = 1e-5
#: The largest tool-axis error (rad) of a constrained run that meets its goal (issue 25).
AXIS_GOAL = 1e-4


def _check(name: str, values: np.ndarray, t: np.ndarray, goal: float, unit: str, detail: str) -> Check:
    k = int(np.argmax(values))
    over = np.flatnonzero(values > goal)
    first = float(t[over[0]]) if over.size else None
    return Check(name, True, float(values[k]), goal, float(t[k]), first, detail, upper=True, goal=unit)


def tracking_checks(run: Mapping[str, Any], rows: str = "full") -> list[Check]:
    """The goal checks of a run file's arrays: none unless the constrained formulation ran it.

    Args:
        run: The run's arrays (``integrator``, ``t``, ``err_pos``, ``err_axis``).
        rows: The run's task rows (:data:`~robosculpt.ik.ROWS`): ``position`` frees the axis (no axis goal).

    Returns:
        ``tip tracking`` (max |e_p| against :data:`TIP_GOAL`) and ``axis tracking`` (max tool-axis angle
        against :data:`AXIS_GOAL`), or [] for a run of the augmented formulation.
    """
    if schema.INTEGRATOR not in run or str(run[schema.INTEGRATOR]) != "constrained":
        return []
    t = np.asarray(run[schema.T], dtype=float)
    tip = np.linalg.norm(np.asarray(run[schema.ERR_POS], dtype=float), axis=1)
    out = [_check("tip tracking", tip, t, TIP_GOAL, "m", "|p_d - p|, the tool tip's distance to its desired position")]
    if schema.ERR_AXIS in run and rows != "position":
        axis = np.abs(np.asarray(run[schema.ERR_AXIS], dtype=float))
        out.append(_check("axis tracking", axis, t, AXIS_GOAL, "rad", "the angle between the tool axis and its desired axis"))
    return out


def judge_run(run: Mapping[str, Any], *args: Any, rows: str = "full", **kwargs: Any) -> Verdict:
    """:func:`~robosculpt.analysis.verdict.judge` (``args``, ``kwargs``) with the goal checks of the run's arrays
    (:func:`tracking_checks` of ``run`` and ``rows``); a missed goal is named at the end of the reason."""
    verdict = judge(*args, tracking=tracking_checks(run, rows), **kwargs)
    missed = [c for c in verdict.checks if c.goal and c.ran and not c.ok]
    if not missed:
        return verdict
    what = "; ".join(
        f"{c.name} {c.value:.3g} {c.goal} above the goal {c.limit:g} {c.goal}, first at t = {c.first_violation:.6g} s"
        for c in missed
    )
    return Verdict(verdict.status, f"{verdict.reason}; TRACKING GOAL MISSED: {what}", verdict.checks)
