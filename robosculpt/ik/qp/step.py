"""One constrained step (:mod:`robosculpt.ik.qp.settings`): assemble the QP, solve it, report what bound it.

The objective is a list of :mod:`~robosculpt.ik.qp.terms` terms and the constraints those of
:mod:`~robosculpt.ik.qp.constraints`; :class:`ConstrainedStep` assembles the built-in ones in compiled code
(:mod:`~robosculpt.ik.qp.kernels`) over arrays allocated once, from one ``computeJointJacobians``: the
joint placements and Jacobians are read in place (:mod:`~robosculpt.ik.qp.placements`). Collision pairs go
through the broad phase (a pair's distance shrinks at most ``reach * sum(v_max)`` per second, so a pair whose
last distance less that bound stays above the influence distance is not measured) and then coal (or a mesh
head's field). The QP is daqp's, warm-started from the last step's active set. Any other term or constraint
is added in Python after the kernels. :class:`~robosculpt.ik.qp.reference.PythonStep` is the same step in
NumPy, the reference of the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ...model.robot import Robot
from ...task.cone.cavity import Cone
from ...task.patient import PatientModel
from ..settings import Gains
from . import kernels as K
from .broadphase import pair_speed_bounds
from .constraints import ACTIVE_BITS, DAMPER_BUFFER, StepContext, step_constraints
from .placements import JointPlacements
from .settings import ConstrainedSettings
from .solver import QPWorkspace
from .terms import ObjectiveState, PathSpeed, Posture, PrismaticSetpoint, TaskRows, Term, Tracking

__all__ = ["ConstrainedStep", "StepOutcome", "Desired", "ON_PATH", "default_terms"]

#: The task rows' residual |A qdot - ff - fb| (m/s, rad/s) at full speed below which the tool is on its
#: path: then the step keeps alpha = 1 (one QP); above it the QP is solved again with alpha free.
ON_PATH = 1e-6
#: The names of the active-set report, in the kernels' codes.
NAMES = ("joint_position", "joint_velocity", "clearance_sphere", "arm_head", "arm_table", "self")
_CODE = {name: k for k, name in enumerate(NAMES)}
_BITS = np.array([ACTIVE_BITS[name] for name in NAMES], dtype=np.int64)


class Desired(NamedTuple):
    """The desired sample at path time tau: p_d, R_d, pdot_d, omega_d, q7_d, q7dot_d."""

    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    q7: float
    q7dot: float


class StepOutcome(NamedTuple):
    """The step's rate and scaling, the QP's exit flag, the rows' errors, the active bits, the Jacobian, and the
    task rows' residual |A qdot - alpha ff - fb| (m/s, rad/s): 0 but for the least-squares fit of a robot with
    fewer joints than rows, or where the constraints keep the tool off its path."""

    qdot: np.ndarray
    alpha: float
    ok: bool
    exitflag: int
    rows: TaskRows
    err_prismatic: float
    active: int
    active_names: tuple[str, ...]
    J: np.ndarray
    residual: float


def default_terms(settings: ConstrainedSettings, gains: Gains, has_clearance_joint: bool) -> list[Term]:
    """The objective of :mod:`robosculpt.ik.qp.settings`: tracking, the equality clearance (where chosen),
    posture and path speed."""
    terms: list[Term] = [Tracking(1.0)]
    if settings.clearance == "equality" and has_clearance_joint:
        terms.append(PrismaticSetpoint(settings.prismatic_weight, float(gains.prismatic)))
    return terms + [Posture(settings.posture_weight, settings.posture_gain), PathSpeed(settings.speed_weight)]


class ConstrainedStep:
    """The QP step for one robot, cavity and patient (the module docstring of :mod:`robosculpt.ik.qp.settings`).

    ``terms`` (default :func:`default_terms`) is the objective, fixed at construction; ``constraints`` the
    clearance sphere and the collision dampers the settings ask for, to which a caller may append its own.
    """

    def __init__(
        self,
        robot: Robot,
        cone: Cone | None,
        patient: PatientModel | None,
        gains: Gains,
        settings: ConstrainedSettings,
        q_ref: np.ndarray,
        terms: Sequence[Term] | None = None,
    ) -> None:
        import pinocchio as pin

        self.robot = robot
        self.gains = gains
        self.settings = settings
        self.q_ref = np.array(q_ref, dtype=float)
        n = robot.nq
        bound = step_constraints(robot, cone, patient, settings, self.q_ref)
        self.limits, self.constraints = bound.limits, bound.constraints
        self.sphere, self.collisions = bound.sphere, bound.collisions
        self.has_clearance_joint = bound.has_clearance_joint
        self.terms: tuple[Term, ...] = tuple(default_terms(settings, gains, self.has_clearance_joint) if terms is None else terms)
        model, data = robot.model, robot.data
        self._model, self._data = model, data
        self._placements = JointPlacements(model, data)
        self._Jw = data.J  # a view of Pinocchio's joint Jacobians (WORLD), refreshed by computeJointJacobians
        self._sup = np.zeros((model.njoints, n), dtype=np.uint8)
        for j in range(1, model.njoints):
            for s in model.supports[j]:
                if s > 0:
                    jm = model.joints[s]
                    self._sup[j, jm.idx_v : jm.idx_v + jm.nv] = 1
        self._frames = np.zeros((2, 13))
        for i, fid in enumerate([robot.tool_id, self.sphere.frame_id if self.sphere is not None else robot.tool_id]):
            fr = model.frames[fid]
            self._frames[i] = np.concatenate([[fr.parentJoint], fr.placement.rotation.ravel(), fr.placement.translation])
        self._lim = np.vstack([self.limits.lower, self.limits.upper, self.limits.v_max, self.limits.locked.astype(float)])
        self._sphere = np.zeros(7)
        if self.sphere is not None:
            self._sphere[:6] = [1.0, *self.sphere.centre, self.sphere.radius, self.sphere.gain]
        self._kp, self._ko = np.asarray(gains.position, dtype=float), np.asarray(gains.orientation, dtype=float)
        self._mode = K.ROWS_CODE[settings.rows]
        self._tp = np.zeros(K.T_SIZE)
        self._tp[K.T_MARGIN], self._tp[K.T_LIMIT_GAIN] = settings.limit_margin, settings.limit_gain
        self._extra_terms = self._fuse(self.terms)
        npairs = len(self.collisions.scene.pairs) if self.collisions is not None else 0
        self._pairs = np.zeros((npairs + 1, 3))
        self._near = np.zeros(max(npairs, 1), dtype=np.int64)
        self._bodies = np.zeros((max(npairs, 1), 3), dtype=np.int64)
        self._D, self._W = np.zeros(max(npairs, 1)), np.zeros((max(npairs, 1), 9))
        self._par = np.zeros(4)
        if self.collisions is not None:
            c = self.collisions
            tight = pair_speed_bounds(c.scene, self.limits.v_max)
            if tight is not None:
                c.pair_speed = np.minimum(tight, c.speed_bound)
            self._pairs[0, 0] = c.influence
            self._pairs[1:, 0], self._pairs[1:, 1], self._pairs[1:, 2] = c.last, c.stamp, c.pair_speed
            # the broad phase's state, shared with the kernel
            c.last, c.stamp, c.pair_speed = self._pairs[1:, 0], self._pairs[1:, 1], self._pairs[1:, 2]
            for k, (a, b) in enumerate(c.scene.pairs):
                self._bodies[k] = c.body[a], c.body[b], _CODE[str(c.group_of[k])]
            self._coal_index = c.scene.coal_pairs
            self._results = c.scene.geom_data.distanceResults
        self.qp = QPWorkspace(n + 1, 1 + npairs)
        self._codes = np.zeros(1 + npairs, dtype=np.int64)
        self._keys = np.zeros(1 + npairs, dtype=np.int64)
        #: daqp warm-started from the last step's active set (issue 25; False: every QP from an empty set)
        self.warm_start = True
        self._warm = np.zeros(n + 2 + npairs)
        self._order = np.zeros(len(NAMES), dtype=np.int64)
        self._A, self._ff, self._fb = np.zeros((6, n)), np.zeros(6), np.zeros(6)
        self._err, self._Jt = np.zeros(7), np.zeros((6, n))
        self._pin = pin

    def _fuse(self, terms: Sequence[Term]) -> list[Term]:
        """Write the built-in terms' parameters for the kernel (once each); return the others (added in Python)."""
        tp, rest, seen = self._tp, [], set[type]()
        for t in terms:
            if type(t) in seen or type(t) not in (Tracking, PrismaticSetpoint, Posture, PathSpeed):
                rest.append(t)
                continue
            seen.add(type(t))
            if isinstance(t, Tracking):
                tp[K.T_TRACK] = t.weight
            elif isinstance(t, PrismaticSetpoint):
                tp[K.T_CLEAR_ON], tp[K.T_CLEAR_W], tp[K.T_CLEAR_K] = 1.0, t.weight, t.gain
            elif isinstance(t, Posture):
                tp[K.T_POST_W], tp[K.T_POST_K] = t.weight, t.gain
            elif isinstance(t, PathSpeed):
                tp[K.T_SPEED_W] = t.weight
        return rest

    def step(self, q: np.ndarray, dt: float, time: float, d: Desired, *, feed_forward: bool = True) -> StepOutcome:
        """The QP step at q towards the desired sample ``d``; ``feed_forward=False`` holds alpha at 0."""
        pin, qp, n = self._pin, self.qp, self.robot.nq
        pin.computeJointJacobians(self._model, self._data, q)
        P = self._placements.refresh()
        m, rows, count = K.assemble(
            P, self._Jw, self._sup, self._frames, q, self.q_ref, dt, time, feed_forward, d.p, d.R, d.v, d.w, d.q7, d.q7dot,
            self._mode, self._kp, self._ko, self._tp, self._lim, self._sphere, self._pairs,
            self._Jt, self._A, self._ff, self._fb, self._err, qp.H, qp.f, qp.bl, qp.bu, qp.G, self._near,
            self._warm, qp.sense, self._keys,
        )  # fmt: skip
        if rows:
            self._codes[0] = _CODE["clearance_sphere"]
            assert self.sphere is not None
            self.sphere.distance = float(self._sphere[6])
        if count:
            rows = self._dampers(count, time, dt, rows)
        rows_ = TaskRows(self._A[:m].copy(), self._ff[:m].copy(), self._fb[:m].copy(), *self._errors())
        if self._extra_terms:
            s = ObjectiveState(q, self.q_ref, rows_, d.q7, d.q7dot)
            for t in self._extra_terms:
                t.add(s, qp.H, qp.f)
        rows = self._extra_rows(StepContext(self.robot, q, dt, time), rows)
        sol = qp.solve(rows)  # first at full speed (alpha = 1) ...
        if feed_forward and (not sol.ok or self._held_off(sol.x, m)):
            qp.bl[n] = 0.0  # ... and only when the constraints keep the tool off its path, let alpha drop
            slowed = qp.solve(rows)
            sol = slowed if slowed.ok or not sol.ok else sol
        x = np.array(sol.x, dtype=float)
        lam = np.asarray(sol.multipliers, dtype=float)
        active, count = K.finish(x, lam, self._lim, self._codes, rows, feed_forward, _BITS, self._order, self._keys, self._warm)
        if not self.warm_start:
            self._warm[:] = 0.0
        names = tuple(NAMES[c] for c in self._order[:count])
        res = K.residual(self._A, self._ff, self._fb, m, x)
        e_q = d.q7 - q[-1] if self.has_clearance_joint else 0.0
        return StepOutcome(x[:n], float(x[n]), sol.ok, sol.exitflag, rows_, float(e_q), active, names, self._Jt.copy(), res)

    def _errors(self) -> tuple[np.ndarray, np.ndarray, float]:
        e = self._err
        return e[:3].copy(), e[3:6].copy(), float(e[6])

    def _dampers(self, count: int, time: float, dt: float, row0: int) -> int:
        """The narrow phase of the ``count`` near pairs (coal, or a mesh head's field), then their rows."""
        c = self.collisions
        assert c is not None
        scene, pin = c.scene, self._pin
        pin.updateGeometryPlacements(self._model, self._data, scene.geom_model, scene.geom_data)
        D, W, results, index = self._D, self._W, self._results, self._coal_index
        for i in range(count):
            k = int(self._near[i])
            j = int(index[k])
            if j >= 0:
                pin.computeDistance(scene.geom_model, scene.geom_data, j)
                r = results[j]
                D[i] = r.min_distance
                W[i, 0:3], W[i, 3:6], W[i, 6:9] = r.getNearestPoint1(), r.getNearestPoint2(), r.normal
            else:
                D[i], W[i, 0:3], W[i, 3:6], W[i, 6:9] = scene.pair_distance(k)
        self._par[:] = c.influence, c.gain, scene.margin + DAMPER_BUFFER, c.recovery_speed
        qp = self.qp
        return int(
            K.damper_rows(
                self._Jw, self._sup, self._bodies, self._pairs, self._near, count, D, W, time, dt, self._par,
                qp.G, qp.bl, qp.bu, row0, self._codes, self._warm, qp.sense, self._keys,
            )
        )  # fmt: skip

    def _extra_rows(self, ctx: StepContext, rows: int) -> int:
        """Rows of the constraints other than the built-in sphere and dampers, after theirs (Python)."""
        qp, nx = self.qp, self.robot.nq + 1
        for con in self.constraints:
            if con is self.sphere or con is self.collisions:
                continue
            G, h, names = con.rows(ctx)
            k = len(names)
            qp.grow(rows + k)
            if len(self._codes) < rows + k:
                more = np.zeros(rows + k - len(self._codes), dtype=np.int64)
                self._codes, self._keys = np.concatenate([self._codes, more]), np.concatenate([self._keys, more])
            self._keys[rows : rows + k] = -1
            qp.sense[nx + rows : nx + rows + k] = 0
            qp.G[rows : rows + k, : nx - 1], qp.G[rows : rows + k, nx - 1] = G, 0.0
            qp.bu[nx + rows : nx + rows + k], qp.bl[nx + rows : nx + rows + k] = h, -1e30
            self._codes[rows : rows + k] = [_CODE[nm] for nm in names]
            rows += k
        return rows

    def _held_off(self, x: np.ndarray, m: int) -> bool:
        """True when the limits and constraints keep the tool off its path at full speed: the residual is
        above that of the unconstrained fit (0 for a robot that can follow the rows; the least-squares
        residual of one with fewer joints than rows, which slowing down must not trade for)."""
        r = K.residual(self._A, self._ff, self._fb, m, np.asarray(x, dtype=float))
        if r <= ON_PATH:
            return False
        wide = np.where(self.limits.locked, 0.0, 1e30)  # locked joints stay out of the fit
        free = self.qp.solve(0, np.append(-wide, 1.0), np.append(wide, 1.0))
        return (not free.ok) or r > K.residual(self._A, self._ff, self._fb, m, np.asarray(free.x, dtype=float)) + ON_PATH
