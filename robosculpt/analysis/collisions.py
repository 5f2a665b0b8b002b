"""Arm-patient and self-collision distances along a run, with coal through Pinocchio (beyond section 7.2).

The patient (head ellipsoid, optional table) is :class:`~robosculpt.analysis.patient.PatientModel`.

Pair groups (every pair uses the URDF's collision geometry):

* ``arm_head``: every robot geometry except those of the body that carries the tool
  frame (RoBoSculpt's ``link7``, the tool, which enters the cavity) against the head;
  this includes the tool's supporting link and frame 6's housing (``link6``);
* ``arm_table``: every moving robot geometry against the table (when present);
* ``self``: geometries of bodies that are not adjacent in the kinematic tree (adjacent
  bodies share a joint and always touch; they are never reported; in a serial chain,
  links i and j with |i - j| >= 2), less the pairs that already touch at the robot's
  q_mid by construction, with its last joint at either limit (RoBoSculpt's tool
  retracted or extended; as MoveIt's "default" collisions): with a6 = d7 = 0, link 6
  has no length, so link 5's segment ends where the tool (link 7) starts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .. import schema
from .._validate import positive_int
from ..errors import InvalidInput
from ..model.robot import Robot
from .patient import DEFAULT_MARGIN, PatientModel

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

GROUPS = ("arm_head", "arm_table", "self")


def adjacent(parents: list[int], a: int, b: int) -> bool:
    """True when bodies of joints a and b are the same or joined by one joint (parent and child)."""
    return a == b or parents[a] == b or parents[b] == a


class CollisionScene:
    """The robot's collision geometry plus the patient, with the pair groups, in Pinocchio/coal.

    Args:
        robot: The robot (its URDF must carry collision geometry).
        patient: The :class:`PatientModel`, or None for self-collision only.
    """

    def __init__(self, robot: Robot, patient: PatientModel | None = None) -> None:
        import coal
        import pinocchio as pin

        self.robot = robot
        self.patient = patient
        self.margin = patient.margin if patient else DEFAULT_MARGIN
        gm = robot.geometry("collision")
        robot_ids = list(range(gm.ngeoms))
        self.names = [o.name for o in gm.geometryObjects]
        head = table = None
        if patient is not None:
            head = gm.addGeometryObject(
                pin.GeometryObject("head", 0, 0, pin.SE3(patient.rotation, patient.centre), coal.Ellipsoid(*patient.semi_axes))
            )
            if patient.table_centre is not None:
                table = gm.addGeometryObject(
                    pin.GeometryObject(
                        "table", 0, 0, pin.SE3(np.eye(3), patient.table_centre), coal.Box(*np.asarray(patient.table_size))
                    )
                )
        self.names = [o.name for o in gm.geometryObjects]
        groups: dict[str, list[int]] = {g: [] for g in GROUPS}
        pairs: list[tuple[int, int]] = []

        def add(group: str, a: int, b: int) -> None:
            groups[group].append(len(pairs))
            pairs.append((a, b))

        body = [gm.geometryObjects[i].parentJoint for i in robot_ids]
        parents = list(robot.model.parents)
        tool_body = robot.model.frames[robot.tool_id].parentJoint
        for i in robot_ids:
            if head is not None and body[i] != tool_body:  # not the body that carries the tool
                add("arm_head", i, head)
            if table is not None and body[i] != 0:  # the fixed base is mounted on the table
                add("arm_table", i, table)
        for a in robot_ids:
            for b in robot_ids:
                if b > a and not adjacent(parents, body[a], body[b]):
                    add("self", a, b)
        pairs, groups = self._drop_touching_at_mid(pin, robot, gm, pairs, groups)
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = pairs
        self.groups = {g: np.array(v, dtype=int) for g, v in groups.items()}
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        self._results = self.geom_data.distanceResults  # the same vector for the scene's life: fetched once
        self._pin = pin

    @staticmethod
    def _drop_touching_at_mid(
        pin: Any, robot: Robot, gm: Any, pairs: list[tuple[int, int]], groups: dict[str, list[int]]
    ) -> tuple[list[tuple[int, int]], dict[str, list[int]]]:
        probe = pin.GeometryModel()
        for o in gm.geometryObjects:
            probe.addGeometryObject(o)
        self_pairs = set(groups["self"])
        for k in self_pairs:
            probe.addCollisionPair(pin.CollisionPair(*pairs[k]))
        data = pin.GeometryData(probe)
        q = robot.q_mid
        touching = set()
        for last in (robot.limits.lower[-1], robot.limits.upper[-1]):  # the tool retracted and extended
            q[-1] = last
            pin.computeDistances(robot.model, robot.data, probe, data, q)
            touching |= {sorted(self_pairs)[i] for i, r in enumerate(data.distanceResults) if r.min_distance < 1e-6}
        keep = [k for k in range(len(pairs)) if k not in touching]
        remap = {old: new for new, old in enumerate(keep)}
        new_groups = {g: [remap[k] for k in v if k in remap] for g, v in groups.items()}
        return [pairs[k] for k in keep], new_groups

    def pair_names(self, k: int) -> tuple[str, str]:
        a, b = self.pairs[k]
        return self.names[a], self.names[b]

    def distances(self, q: Any) -> np.ndarray:
        """Signed distance (m) of every pair at q (negative: penetration), shape (pairs,)."""
        return self.distances_unchecked(self.robot.check_q(q))

    def distances_unchecked(self, q: np.ndarray) -> np.ndarray:
        """:meth:`distances` for a q already validated (loops over a checked trajectory)."""
        self._pin.computeDistances(self.robot.model, self.robot.data, self.geom_model, self.geom_data, q)
        return np.fromiter((r.min_distance for r in self._results), float, len(self.pairs))

    def witness(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Witness points (world, m) of pair k from the last distance computation."""
        r = self.geom_data.distanceResults[k]
        return np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2())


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
    return CollisionReport(t, mins, closest, wit, first, scene.margin, stride, cost, scene.patient)


def collision_violation(robot: Robot, result: IKResult, stride: int = 8) -> str | None:
    """None if the run keeps every distance above the margin, else the reason (for placement searches)."""
    rep = collision_report(robot, result, stride=stride)
    for summary in rep.summaries():
        if not summary.ok:
            return f"collision margin violated ({summary.group}, margin {rep.margin:g} m): {summary.describe('m')}"
    return None
