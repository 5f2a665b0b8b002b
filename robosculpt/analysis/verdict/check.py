"""A safety check of a run and the verdict over its checks (:mod:`robosculpt.analysis.verdict`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Check", "Verdict", "STATUSES", "mm"]

#: The verdicts: every check that ran kept its margin and the run completed; a margin was violated; the
#: run stopped early (margins kept); the patient was not checked.
STATUSES = ("safe", "unsafe", "stopped", "incomplete")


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


def mm(x: float) -> str:
    """A length (m) as the verdicts print it: ``<3 significant digits> mm``."""
    return f"{x * 1e3:.3g} mm"
