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
from .robot import Robot

__all__ = ["CollisionScene", "Obstacle", "Environment", "GROUPS", "DEFAULT_MARGIN", "adjacent"]

#: Safety margin (m) below which a distance is a violation, unless the environment says otherwise.
DEFAULT_MARGIN = 0.005

GROUPS = ("arm_head", "arm_table", "self")


def adjacent(parents: list[int], a: int, b: int) -> bool:
    """True when bodies of joints a and b are the same or joined by one joint (parent and child)."""
    return a == b or parents[a] == b or parents[b] == a


class Obstacle(NamedTuple):
    """A static obstacle in the world: its name, the pair group it joins, its pose (4x4) and shape.

    ``shape`` is ``"ellipsoid"`` (``size``: the semi-axes, m) or ``"box"`` (``size``: the side lengths, m).
    """

    name: str
    group: str
    pose: np.ndarray
    shape: str
    size: np.ndarray


class Environment(Protocol):
    """What surrounds the robot (e.g. :class:`robosculpt.task.PatientModel`): obstacles and a safety margin (m)."""

    @property
    def margin(self) -> float: ...

    def obstacles(self) -> list[Obstacle]: ...


def _coal_shape(obstacle: Obstacle) -> Any:
    import coal

    size = [float(v) for v in obstacle.size]
    if obstacle.shape == "ellipsoid":
        return coal.Ellipsoid(*size)
    if obstacle.shape == "box":
        return coal.Box(*size)
    raise InvalidInput("unknown obstacle shape", field=obstacle.name, value=obstacle.shape, expected="ellipsoid or box")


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
        for obstacle in patient.obstacles() if patient is not None else []:
            placement = pin.SE3(np.asarray(obstacle.pose[:3, :3]), np.asarray(obstacle.pose[:3, 3]))
            found[obstacle.group] = gm.addGeometryObject(
                pin.GeometryObject(obstacle.name, 0, 0, placement, _coal_shape(obstacle))
            )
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

    def distances(self, q: ArrayLike) -> np.ndarray:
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
