"""The verdict of a run, or of a simulated cut alone, from its checks (:mod:`robosculpt.analysis.verdict`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ... import schema
from .check import Check, Verdict, mm
from .checks import OVERCUT_TOLERANCE, collision_checks, cut_checks, registration_checks, task_checks

if TYPE_CHECKING:
    from ...task.registration import RegistrationCheck
    from ..collisions import CollisionReport

__all__ = ["judge", "judge_cut"]


def _unsafe(bad: list[Check]) -> str:
    parts = []
    for c in bad:
        if c.probability:
            parts.append(f"{c.name}: {c.detail}, below the confidence")
            continue
        if c.worst_only:
            bound = "tolerance" if c.upper else "margin"
            limit = f"the {mm(c.limit or 0.0)} {bound}" if c.limit else "0"
            at = f", at t = {c.first_violation:.6g} s" if c.first_violation is not None else ""
            side = "above" if c.upper else "below"
            parts.append(f"{c.name} {mm(c.value or 0.0)} ({c.detail}), {mm(-c.slack)} {side} {limit}{at}")
            continue
        limit = f"the {mm(c.limit or 0.0)} margin" if c.limit else "0"
        parts.append(
            f"{c.name} {mm(c.value or 0.0)} ({c.detail}), {mm(-c.slack)} below {limit}, first at t = "
            f"{c.first_violation:.6g} s, worst at t = {c.time:.6g} s"
        )
    return "; ".join(parts)


def judge_cut(cut: Mapping[str, Any], tolerance: float = OVERCUT_TOLERANCE, stopped: str | None = None) -> Verdict:
    """The verdict of a simulated cut alone (``robosculpt simulate``): ``unsafe`` when a cut check failed,
    ``stopped`` when the run it simulated stopped early, else ``safe`` (for the cut: the arm's distances are
    ``robosculpt collisions``' verdict)."""
    checks = tuple(cut_checks(cut, tolerance))
    bad = [c for c in checks if c.ran and not c.ok]
    if bad:
        return Verdict("unsafe", _unsafe(bad), checks)
    if stopped is not None:
        return Verdict("stopped", stopped, checks)
    return Verdict(
        "safe", "the cut kept every limit; " + _closest(checks) + " (the arm's distances: robosculpt collisions)", checks
    )


def _closest(checks: tuple[Check, ...]) -> str:
    """``closest: <check> <value> at t = <time> s (margin|tolerance <limit>)``."""
    held = [c for c in checks if c.ran and c.limit and not c.probability and not c.goal and np.isfinite(c.slack)]
    if not held:
        return "nothing came near its limit"
    worst = min(held, key=lambda c: c.slack)
    at = f" at t = {worst.time:.6g} s" if worst.time is not None else ""
    bound = "tolerance" if worst.upper else "margin"
    return f"closest: {worst.name} {mm(worst.value or 0.0)}{at} ({bound} {mm(worst.limit or 0.0)})"


def judge(
    collisions: CollisionReport | None,
    task: Mapping[str, Any] | None = None,
    *,
    reached: float | None = None,
    stopped: str | None = None,
    no_patient: str = "no patient was placed",
    cut: Mapping[str, Any] | None = None,
    overcut_tolerance: float = OVERCUT_TOLERANCE,
    registration: RegistrationCheck | None = None,
    tracking: Sequence[Check] = (),
) -> Verdict:
    """The verdict of a run.

    Args:
        collisions: The distances along the run (None: not computed).
        task: The task's arrays (``t`` and the clearances), or None.
        reached: The last path time (s) the run reached: the task's clearances count up to it.
        stopped: Why the run stopped early, or None.
        no_patient: Why there is no patient, when ``collisions`` has none.
        cut: The simulated cut of a mesh task's run (a ``cut`` file's arrays), or None (its checks not run).
        overcut_tolerance: The deepest overcut allowed (m).
        registration: The registration's Monte Carlo check of the achieved path, or None (not run: a run whose
            ``task`` records fiducials is then ``incomplete``).
        tracking: Goal checks (:func:`~robosculpt.analysis.tracking.judge_run` names a missed one in the reason).
    """
    recorded = task is not None and schema.REGISTRATION_IMAGE_POINTS in task
    tasks = task_checks(task, reached, cut, overcut_tolerance) + registration_checks(registration, recorded)
    checks = tuple(collision_checks(collisions, no_patient) + tasks + list(tracking))
    bad = [c for c in checks if c.ran and not c.ok and not c.goal]
    if bad:
        return Verdict("unsafe", _unsafe(bad), checks)
    if stopped is not None:
        return Verdict("stopped", stopped, checks)
    head = next(c for c in checks if c.name == "arm-head")
    if not head.ran:
        ran = ", ".join(c.name for c in checks if c.ran) or "nothing"
        return Verdict("incomplete", f"the patient was not checked ({head.reason}); checked: {ran}", checks)
    reg = next((c for c in checks if c.name.startswith("registration")), None)
    if reg is not None and not reg.ran:
        return Verdict("incomplete", f"{reg.reason}; every other check that ran kept its margin; " + _closest(checks), checks)
    tail = f"; registration: {reg.detail}" if reg is not None else ""
    return Verdict("safe", "every check that ran kept its margin; " + _closest(checks) + tail, checks)
