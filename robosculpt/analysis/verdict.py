"""One verdict over every safety check of a run: ``safe``, ``unsafe`` (which margin, how much, when) or ``stopped``.

The checks: the arm's distances to the head, the table and itself along the run
(:class:`~robosculpt.analysis.collisions.CollisionReport`, above the patient's margin), and the
task's clearances over the part of the path the run reached: the critical structures (burr and
shaft surfaces beyond their margins, mesh tasks), the shaft's clearance from the bone (mesh tasks)
and the tool axis's clearance from the rim of the opening (d_cl of (4.15)). A check that could
not run is listed with the reason, never counted as passed: a verdict with the patient unchecked
is ``incomplete``, not ``safe``.

A mesh task's run is also judged by what it cuts, once its cut was simulated (``robosculpt simulate``,
``report``: a ``cut`` file's arrays): the overcut into the wall against a tolerance (an upper bound), the
shaft never cutting bone, and the removed bone's distance to each critical structure against its margin.
Without a simulated cut these are listed as not run (never passed by omission); a cone task has no cut model.

A task placed by ``[registration]`` is also judged by the registration error: the Monte Carlo probability
that the achieved burr path keeps each critical structure's margin (as given) when the image is re-registered
under fiducial noise (:func:`~robosculpt.analysis.registration.run_registration_check`). The verdict names the
weakest structure and its probability; the check fails (``unsafe``) when that probability lies below the
margins' stated confidence by more than :data:`PROBABILITY_SIGMAS` standard errors (the planner inflated the
margins for that confidence, so a lower sampled probability means the inflation did not cover the error).
A run with fiducials whose check did not run is ``incomplete`` ("registration check not run"), never ``safe``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..model.collision import GROUPS

if TYPE_CHECKING:
    from ..task.registration import RegistrationCheck
    from .collisions import CollisionReport

__all__ = [
    "Check",
    "Verdict",
    "judge",
    "judge_cut",
    "cut_checks",
    "registration_checks",
    "STATUSES",
    "OVERCUT_TOLERANCE",
    "PROBABILITY_SIGMAS",
    "NO_REGISTRATION_CHECK",
]

#: How many binomial standard errors below the confidence a sampled probability fails the registration check.
PROBABILITY_SIGMAS = 3.0
#: Why the registration check did not run on a run with fiducials.
NO_REGISTRATION_CHECK = "registration check not run (robosculpt report runs the Monte Carlo on the achieved path)"
#: The deepest overcut into the wall (m) a plan may make (issue 23: 0.1 mm).
OVERCUT_TOLERANCE = 1e-4
#: Why the cut's checks did not run on a mesh task's run.
NO_CUT = "no cut simulated (robosculpt simulate RUN.npz -o CUT.npz, or report without --no-cut)"
#: Why they do not run on a cone task (the thesis's words, kept).
NO_CUT_MODEL = "no over-cut model: the burr's centre stays in the eroded cavity by construction"

#: The verdicts: every check that ran kept its margin and the run completed; a margin was violated; the
#: run stopped early (margins kept); the patient was not checked.
STATUSES = ("safe", "unsafe", "stopped", "incomplete")
#: Check names, in the order they are reported.
NAMES = {"arm_head": "arm-head", "arm_table": "arm-table", "self": "self"}
TASK_CHECKS = (
    (schema.CRITICAL_CLEARANCE, "critical structures", "burr and shaft surfaces beyond each structure's margin"),
    (schema.SHAFT_CLEARANCE, "shaft clearance", "the shaft's surface to the bone"),
    (schema.EDGE_CLEARANCE, "rim clearance", "where the tool axis crosses the opening plane, to the rim (d_cl)"),
)


@dataclass(frozen=True)
class Check:
    """One safety check: its worst value against its limit, or why it did not run.

    Attributes:
        name: ``arm-head``, ``arm-table``, ``self``, ``critical structures``, ``shaft clearance``,
            ``rim clearance``; a cut's ``overcut``, ``shaft cutting`` and ``removed bone to <structure>``.
        ran: Whether it ran; ``reason`` says why not.
        value: The smallest distance or clearance (m); an upper-bound check's largest value (m); inf: no
            removed bone within reach of a structure.
        limit: The value it must stay at or above (m): the margin of a distance, 0 for a clearance; at or
            below when ``upper`` (the overcut's tolerance, the shaft's 0).
        time: When the value was smallest (largest when ``upper``) (s; path time for the task's clearances).
        first_violation: The first time (s) it crossed the limit, or None (a cut's checks: the time of the worst).
        detail: The pair (distances) or what is measured (clearances).
        upper: ``limit`` is an upper bound.
        worst_only: only the worst time is known (a cut's checks): ``first_violation`` is that time.
        goal: the unit (m, rad) of a goal, not a margin (a constrained run's tracking, :mod:`~.tracking`): missing
            it makes no run ``unsafe``, but the verdict's reason says so.
    """

    name: str
    ran: bool
    value: float | None = None
    limit: float | None = None
    time: float | None = None
    first_violation: float | None = None
    detail: str = ""
    reason: str = ""
    upper: bool = False
    worst_only: bool = False
    probability: bool = False
    goal: str = ""

    @property
    def ok(self) -> bool:
        return self.ran and self.first_violation is None

    @property
    def slack(self) -> float:
        """How far the value stays inside its limit (m; negative: beyond it)."""
        value, limit = self.value or 0.0, self.limit or 0.0
        return limit - value if self.upper else value - limit

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "ran": self.ran}
        if self.ran and self.probability:
            out |= {"ok": self.ok, "probability": self.value, "confidence": self.limit, "detail": self.detail}
        elif self.ran and self.goal:
            out |= {"ok": self.ok, "goal": True, "unit": self.goal, "value": self.value, "limit": self.limit, "time_s": self.time}
            out |= {"first_violation_s": self.first_violation, "detail": self.detail}
        elif self.ran:
            finite = self.value is None or bool(np.isfinite(self.value))
            out |= {
                "ok": self.ok,
                "value_m": self.value if finite else None,
                "limit_m": self.limit,
                "time_s": self.time,
                "first_violation_s": self.first_violation,
                "detail": self.detail,
            }
            if self.upper:
                out["upper_bound"] = True
        else:
            out["reason"] = self.reason
        return out


@dataclass(frozen=True)
class Verdict:
    """The verdict (one of :data:`STATUSES`), its one-line reason, and every check, run or not."""

    status: str
    reason: str
    checks: tuple[Check, ...]

    @property
    def not_run(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.ran)

    def line(self) -> str:
        """``<status>: <reason>``, the first line of a report."""
        return f"{self.status}: {self.reason}"

    def summary(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "reason": self.reason,
            "checks": [c.summary() for c in self.checks if c.ran],
            "not_run": [{"name": c.name, "reason": c.reason} for c in self.not_run],
        }


def _mm(x: float) -> str:
    return f"{x * 1e3:.3g} mm"


def _collision_checks(report: CollisionReport | None, no_patient: str) -> list[Check]:
    out = []
    for g in GROUPS:
        name = NAMES[g]
        if report is None:
            out.append(Check(name, False, reason="the collision check did not run (--no-collisions)"))
            continue
        d = report.min_distance[g]
        if not np.isfinite(d).any():
            if g == "self":
                why = "the robot has no pair of non-adjacent links with collision geometry"
            elif report.patient is None:
                why = no_patient
            else:
                why = "the patient has no table ([patient] table = false)"
            out.append(Check(name, False, reason=why))
            continue
        k = int(np.argmin(d))
        a, b = report.closest_pair[g]
        out.append(Check(name, True, float(d[k]), report.margin, float(report.t[k]), report.first_violation[g], f"{a} - {b}"))
    return out


def _task_checks(
    task: Mapping[str, Any] | None, reached: float | None, cut: Mapping[str, Any] | None, tolerance: float
) -> list[Check]:
    out = []
    for key, name, what in TASK_CHECKS:
        if task is None or key not in task:
            why = "not a mesh task" if key != schema.EDGE_CLEARANCE else "the file records no task"
            if key == schema.CRITICAL_CLEARANCE and task is not None and schema.LAYER in task:
                why = "the task names no critical structure"
            out.append(Check(name, False, reason=why))
            continue
        values = np.asarray(task[key], dtype=float)
        t = np.asarray(task[schema.T], dtype=float)
        keep = t <= reached + 1e-12 if reached is not None else np.ones(len(t), dtype=bool)
        keep[0] = True
        values, t = values[keep], t[keep]
        if not np.isfinite(values).any():
            out.append(Check(name, False, reason="the task names no critical structure"))
            continue
        k = int(np.argmin(values))
        bad = np.flatnonzero(values < 0.0)
        first = float(t[bad[0]]) if bad.size else None
        out.append(Check(name, True, float(values[k]), 0.0, float(t[k]), first, what))
    mesh = cut is not None or (task is not None and schema.LAYER in task)
    return out + (cut_checks(cut, tolerance) if mesh else [Check("overcut", False, reason=NO_CUT_MODEL)])


def _when(t: Any) -> float | None:
    t = float(t)
    return t if np.isfinite(t) else None


def cut_checks(cut: Mapping[str, Any] | None, tolerance: float = OVERCUT_TOLERANCE) -> list[Check]:
    """The checks of a simulated cut (a ``cut`` file's arrays): the overcut at most ``tolerance`` (m) deep, the
    shaft never cutting bone, and the removed bone beyond each critical structure's margin; not run without one."""
    if cut is None:
        return [Check(name, False, reason=NO_CUT) for name in ("overcut", "shaft cutting", "removed bone to critical structures")]
    g = float(cut[schema.MAX_OVERCUT])
    point = ", ".join(f"{1e3 * v:.2f}" for v in np.asarray(cut[schema.MAX_OVERCUT_POINT], dtype=float))
    when = _when(cut[schema.MAX_OVERCUT_TIME])
    out = [
        Check(
            "overcut",
            True,
            g,
            float(tolerance),
            when,
            when if g > tolerance else None,
            f"{float(cut[schema.OVERCUT_VOLUME]) * 1e9:.3g} mm^3 removed outside the cavity, deepest at ({point}) mm",
            upper=True,
            worst_only=True,
        )
    ]
    depth, volume = float(cut[schema.MAX_SHAFT_DEPTH]), float(cut[schema.SHAFT_CUT_VOLUME])
    first = _when(cut[schema.SHAFT_FIRST_TIME])
    cuts = depth > 0.0 or volume > 0.0
    detail = f"the shaft's capsule in bone outside the cavity, {volume * 1e9:.3g} mm^3"
    out.append(
        Check("shaft cutting", True, depth, 0.0, first, (first or 0.0) if cuts else None, detail, upper=True, worst_only=True)
    )
    names = [str(n) for n in np.asarray(cut[schema.CRITICAL_NAMES]).ravel()]
    if not names:
        out.append(Check("removed bone to critical structures", False, reason="the task names no critical structure"))
    margins = np.asarray(cut[schema.CRITICAL_MARGINS], dtype=float).ravel()
    distances = np.asarray(cut[schema.MIN_CRITICAL_DISTANCE], dtype=float).ravel()
    times = np.asarray(cut[schema.MIN_CRITICAL_TIME], dtype=float).ravel()
    for name, margin, d, t in zip(names, margins, distances, times, strict=True):
        at = _when(t)
        detail = "the least distance of the removed bone"
        out.append(
            Check(
                f"removed bone to {name}", True, float(d), float(margin), at, at if d < margin else None, detail, worst_only=True
            )
        )
    return out


def registration_checks(check: RegistrationCheck | None, recorded: bool) -> list[Check]:
    """The registration's check: the weakest structure's probability of keeping its margin (module docstring);
    not run when the run has fiducials (``recorded``) but no ``check``; nothing without fiducials."""
    if check is None:
        return [Check("registration", False, reason=NO_REGISTRATION_CHECK)] if recorded else []
    weakest = check.weakest
    confidence = check.record.confidence
    if weakest is None:
        return [Check("registration", True, 1.0, confidence, detail="no critical structure", probability=True)]
    low = weakest.probability < confidence - PROBABILITY_SIGMAS * max(weakest.stderr, 1.0 / check.draws)
    detail = (
        f"{weakest.name} keeps its {_mm(weakest.margin)} margin in {weakest.probability:.2%} of {check.draws} "
        f"re-registrations (+/- {weakest.stderr:.2%}), the weakest structure; margins inflated for {confidence:g}"
    )
    return [
        Check(
            f"registration ({weakest.name})",
            True,
            weakest.probability,
            confidence,
            first_violation=0.0 if low else None,
            detail=detail,
            probability=True,
        )
    ]


def _unsafe(bad: list[Check]) -> str:
    parts = []
    for c in bad:
        if c.probability:
            parts.append(f"{c.name}: {c.detail}, below the confidence")
            continue
        if c.worst_only:
            bound = "tolerance" if c.upper else "margin"
            limit = f"the {_mm(c.limit or 0.0)} {bound}" if c.limit else "0"
            at = f", at t = {c.first_violation:.6g} s" if c.first_violation is not None else ""
            side = "above" if c.upper else "below"
            parts.append(f"{c.name} {_mm(c.value or 0.0)} ({c.detail}), {_mm(-c.slack)} {side} {limit}{at}")
            continue
        limit = f"the {_mm(c.limit or 0.0)} margin" if c.limit else "0"
        parts.append(
            f"{c.name} {_mm(c.value or 0.0)} ({c.detail}), {_mm(-c.slack)} below {limit}, first at t = "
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
    return f"closest: {worst.name} {_mm(worst.value or 0.0)}{at} ({bound} {_mm(worst.limit or 0.0)})"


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
    tasks = _task_checks(task, reached, cut, overcut_tolerance) + registration_checks(registration, recorded)
    checks = tuple(_collision_checks(collisions, no_patient) + tasks + list(tracking))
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
