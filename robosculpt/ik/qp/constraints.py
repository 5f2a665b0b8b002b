"""Limits and inequality constraints of the constrained step, on the joint rates qdot.

Two kinds, as in Pink and mink: a :class:`Limit` bounds each joint rate (simple bounds of the QP),
a :class:`Constraint` adds rows G qdot <= h. Each works on a :class:`StepContext` (the
configuration after one Pinocchio pass of ``computeJointJacobians``).

* :class:`JointLimits`: lower <= qdot <= upper with, per joint, the velocity limit
  (``|qdot| <= v_max``, the URDF's ``velocity`` capped by a speed bound) and the position limit
  as a velocity damper, ``gain (q_lo + margin - q) / dt <= qdot <= gain (q_hi - margin - q) / dt``;
  locked joints get ``qdot = 0``.
* :class:`ClearanceSphere` (the prismatic clearance of (4.16)-(4.21) as an inequality): with
  d = |o_6 - o_s| - s_cl and n = (o_6 - o_s) / |o_6 - o_s|, the damper ddot/dt >= -gamma d, i.e.
  ``-n^T J_6 qdot <= gamma d`` (J_6: the linear Jacobian of frame 6), so frame 6 stays outside s_cl.
* :class:`CollisionAvoidance`: for every arm-head, arm-table and self pair within the influence
  distance d_i, with witness points p_a, p_b and the normal n from a to b, the damper
  ``d_dot >= -gamma (d - d_s)`` (d_s: the safety margin), i.e.
  ``n^T (J_a(p_a) - J_b(p_b)) qdot <= gamma (d - d_s)`` (J_b = 0 for an obstacle), the required
  separation speed capped at ``recovery_speed`` when a pair starts inside the margin; d_s is the
  margin plus :data:`DAMPER_BUFFER`, so that the first-order step's error (second order in dt)
  does not take a distance below the margin itself. A mesh head's pairs are measured by its signed-distance
  field (:meth:`~robosculpt.model.collision.CollisionScene.pair_distance`): negative inside, with n = -grad phi,
  so the same row pushes an arm that is inside the head back out.
  J(p) = J_v - S(p - o_j) J_w is the Jacobian of the point p on the body of joint j.
  Broad phase: a pair's distance shrinks at most ``reach * sum(v_max)`` per second, so a pair is
  computed again only when its last distance, less that bound times the time since, falls
  below d_i; the others keep that lower bound.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ...model.collision import CollisionScene
from ...model.robot import Robot
from ...model.rotations import skew
from ...task.cone.cavity import Cone

if TYPE_CHECKING:
    from ...task.patient import PatientModel
    from .settings import ConstrainedSettings

__all__ = [
    "StepContext",
    "Limit",
    "Constraint",
    "JointLimits",
    "ClearanceSphere",
    "CollisionAvoidance",
    "ACTIVE_BITS",
    "sphere_clearance",
    "StepConstraints",
    "step_constraints",
]

#: The dampers hold distances this far (m) beyond the margin: the first-order step's error stays inside it.
DAMPER_BUFFER = 2e-5
#: Bits of the per-sample ``active`` array: which limits and constraints bound the step.
ACTIVE_BITS = {"joint_position": 1, "joint_velocity": 2, "clearance_sphere": 4, "arm_head": 8, "arm_table": 16, "self": 32}


@dataclass
class StepContext:
    """One step's state: the robot (its data holds the joint placements and Jacobians), q, dt, time."""

    robot: Robot
    q: np.ndarray
    dt: float
    time: float

    def joint_jacobian(self, joint: int) -> np.ndarray:
        """6xN Jacobian of joint ``joint``'s frame, world axes (after ``computeJointJacobians``)."""
        import pinocchio as pin

        r = self.robot
        J = pin.getJointJacobian(r.model, r.data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.reshape(J, (6, r.nq))

    def point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """3xN linear Jacobian of a world point rigidly attached to the body of ``joint``."""
        if joint == 0:
            return np.zeros((3, self.robot.nq))
        J = self.joint_jacobian(joint)
        return J[:3] - skew(point - self.robot.data.oMi[joint].translation) @ J[3:]


class Limit(ABC):
    """Simple bounds on every joint rate."""

    @abstractmethod
    def bounds(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) on qdot, (N,) each."""


class Constraint(ABC):
    """Rows G qdot <= h; ``name`` is its bit in :data:`ACTIVE_BITS` (or a group of pairs)."""

    name: str

    @abstractmethod
    def rows(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """(G (k x N), h (k), the :data:`ACTIVE_BITS` name of each row)."""


class JointLimits(Limit):
    """Velocity limits and position dampers (module docstring); ``locked`` joints do not move."""

    def __init__(
        self, robot: Robot, *, margin: float, gain: float, max_speed: np.ndarray, locked: np.ndarray | None = None
    ) -> None:
        self.lower = robot.limits.lower
        self.upper = robot.limits.upper
        self.margin = margin
        self.gain = gain
        self.v_max = np.minimum(np.asarray(robot.model.velocityLimit, dtype=float), max_speed)
        self.locked = np.zeros(robot.nq, dtype=bool) if locked is None else locked

    def bounds(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray]:
        q, dt = ctx.q, ctx.dt
        lo_pos = self.gain * (self.lower + self.margin - q) / dt
        hi_pos = self.gain * (self.upper - self.margin - q) / dt
        lo = np.maximum(-self.v_max, lo_pos)
        hi = np.minimum(self.v_max, hi_pos)
        lo = np.minimum(lo, hi)  # inside the margin band: allow the motion back only
        lo[self.locked] = 0.0
        hi[self.locked] = 0.0
        return lo, hi


class ClearanceSphere(Constraint):
    """Frame 6 at or beyond the clearance sphere s_cl (4.21) about o_s, with a velocity damper."""

    name = "clearance_sphere"

    def __init__(self, robot: Robot, cone: Cone, *, gain: float, frame: str = "frame6") -> None:
        self.frame_id = robot.model.getFrameId(frame)
        self.joint = robot.model.frames[self.frame_id].parentJoint
        self.centre = cone.origin
        self.radius = cone.sphere_radius
        self.gain = gain
        self.distance = np.inf

    def rows(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray, list[str]]:
        import pinocchio as pin

        r = ctx.robot
        o6 = pin.updateFramePlacement(r.model, r.data, self.frame_id).translation
        v = o6 - self.centre
        dist = float(np.linalg.norm(v))
        self.distance = dist - self.radius
        n = v / dist
        J6 = ctx.point_jacobian(self.joint, o6)
        return (-(n @ J6))[None], np.array([self.gain / ctx.dt * self.distance]), [self.name]


class CollisionAvoidance(Constraint):
    """Velocity dampers of every pair within ``influence`` (module docstring), with the broad phase."""

    name = "collisions"

    def __init__(
        self,
        scene: CollisionScene,
        *,
        influence: float,
        gain: float,
        recovery_speed: float,
        max_speed: np.ndarray,
        reach: float,
    ) -> None:
        self.scene = scene
        self.influence = influence
        self.gain = gain
        self.recovery_speed = recovery_speed
        self.speed_bound = reach * float(np.sum(max_speed))  # m/s: how fast any distance can shrink
        n = len(scene.pairs)
        #: per pair, how fast its distance can shrink (m/s): the whole robot's bound unless a caller sets a
        #: tighter one (:func:`robosculpt.ik.qp.broadphase.pair_speed_bounds`)
        self.pair_speed = np.full(n, self.speed_bound)
        self.last = np.full(n, -np.inf)  # unknown: computed at the first step
        self.stamp = np.zeros(n)
        self.group_of = np.empty(n, dtype=object)
        for group, members in scene.groups.items():
            self.group_of[members] = group
        gm = scene.geom_model
        self.body = [gm.geometryObjects[i].parentJoint for i in range(gm.ngeoms)]

    def lower_bounds(self, time: float) -> np.ndarray:
        """A lower bound of every pair's distance at ``time`` (exact for the pairs computed then)."""
        return self.last - self.pair_speed * (time - self.stamp)

    def rows(self, ctx: StepContext) -> tuple[np.ndarray, np.ndarray, list[str]]:
        import pinocchio as pin

        scene, r = self.scene, ctx.robot
        near = np.flatnonzero(self.lower_bounds(ctx.time) < self.influence)
        if near.size == 0:
            return np.zeros((0, r.nq)), np.zeros(0), []
        pin.updateGeometryPlacements(r.model, r.data, scene.geom_model, scene.geom_data)
        G, h, names = [], [], []
        margin = scene.margin + DAMPER_BUFFER
        for k in near:
            d, p1, p2, n = scene.pair_distance(int(k))
            self.last[k], self.stamp[k] = d, ctx.time
            if d >= self.influence:
                continue
            a, b = scene.pairs[k]
            if not np.all(np.isfinite(n)) or np.linalg.norm(n) < 0.5:
                span = p2 - p1
                n = span / max(float(np.linalg.norm(span)), 1e-12)
            row = n @ (ctx.point_jacobian(self.body[a], p1) - ctx.point_jacobian(self.body[b], p2))
            G.append(row)
            h.append(max(self.gain / ctx.dt * (d - margin), -self.recovery_speed))
            names.append(str(self.group_of[k]))
        if not G:
            return np.zeros((0, r.nq)), np.zeros(0), []
        return np.array(G), np.array(h), names

    def group_minimum(self, time: float) -> dict[str, float]:
        """Per group, the smallest lower bound of its pairs' distances at ``time`` (m)."""
        lb = self.lower_bounds(time)
        return {g: float(lb[m].min()) if m.size else np.inf for g, m in self.scene.groups.items()}


def robot_reach(robot: Robot, q: np.ndarray) -> float:
    """A bound on the distance (m) from any joint axis to any point of the arm: twice the spread of its joints."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    pts = np.array([m.translation for m in robot.data.oMi])
    return 2.0 * float(np.linalg.norm(pts - pts[0], axis=1).max()) + 0.1


def sphere_clearance(robot: Robot, q: np.ndarray, centre: np.ndarray, radius: float, frame: str = "frame6") -> np.ndarray | None:
    """Signed distance (m) of ``frame`` outside the clearance sphere s_cl (4.21) at each row of q (N,):
    |o_6 - o_s| - r_s, what ``clearance = "inequality"`` keeps >= 0; None when the robot has no such frame."""
    if not robot.model.existFrame(frame):
        return None
    o6 = np.array([robot.frame_pose(qk, frame)[:3, 3] for qk in np.asarray(q)])
    return np.asarray(np.linalg.norm(o6 - np.asarray(centre), axis=1) - radius)


class StepConstraints(NamedTuple):
    """What bounds a step: the joint limits, the constraints in order (the sphere, the dampers), each of those
    alone (None when the settings do not ask for it), and whether the robot has the clearance joint."""

    limits: JointLimits
    constraints: list[Constraint]
    sphere: ClearanceSphere | None
    collisions: CollisionAvoidance | None
    has_clearance_joint: bool


def step_constraints(
    robot: Robot, cone: Cone | None, patient: PatientModel | None, settings: ConstrainedSettings, q_ref: np.ndarray
) -> StepConstraints:
    """The limits and constraints ``settings`` ask for (the compiled step's and the reference step's)."""
    speed = settings.speed_bounds(robot)
    limits = JointLimits(
        robot, margin=settings.limit_margin, gain=settings.limit_gain, max_speed=speed, locked=settings.locked_mask(robot)
    )
    constraints: list[Constraint] = []
    sphere: ClearanceSphere | None = None
    has_clearance_joint = robot.is_robosculpt and robot.model.existFrame("frame6") and cone is not None
    if settings.clearance == "inequality" and has_clearance_joint and cone is not None:
        sphere = ClearanceSphere(robot, cone, gain=settings.damper_gain)
        constraints.append(sphere)
    collisions: CollisionAvoidance | None = None
    if settings.collisions:
        collisions = CollisionAvoidance(
            CollisionScene(robot, patient),
            influence=settings.influence,
            gain=settings.damper_gain,
            recovery_speed=settings.recovery_speed,
            max_speed=speed,
            reach=robot_reach(robot, q_ref),
        )
        constraints.append(collisions)
    return StepConstraints(limits, constraints, sphere, collisions, has_clearance_joint)
