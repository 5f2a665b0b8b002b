"""Distances along a run (beyond section 7.2): the collision report of a joint trajectory, per pair group.

The scene (the robot's geometry, the patient, the pair groups) is
:class:`robosculpt.model.CollisionScene`; the patient is :class:`robosculpt.task.PatientModel`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .. import schema
from .._validate import instance_of, positive_int
from ..errors import InvalidInput
from ..model.collision import GROUPS, CollisionScene, adjacent
from ..model.robot import Robot
from ..task.patient import PatientModel

if TYPE_CHECKING:
    from ..ik.result import IKResult

__all__ = [
    "CollisionScene",
    "CollisionReport",
    "GroupSummary",
    "collision_report",
    "collision_violation",
    "distances_along",
    "GROUPS",
    "adjacent",
]


@dataclass(frozen=True)
class CollisionReport:
    """Distances along a run, every ``stride``-th sample.

    Attributes:
        t: times (s) of the checked samples, (M,).
        min_distance: per group, minimum distance (m) at each checked sample, (M,) (inf if the group is empty).
        closest_pair: per group, names of the pair at the group's overall minimum.
        witness: per group, the witness points (2, 3) at that minimum.
        first_violation: per group, first time (s) a distance fell below the margin, or None.
        margin: safety margin (m); stride: checked every stride-th sample; seconds_per_config: cost.
        patient: the patient model the distances were measured to (recorded in the run file).
    """

    t: np.ndarray
    min_distance: dict
    closest_pair: dict
    witness: dict
    first_violation: dict
    margin: float
    stride: int
    seconds_per_config: float
    patient: PatientModel | None = None

    @property
    def ok(self) -> bool:
        return all(v is None for v in self.first_violation.values())

    def arrays(self) -> dict[str, np.ndarray]:
        """The collision arrays of a run file (:mod:`robosculpt.schema`)."""
        out = {schema.COLLISION_T: self.t}
        for g in GROUPS:
            out[schema.min_distance(g)] = self.min_distance[g]
        out[schema.COLLISION_MARGIN] = np.array(self.margin)
        if self.patient is not None:
            out.update(self.patient.arrays())
        return out

    def summaries(self) -> list[GroupSummary]:
        """One :class:`GroupSummary` per pair group that has pairs, in :data:`GROUPS` order."""
        out = []
        for g in GROUPS:
            d = self.min_distance[g]
            if not np.isfinite(d).any():
                continue
            k = int(np.argmin(d))
            out.append(GroupSummary(g, float(d[k]), float(self.t[k]), self.closest_pair[g], self.first_violation[g]))
        return out


class GroupSummary(NamedTuple):
    """A pair group's closest approach along a run: distance (m), time (s), pair, first violation (s or None)."""

    group: str
    distance: float
    time: float
    pair: tuple[str, str]
    first_violation: float | None

    @property
    def ok(self) -> bool:
        return self.first_violation is None

    def describe(self, unit: str = "m") -> str:
        """The one wording of a group's summary, in m (``.4g``) or mm (``.2f``), for every table and message."""
        if unit not in ("m", "mm"):
            raise InvalidInput("unknown unit", field="unit", value=unit, expected="'m' or 'mm'")
        d = f"{self.distance: .4g} m" if unit == "m" else f"{self.distance * 1e3:.2f} mm"
        state = "ok" if self.first_violation is None else f"VIOLATED, first at t = {self.first_violation:.6g} s"
        a, b = self.pair
        return f"{d} at t = {self.time:.4g} s ({a} - {b}); {state}"


def collision_report(
    robot: Robot,
    result: IKResult,
    patient: dict[str, Any] | None = None,
    stride: int = 8,
    scene: CollisionScene | None = None,
) -> CollisionReport:
    """Distances of every pair group along an IK result (every ``stride``-th sample, and the last)."""
    from ..ik.result import IKResult

    instance_of(robot, Robot, "robot", "a Robot")
    instance_of(result, IKResult, "result", "an IKResult (robosculpt.ik.solve)")
    if scene is None:
        task = result.task
        scene = CollisionScene(robot, PatientModel.for_cone(task.cone, patient or task.spec.patient))
    return distances_along(scene, result.t, result.q, stride)


def distances_along(scene: CollisionScene, t: np.ndarray, q: np.ndarray, stride: int = 8) -> CollisionReport:
    """Distances of every pair group along a joint trajectory q (N, 7) at times t (N,)."""
    import time

    stride = positive_int(stride, "stride")
    n = q.shape[0]
    idx = np.unique(np.r_[np.arange(0, n, stride), n - 1]) if n else np.zeros(0, int)
    m = idx.shape[0]
    mins = {g: np.full(m, np.inf) for g in GROUPS}
    best: dict[str, tuple[float, int, Any]] = {g: (np.inf, -1, None) for g in GROUPS}
    t0 = time.perf_counter()
    for row, k in enumerate(idx):
        d = scene.distances_unchecked(q[k])
        for g in GROUPS:
            sel = scene.groups[g]
            if sel.size:
                j = int(sel[int(np.argmin(d[sel]))])
                mins[g][row] = d[j]
                if d[j] < best[g][0]:
                    best[g] = (d[j], j, scene.witness(j))
    cost = (time.perf_counter() - t0) / max(m, 1)
    t = t[idx]
    closest = {g: scene.pair_names(best[g][1]) if best[g][1] >= 0 else ("", "") for g in GROUPS}
    wit = {g: (np.array(best[g][2]) if best[g][2] is not None else np.zeros((2, 3))) for g in GROUPS}
    first = {}
    for g in GROUPS:
        bad = np.flatnonzero(mins[g] < scene.margin)
        first[g] = float(t[bad[0]]) if bad.size else None
    patient = scene.patient if isinstance(scene.patient, PatientModel) else None
    return CollisionReport(t, mins, closest, wit, first, scene.margin, stride, cost, patient)


def collision_violation(robot: Robot, result: IKResult, stride: int = 8) -> str | None:
    """None if the run keeps every distance above the margin, else the reason (for placement searches)."""
    rep = collision_report(robot, result, stride=stride)
    for summary in rep.summaries():
        if not summary.ok:
            return f"collision margin violated ({summary.group}, margin {rep.margin:g} m): {summary.describe('m')}"
    return None
