"""The robot's collision scene: its URDF geometry, the static obstacles around it, the pair groups (coal).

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

The obstacles come from an :class:`Environment`, such as the patient model of a task.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .._validate import instance_of
from ..errors import InvalidInput
from .convex_distance import EXACT, convex_distance, shape_code
from .field_distance import SHAPE_KINDS, DistanceField, shape_distances
from .robot import Robot

__all__ = [
    "CollisionScene",
    "FieldPairs",
    "ShapeTable",
    "PAIR_MODES",
    "Obstacle",
    "Environment",
    "GROUPS",
    "DEFAULT_MARGIN",
    "adjacent",
]

#: Safety margin (m) below which a distance is a violation, unless the environment says otherwise.
DEFAULT_MARGIN = 0.005

GROUPS = ("arm_head", "arm_table", "self")
#: How a pair's distance is measured: both shapes convex (GJK), a robot shape against a field, or by coal.
PAIR_MODES = {"convex": 0, "field": 1, "coal": 2}


def adjacent(parents: list[int], a: int, b: int) -> bool:
    """True when bodies of joints a and b are the same or joined by one joint (parent and child)."""
    return a == b or parents[a] == b or parents[b] == a


class Obstacle(NamedTuple):
    """A static obstacle in the world: its name, the pair group it joins, its pose (4x4) and shape.

    ``shape`` is ``"ellipsoid"`` (``size``: the semi-axes, m), ``"box"`` (``size``: the side lengths, m) or
    ``"field"``: a non-convex obstacle given by its signed-distance field (``field``, placed in the world by its
    own rotation and translation; :mod:`robosculpt.model.field_distance`), whose pairs are measured by the field
    instead of coal (``pose`` and ``size`` unused).
    """

    name: str
    group: str
    pose: np.ndarray
    shape: str
    size: np.ndarray
    field: DistanceField | None = None


class Environment(Protocol):
    """What surrounds the robot (e.g. :class:`robosculpt.task.PatientModel`): obstacles and a safety margin (m)."""

    @property
    def margin(self) -> float: ...

    def obstacles(self) -> list[Obstacle]: ...


def _coal_shape(obstacle: Obstacle) -> Any:
    import coal

    size = [float(v) for v in obstacle.size]
    if obstacle.shape == "field":  # measured by its field (FieldPairs): a point stands for it in the geometry model
        return coal.Sphere(1e-9)
    if obstacle.shape == "ellipsoid":
        return coal.Ellipsoid(*size)
    if obstacle.shape == "box":
        return coal.Box(*size)
    raise InvalidInput("unknown obstacle shape", field=obstacle.name, value=obstacle.shape, expected="ellipsoid, box or field")


class CollisionScene:
    """The robot's collision geometry plus its environment, with the pair groups, in Pinocchio/coal.

    Args:
        robot: The robot (its URDF must carry collision geometry).
        patient: The environment (obstacles and margin, e.g. the patient model), or None for
            self-collision only (margin :data:`DEFAULT_MARGIN`).
    """

    def __init__(self, robot: Robot, patient: Environment | None = None) -> None:
        import pinocchio as pin

        self.robot = instance_of(robot, Robot, "robot", "a Robot")
        self.patient = patient
        self.margin = patient.margin if patient else DEFAULT_MARGIN
        gm = robot.geometry("collision")
        robot_ids = list(range(gm.ngeoms))
        found: dict[str, int] = {}
        fields: dict[int, DistanceField] = {}
        for obstacle in patient.obstacles() if patient is not None else []:
            placement = pin.SE3(np.asarray(obstacle.pose[:3, :3]), np.asarray(obstacle.pose[:3, 3]))
            found[obstacle.group] = gm.addGeometryObject(
                pin.GeometryObject(obstacle.name, 0, 0, placement, _coal_shape(obstacle))
            )
            if obstacle.shape == "field":
                if obstacle.field is None:
                    raise InvalidInput("a field obstacle needs its distance field", field=obstacle.name)
                fields[found[obstacle.group]] = obstacle.field
        head, table = found.get("arm_head"), found.get("arm_table")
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
        #: per pair, its index among coal's collision pairs, or -1 for a pair measured by an obstacle's field
        self._coal = np.full(len(pairs), -1, dtype=np.int64)
        for k, (a, b) in enumerate(pairs):
            if b not in fields:
                self._coal[k] = len(gm.collisionPairs)
                gm.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = pairs
        self.groups = {g: np.array(v, dtype=int) for g, v in groups.items()}
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        self._results = self.geom_data.distanceResults  # the same vector for the scene's life: fetched once
        self._pin = pin
        self.shapes = ShapeTable.of(gm)
        self._fields = FieldPairs(gm, pairs, fields, self.shapes) if fields else None
        self._field_of = fields
        #: per pair, how :meth:`pair_distance` measures it (:data:`PAIR_MODES`)
        self.pair_mode = np.array([self._mode_of(a, b, fields) for a, b in pairs], dtype=np.int64)
        self._gjk = np.zeros(10)

    def _mode_of(self, a: int, b: int, fields: dict[int, DistanceField]) -> int:
        if b in fields:
            return PAIR_MODES["field"]
        convex = self.shapes.kind[a] >= 0 and self.shapes.kind[b] >= 0
        return PAIR_MODES["convex"] if convex else PAIR_MODES["coal"]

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

    @property
    def coal_pairs(self) -> np.ndarray:
        """Per pair, its index among the geometry model's collision pairs (coal), or -1 for a pair measured by
        an obstacle's distance field."""
        return self._coal

    def field_obstacles(self) -> dict[int, DistanceField]:
        """The obstacles measured by their distance fields: geometry index -> field."""
        return dict(self._field_of)

    def pair_names(self, k: int) -> tuple[str, str]:
        a, b = self.pairs[k]
        return self.names[a], self.names[b]

    def distances(self, q: ArrayLike) -> np.ndarray:
        """Signed distance (m) of every pair at q (negative: penetration), shape (pairs,)."""
        return self.distances_unchecked(self.robot.check_q(q))

    def distances_unchecked(self, q: np.ndarray) -> np.ndarray:
        """:meth:`distances` for a q already validated (loops over a checked trajectory)."""
        pin = self._pin
        if self._fields is None:
            pin.computeDistances(self.robot.model, self.robot.data, self.geom_model, self.geom_data, q)
            return np.fromiter((r.min_distance for r in self._results), float, len(self.pairs))
        out = np.empty(len(self.pairs))
        if len(self.geom_model.collisionPairs):
            pin.computeDistances(self.robot.model, self.robot.data, self.geom_model, self.geom_data, q)
            coal = self._coal >= 0
            out[coal] = np.fromiter((r.min_distance for r in self._results), float, int(coal.sum()))
        else:
            pin.updateGeometryPlacements(self.robot.model, self.robot.data, self.geom_model, self.geom_data, q)
        out[self._fields.pairs] = self._fields.compute(self.geom_data)
        return out

    def pair_distance(self, k: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Pair k's signed distance (m), witness points (world, m) and normal (from its first geometry to its
        second), at the geometry placements last updated (``updateGeometryPlacements``): two convex shapes by GJK
        (:mod:`robosculpt.model.convex_distance`, exact to 1e-12 m; coal's EPA where they penetrate), a field
        pair by its field, any other by coal."""
        j = int(self._coal[k])
        if self.pair_mode[k] == PAIR_MODES["convex"]:
            a, b = self.pairs[k]
            placements, sh, out = self.geom_data.oMg, self.shapes, self._gjk
            Ma, Mb = placements[a], placements[b]
            guess = np.zeros(3)
            if (
                convex_distance(
                    sh.kind[a],
                    sh.size[a],
                    Ma.rotation,
                    Ma.translation,
                    sh.kind[b],
                    sh.size[b],
                    Mb.rotation,
                    Mb.translation,
                    out,
                    guess,
                )
                == EXACT
            ):
                return float(out[0]), out[1:4].copy(), out[4:7].copy(), out[7:10].copy()
        if j >= 0:
            self._pin.computeDistance(self.geom_model, self.geom_data, j)
            res = self.geom_data.distanceResults[j]
            p1, p2 = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
            return float(res.min_distance), p1, p2, np.array(res.normal)
        assert self._fields is not None
        return self._fields.one(self.geom_data, k)

    def witness(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Witness points (world, m) of pair k from the last distance computation."""
        j = int(self._coal[k])
        if j < 0:
            assert self._fields is not None
            return self._fields.witness(k)
        r = self.geom_data.distanceResults[j]
        return np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2())


class ShapeTable(NamedTuple):
    """Per geometry of a geometry model: its :data:`~robosculpt.model.convex_distance.KINDS` code (-1: not one GJK
    takes), size, parent joint and placement on that joint (rotation row-major, then translation), for compiled
    code."""

    kind: np.ndarray
    size: np.ndarray
    joint: np.ndarray
    placement: np.ndarray

    @classmethod
    def of(cls, gm: Any) -> ShapeTable:
        ng = gm.ngeoms
        kind, size = np.full(ng, -1, dtype=np.int64), np.zeros((ng, 3))
        joint, placement = np.zeros(ng, dtype=np.int64), np.zeros((ng, 12))
        for g, obj in enumerate(gm.geometryObjects):
            code = shape_code(obj.geometry)
            if code is not None:
                kind[g], size[g] = code
            joint[g] = obj.parentJoint
            placement[g, :9], placement[g, 9:] = obj.placement.rotation.ravel(), obj.placement.translation
        return cls(kind, size, joint, placement)


class FieldPairs:
    """The pairs of a scene measured by an obstacle's distance field (:mod:`robosculpt.model.field_distance`): the
    robot shapes' kinds and sizes, read once from the geometry model, and the last witness points."""

    def __init__(self, gm: Any, pairs: list[tuple[int, int]], fields: dict[int, DistanceField], shapes: ShapeTable) -> None:
        self.pairs = np.array([k for k, (_, b) in enumerate(pairs) if b in fields], dtype=np.int64)
        self.geoms = np.array([pairs[k][0] for k in self.pairs], dtype=np.int64)
        self.geom_ids = [int(g) for g in self.geoms]
        self.field_of = [fields[pairs[k][1]] for k in self.pairs]
        self.row = {int(k): i for i, k in enumerate(self.pairs)}
        self.kind, self.size = shapes.kind[self.geoms].copy(), shapes.size[self.geoms].copy()
        for g, kind in zip(self.geom_ids, self.kind, strict=True):
            if kind not in SHAPE_KINDS.values():
                obj = gm.geometryObjects[g]
                raise InvalidInput(
                    "a robot geometry's shape cannot be measured against a mesh obstacle",
                    field=obj.name,
                    value=type(obj.geometry).__name__,
                    expected="a cylinder, capsule, sphere or box in the URDF's collision geometry",
                )
        # one field for every pair in practice (the head): group the rows by field for the kernel's batches
        self.batches: list[tuple[DistanceField, np.ndarray]] = []
        for f in {id(f): f for f in self.field_of}.values():
            self.batches.append((f, np.array([i for i, g in enumerate(self.field_of) if g is f], dtype=np.int64)))
        self.batch_of = [next(b for b, (f, _) in enumerate(self.batches) if f is g) for g in self.field_of]
        self.p1, self.p2 = np.zeros((len(self.pairs), 3)), np.zeros((len(self.pairs), 3))

    def _poses(self, gd: Any, rows: Any) -> tuple[np.ndarray, np.ndarray]:
        placements = gd.oMg  # fetched once: each access of the property builds the vector's proxy
        H = np.array([placements[self.geom_ids[r]].homogeneous for r in rows])
        return np.ascontiguousarray(H[:, :3, :3]), np.ascontiguousarray(H[:, :3, 3])

    def compute(self, gd: Any) -> np.ndarray:
        """Every field pair's signed distance (m) at the placements in ``gd``; keeps the witness points."""
        out = np.empty(len(self.pairs))
        for f, rows in self.batches:
            R, t = self._poses(gd, rows)
            d, p1, p2, _ = shape_distances(f, np.ascontiguousarray(self.kind[rows]), np.ascontiguousarray(self.size[rows]), R, t)
            out[rows], self.p1[rows], self.p2[rows] = d, p1, p2
        return out

    def one(self, gd: Any, k: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """Pair k's distance, witness points and normal (as :meth:`CollisionScene.pair_distance`)."""
        row = self.row[int(k)]
        rows = [row]
        R, t = self._poses(gd, rows)
        d, p1, p2, n = shape_distances(self.field_of[row], self.kind[row : row + 1], self.size[row : row + 1], R, t)
        self.p1[row], self.p2[row] = p1[0], p2[0]
        return float(d[0]), p1[0], p2[0], n[0]

    def witness(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        row = self.row[int(k)]
        return self.p1[row].copy(), self.p2[row].copy()
