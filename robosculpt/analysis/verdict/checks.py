"""The checks of a run (:mod:`robosculpt.analysis.verdict`): the arm's distances, the task's clearances, the
simulated cut and the registration error, each a :class:`~robosculpt.analysis.verdict.check.Check` run or not."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ... import schema
from ...model.collision import GROUPS
from .check import Check, mm

if TYPE_CHECKING:
    from ...task.registration import RegistrationCheck
    from ..collisions import CollisionReport

__all__ = [
    "collision_checks",
    "task_checks",
    "cut_checks",
    "registration_checks",
    "OVERCUT_TOLERANCE",
    "PROBABILITY_SIGMAS",
    "NO_REGISTRATION_CHECK",
    "NO_CUT",
    "NO_CUT_MODEL",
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

#: Check names, in the order they are reported.
NAMES = {"arm_head": "arm-head", "arm_table": "arm-table", "self": "self"}
TASK_CHECKS = (
    (schema.CRITICAL_CLEARANCE, "critical structures", "burr and shaft surfaces beyond each structure's margin"),
    (schema.SHAFT_CLEARANCE, "shaft clearance", "the shaft's surface to the bone"),
    (schema.EDGE_CLEARANCE, "rim clearance", "where the tool axis crosses the opening plane, to the rim (d_cl)"),
)


def collision_checks(report: CollisionReport | None, no_patient: str) -> list[Check]:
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


def task_checks(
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
        f"{weakest.name} keeps its {mm(weakest.margin)} margin in {weakest.probability:.2%} of {check.draws} "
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
