"""One verdict over every safety check of a run: ``safe``, ``unsafe`` (which margin, how much, when) or ``stopped``.

The checks: the arm's distances to the head, the table and itself along the run
(:class:`~robosculpt.analysis.collisions.CollisionReport`, above the patient's margin), and the
task's clearances over the part of the path the run reached: the critical structures (burr and
shaft surfaces beyond their margins, mesh tasks), the shaft's clearance from the bone (mesh tasks)
and the tool axis's clearance from the rim of the opening (d_cl of (4.15)). A check that could
not run is listed with the reason, never counted as passed: a verdict with the patient unchecked
is ``incomplete``, not ``safe``. No over-cut model exists (the burr's centre is kept inside the
cavity eroded by its ball by construction), so ``overcut`` is always listed as not run.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..model.collision import GROUPS

if TYPE_CHECKING:
    from .collisions import CollisionReport

__all__ = ["Check", "Verdict", "judge", "STATUSES"]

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
            ``rim clearance`` or ``overcut``.
        ran: Whether it ran; ``reason`` says why not.
        value: The smallest distance or clearance (m).
        limit: The value it must stay at or above (m): the margin of a distance, 0 for a clearance.
        time: When the value was smallest (s; path time for the task's clearances).
        first_violation: The first time (s) it fell below the limit, or None.
        detail: The pair (distances) or what is measured (clearances).
    """

    name: str
    ran: bool
    value: float | None = None
    limit: float | None = None
    time: float | None = None
    first_violation: float | None = None
    detail: str = ""
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.ran and self.first_violation is None

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "ran": self.ran}
        if self.ran:
            out |= {
                "ok": self.ok,
                "value_m": self.value,
                "limit_m": self.limit,
                "time_s": self.time,
                "first_violation_s": self.first_violation,
                "detail": self.detail,
            }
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


def _task_checks(task: Mapping[str, Any] | None, reached: float | None) -> list[Check]:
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
    out.append(Check("overcut", False, reason="no over-cut model: the burr's centre stays in the eroded cavity by construction"))
    return out


def judge(
    collisions: CollisionReport | None,
    task: Mapping[str, Any] | None = None,
    *,
    reached: float | None = None,
    stopped: str | None = None,
    no_patient: str = "no patient was placed",
) -> Verdict:
    """The verdict of a run.

    Args:
        collisions: The distances along the run (None: not computed).
        task: The task's arrays (``t`` and the clearances), or None.
        reached: The last path time (s) the run reached: the task's clearances count up to it.
        stopped: Why the run stopped early, or None.
        no_patient: Why there is no patient, when ``collisions`` has none.
    """
    checks = tuple(_collision_checks(collisions, no_patient) + _task_checks(task, reached))
    bad = [c for c in checks if c.ran and not c.ok]
    if bad:
        parts = []
        for c in bad:
            below = (c.limit or 0.0) - (c.value or 0.0)
            limit = f"the {_mm(c.limit or 0.0)} margin" if c.limit else "0"
            parts.append(
                f"{c.name} {_mm(c.value or 0.0)} ({c.detail}), {_mm(below)} below {limit}, first at t = "
                f"{c.first_violation:.6g} s, worst at t = {c.time:.6g} s"
            )
        return Verdict("unsafe", "; ".join(parts), checks)
    if stopped is not None:
        return Verdict("stopped", stopped, checks)
    head = next(c for c in checks if c.name == "arm-head")
    if not head.ran:
        ran = ", ".join(c.name for c in checks if c.ran) or "nothing"
        return Verdict("incomplete", f"the patient was not checked ({head.reason}); checked: {ran}", checks)
    worst = min((c for c in checks if c.ran and c.limit), key=lambda c: (c.value or 0.0) - (c.limit or 0.0))
    return Verdict(
        "safe",
        f"every check that ran kept its margin; closest: {worst.name} {_mm(worst.value or 0.0)} at t = {worst.time:.6g} s "
        f"(margin {_mm(worst.limit or 0.0)})",
        checks,
    )
