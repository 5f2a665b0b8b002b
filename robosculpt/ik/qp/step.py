"""One constrained step (:mod:`robosculpt.ik.qp.settings`): assemble the QP, solve it, report what bound it.

The objective is a list of :mod:`~robosculpt.ik.qp.terms` terms and the constraints those of
:mod:`~robosculpt.ik.qp.constraints`. :class:`ConstrainedStep` makes one kernel call
(:func:`~robosculpt.ik.qp.compiled.run_step`) over arrays laid out once (:mod:`~robosculpt.ik.qp.arena`): the
joints' placements and Jacobians (:mod:`~robosculpt.ik.qp.kinematics`; Pinocchio's ``computeJointJacobians``,
copied in, when asked), the built-in terms and constraints, the broad phase (a pair's distance shrinks at most at
its speed bound, so a pair whose last distance less that bound stays above the influence distance is not measured),
the narrow phase (GJK on convex shapes, a mesh head's field), the dampers, daqp's QP by its C function
warm-started from the last step's active set, and the report. A pair only coal can measure (a mesh link, a
penetration), and any term or constraint of Python's own, are done in Python between the kernels.
:class:`~robosculpt.ik.qp.reference.PythonStep` is the same step in NumPy, the reference of the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from ...errors import InvalidInput
from ...model.collision import PAIR_MODES
from ...model.robot import Robot
from ...task.cone.cavity import Cone
from ...task.patient import PatientModel
from ..settings import Gains
from . import compiled as C
from . import daqp_native
from . import kernels as K
from .arena import REPORT, Arena, slot
from .broadphase import pair_speed_bounds
from .compiled import ON_PATH
from .constraints import ACTIVE_BITS, DAMPER_BUFFER, StepContext, step_constraints
from .kinematics import CHAIN_COLUMNS, chain_tables
from .narrow import FIELD_SIZE
from .narrow import WORK as NARROW_WORK
from .placements import JointPlacements
from .settings import ConstrainedSettings
from .solver import QP_OK
from .terms import ObjectiveState, PathSpeed, Posture, PrismaticSetpoint, TaskRows, Term, Tracking

__all__ = ["ConstrainedStep", "StepOutcome", "Desired", "ON_PATH", "EXTRA_ROWS", "default_terms"]

#: Rows of G a step keeps beyond the sphere's and the pairs' for constraints added in Python.
EXTRA_ROWS = 16
#: The names of the active-set report, in the kernels' codes.
NAMES = ("joint_position", "joint_velocity", "clearance_sphere", "arm_head", "arm_table", "self")
_CODE = {name: k for k, name in enumerate(NAMES)}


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
    clearance sphere and the collision dampers the settings ask for, to which a caller may append its own
    (up to :data:`EXTRA_ROWS` rows a step). ``warm_start`` (default True) starts daqp from the last step's
    active set; False, every QP from an empty one. ``compiled_kinematics`` (default True) computes the joints'
    placements and Jacobian columns in the kernel (:mod:`~robosculpt.ik.qp.kinematics`) where the robot's joints
    allow; False (or a robot whose joints do not), Pinocchio's ``computeJointJacobians`` each step.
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
        *,
        compiled_kinematics: bool = True,
    ) -> None:
        import pinocchio as pin

        daqp_native.check_layout()
        self.robot = robot
        self.gains = gains
        self.settings = settings
        self.q_ref = np.array(q_ref, dtype=float)
        bound = step_constraints(robot, cone, patient, settings, self.q_ref)
        self.limits, self.constraints = bound.limits, bound.constraints
        self.sphere, self.collisions = bound.sphere, bound.collisions
        self.has_clearance_joint = bound.has_clearance_joint
        self._builtin = len(self.constraints)
        self.terms: tuple[Term, ...] = tuple(default_terms(settings, gains, self.has_clearance_joint) if terms is None else terms)
        model, data = robot.model, robot.data
        self._model, self._data, self._pin = model, data, pin
        tables = chain_tables(robot) if compiled_kinematics else None
        #: the joints' kinematics in the kernel (:mod:`~robosculpt.ik.qp.kinematics`); else Pinocchio's, copied in
        self.compiled_kinematics = tables is not None
        self._placements = None if tables is not None else JointPlacements(model, data)
        n = robot.nq
        scene = self.collisions.scene if self.collisions is not None else None
        npairs = len(scene.pairs) if scene is not None else 0
        ng = max(scene.geom_model.ngeoms if scene is not None else 0, 1)
        p1, rows, nx = max(npairs, 1), 1 + npairs + EXTRA_ROWS, n + 1
        self.arena = a = Arena(_shapes(n, npairs, rows, ng, model.njoints))
        self._fill(a, model, n, npairs, rows, ng)
        if tables is not None:
            a["chain"][:], a["chain_kinds"][:] = tables
        self._extra_terms = self._fuse(self.terms)
        self._values = np.zeros((1, 1, 1))
        if self.collisions is not None and scene is not None:
            self._collisions(a, scene, npairs)
        self._F, self._I, self._S = a.F, a.I, a.S
        self._st, self._sphere = a["state"], a["sphere"]
        start, end = a.span(REPORT[0], REPORT[-1])
        self._report = a.F[start:end]
        #: where out, Jt, A, ff, fb and err start in the report
        self._offsets = [int(a.I[slot(name)]) - start for name in ("out", "Jt", "A", "ff", "fb", "err")]
        self._names: dict[int, tuple[str, ...]] = {}
        self._nx, self._p1 = nx, p1

    def _fill(self, a: Arena, model: object, n: int, npairs: int, rows: int, ng: int) -> None:
        """The constants: supports, frames, limits, sphere, gains, the terms' parameters, daqp's settings."""
        m = self._model
        for j in range(1, m.njoints):
            for s in m.supports[j]:
                if s > 0:
                    jm = m.joints[s]
                    a["sup"][j, jm.idx_v : jm.idx_v + jm.nv] = 1
        robot = self.robot
        for i, fid in enumerate([robot.tool_id, self.sphere.frame_id if self.sphere is not None else robot.tool_id]):
            fr = m.frames[fid]
            a["frames"][i] = np.concatenate([[fr.parentJoint], fr.placement.rotation.ravel(), fr.placement.translation])
        a["q_ref"][:] = self.q_ref
        a["lim"][:] = np.vstack([self.limits.lower, self.limits.upper, self.limits.v_max, self.limits.locked.astype(float)])
        if self.sphere is not None:
            a["sphere"][:6] = [1.0, *self.sphere.centre, self.sphere.radius, self.sphere.gain]
        a["kp"][:], a["ko"][:] = self.gains.position, self.gains.orientation
        tp = a["tp"]
        tp[K.T_MARGIN], tp[K.T_LIMIT_GAIN] = self.settings.limit_margin, self.settings.limit_gain
        a["bits"][:] = [ACTIVE_BITS[name] for name in NAMES]
        a["qp_settings"][:] = daqp_native.QP_SETTINGS
        a["bl"][:] = -1e30
        st = a["state"]
        st[C.ST_N], st[C.ST_PAIRS], st[C.ST_MAX_ROWS], st[C.ST_GEOMS] = n, npairs, rows, ng
        st[C.ST_JOINTS], st[C.ST_MODE], st[C.ST_WARM] = m.njoints, K.ROWS_CODE[self.settings.rows], 1

    def _collisions(self, a: Arena, scene: Any, npairs: int) -> None:
        """The pairs' broad-phase state (shared with :class:`~robosculpt.ik.qp.constraints.CollisionAvoidance`),
        bodies and groups, the geometries' shapes and placements, and the mesh head's field."""
        c = self.collisions
        assert c is not None
        tight = pair_speed_bounds(scene, self.limits.v_max)
        if tight is not None:
            c.pair_speed = np.minimum(tight, c.speed_bound)
        pairs = a["pairs"]
        pairs[0, 0] = c.influence
        pairs[1:, 0], pairs[1:, 1], pairs[1:, 2] = c.last, c.stamp, c.pair_speed
        c.last, c.stamp, c.pair_speed = pairs[1:, 0], pairs[1:, 1], pairs[1:, 2]  # one state, two readers
        a["par"][:] = c.influence, c.gain, scene.margin + DAMPER_BUFFER, c.recovery_speed
        sh = scene.shapes
        a["shape_kind"][:], a["shape_size"][:] = sh.kind, sh.size
        a["shape_joint"][:], a["shape_place"][:] = sh.joint, sh.placement
        mode = scene.pair_mode.copy()
        fields = scene.field_obstacles()
        if fields:  # the first field is measured in the kernel, any other by Python
            geom, f = next(iter(fields.items()))
            a["field"][:] = np.concatenate([f.origin, [f.pitch], np.asarray(f.rotation).ravel(), f.translation])
            assert a["field"].shape == (FIELD_SIZE,)
            self._values = np.ascontiguousarray(f.values, dtype=float)
            mode[(mode == PAIR_MODES["field"]) & (np.array([b for _, b in scene.pairs]) != geom)] = PAIR_MODES["coal"]
        for k, (ga, gb) in enumerate(scene.pairs):
            a["bodies"][k] = c.body[ga], c.body[gb], _CODE[str(c.group_of[k])]
            a["pair_geoms"][k] = ga, gb
        a["pair_mode"][:npairs] = mode

    def _fuse(self, terms: Sequence[Term]) -> list[Term]:
        """Write the built-in terms' parameters for the kernel (once each); return the others (added in Python)."""
        tp, rest, seen = self.arena["tp"], [], set[type]()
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
        fk = self.compiled_kinematics
        if not fk:
            self.pinocchio_kinematics(q)
        self._st[C.ST_WARM] = 1 if self.warm_start else 0
        F, I, S = self._F, self._I, self._S
        status = C.run_step(F, I, S, q, d.p, d.R, d.v, d.w, dt, time, d.q7, d.q7dot, feed_forward, self._values, self.python, fk)
        if status == C.PYTHON:
            self.python_part(q, dt, time, d, feed_forward)
        return self._outcome(q, d)

    warm_start = True

    def restart(self) -> None:
        """Forget the last step: every pair's distance is unknown (measured at the next step), and daqp and GJK
        start cold; for a run that starts again from another q at time 0."""
        a = self.arena
        a["pairs"][1:, 0], a["pairs"][1:, 1] = -np.inf, 0.0
        a["warm"][:], a["guess"][:] = 0.0, 0.0

    @property
    def python(self) -> bool:
        """Whether the step has terms or constraints of Python's own (done between the kernels)."""
        return bool(self._extra_terms) or len(self.constraints) > self._builtin

    @property
    def values(self) -> np.ndarray:
        """The mesh head's field values the kernels read (a 1x1x1 array without one)."""
        return self._values

    def pinocchio_kinematics(self, q: np.ndarray) -> None:
        """Pinocchio's joint placements and Jacobians at q into the arena (a robot the kernel cannot do)."""
        self._pin.computeJointJacobians(self._model, self._data, q)
        assert self._placements is not None
        self.arena["P"][:] = self._placements.refresh()
        self.arena["Jw"][:] = self._data.J

    def python_part(self, q: np.ndarray, dt: float, time: float, d: Desired, feed_forward: bool) -> None:
        """After the narrow phase: the pairs only coal measures, the terms and constraints of Python's own, then
        the QP (:func:`~robosculpt.ik.qp.compiled.dampers`, :func:`~robosculpt.ik.qp.compiled.solve_step`)."""
        a, st = self.arena, self._st
        if self.compiled_kinematics:  # Pinocchio's data at q, for coal's placements and the constraints' Jacobians
            self._pin.computeJointJacobians(self._model, self._data, q)
        left = int(st[C.ST_LEFT])
        if left:
            c = self.collisions
            assert c is not None
            scene = c.scene
            self._pin.updateGeometryPlacements(self._model, self._data, scene.geom_model, scene.geom_data)
            D, W, near = a["D"], a["W"], a["near"]
            for i in a["fallback"][:left]:
                dist, p1, p2, nrm = scene.pair_distance(int(near[i]))
                D[i], W[i, 0:3], W[i, 3:6], W[i, 6:9] = dist, p1, p2, nrm
        rows = C.dampers(self._F, self._I, self._S, time, dt)
        if self._extra_terms:
            s = ObjectiveState(q, self.q_ref, self._task_rows(self._report.copy(), int(st[C.ST_M])), d.q7, d.q7dot)
            for t in self._extra_terms:
                t.add(s, a["H"], a["f"])
        rows = self._extra_rows(StepContext(self.robot, q, dt, time), rows)
        C.solve_step(self._F, self._I, self._S, feed_forward, rows)

    def _task_rows(self, r: np.ndarray, m: int) -> TaskRows:
        """The task rows in a copy ``r`` of the report, as views of it."""
        n, o = self.robot.nq, self._offsets
        return TaskRows(
            r[o[2] : o[2] + m * n].reshape(m, n), r[o[3] : o[3] + m], r[o[4] : o[4] + m], r[o[5] : o[5] + 3],
            r[o[5] + 3 : o[5] + 6], float(r[o[5] + 6]),
        )  # fmt: skip

    def _outcome(self, q: np.ndarray, d: Desired) -> StepOutcome:
        """The step's outcome from one copy of the report's slots (:data:`~robosculpt.ik.qp.arena.REPORT`): the
        arrays it holds are views of that copy, which the next step does not touch."""
        st, n = self._st, self.robot.nq
        self.read_sphere()
        flag, m = int(st[C.ST_EXIT]), int(st[C.ST_M])
        names = self.active_names()
        e_q = d.q7 - q[-1] if self.has_clearance_joint else 0.0
        r, o = self._report.copy(), self._offsets
        return StepOutcome(
            r[:n], float(r[o[0]]), flag in QP_OK, flag, self._task_rows(r, m), float(e_q), int(st[C.ST_ACTIVE]), names,
            r[o[1] : o[1] + 6 * n].reshape(6, n), float(r[o[0] + 1]),
        )  # fmt: skip

    def read_sphere(self) -> None:
        """The clearance sphere's distance of the last step into its constraint (``sphere.distance``, m)."""
        if self.sphere is not None:
            self.sphere.distance = float(self._sphere[6])

    def active_names(self) -> tuple[str, ...]:
        """The names of what bound the last step, in order (:data:`NAMES`)."""
        st = self._st
        key = int(st[C.ST_NAMES])
        names = self._names.get(key)
        if names is None:
            names = self._names[key] = tuple(NAMES[c] for c in self.arena["order"][: st[C.ST_ORDER]])
        return names

    def _extra_rows(self, ctx: StepContext, rows: int) -> int:
        """Rows of the constraints other than the built-in sphere and dampers, after theirs (Python)."""
        a, nx = self.arena, self._nx
        G, bl, bu, sense, codes, keys = a["G"], a["bl"], a["bu"], a["sense"], a["codes"], a["keys"]
        for con in self.constraints[self._builtin :]:
            Gc, h, names = con.rows(ctx)
            k = len(names)
            if rows + k > G.shape[0]:
                raise InvalidInput(
                    "the constraints added to a step give too many rows", field="constraints", value=rows + k,
                    expected=f"at most {EXTRA_ROWS} rows beyond the sphere's and the collision pairs'",
                )  # fmt: skip
            keys[rows : rows + k] = -1
            sense[nx + rows : nx + rows + k] = 0
            G[rows : rows + k, : nx - 1], G[rows : rows + k, nx - 1] = Gc, 0.0
            bu[nx + rows : nx + rows + k], bl[nx + rows : nx + rows + k] = h, -1e30
            codes[rows : rows + k] = [_CODE[nm] for nm in names]
            rows += k
        return rows


def _shapes(n: int, npairs: int, rows: int, ng: int, nj: int) -> dict[str, tuple[int, ...]]:
    """The arena's slots for n joint rates, the pairs, rows of G, geometries and joints."""
    nx, p1 = n + 1, max(npairs, 1)
    return {
        "frames": (2, 13), "q_ref": (n,), "kp": (3,), "ko": (3,), "tp": (K.T_SIZE,), "lim": (4, n), "sphere": (7,),
        "pairs": (npairs + 1, 3), "Jt": (6, n), "A": (6, n), "ff": (6,), "fb": (6,), "err": (7,), "H": (nx, nx),
        "f": (nx,), "bl": (nx + rows,), "bu": (nx + rows,), "G": (rows, nx), "warm": (n + 2 + npairs,), "D": (p1,),
        "W": (p1, 9), "par": (4,), "x": (nx,), "lam": (nx + rows,), "x2": (nx,), "lam2": (nx + rows,), "x3": (nx,),
        "lam3": (nx,), "bl3": (nx,), "bu3": (nx,), "shape_size": (ng, 3), "shape_place": (ng, 12),
        "field": (FIELD_SIZE,), "qp_settings": (32,), "out": (C.OUT_SIZE,), "guess": (p1, 3), "narrow": (NARROW_WORK,),
        "kind1": (1,),
        "sup": (nj, n), "near": (p1,), "bodies": (p1, 3), "codes": (rows,), "keys": (rows,), "order": (len(NAMES),),
        "bits": (len(NAMES),), "shape_kind": (ng,), "shape_joint": (ng,), "pair_geoms": (p1, 2), "pair_mode": (p1,),
        "fallback": (p1,), "qp_problem": (32,), "qp_result": (32,), "state": (C.STATE_SIZE,), "P": (nj, 12),
        "Jw": (6, n), "chain": (n, CHAIN_COLUMNS), "chain_kinds": (n, 2),
        "sense": (nx + rows,), "sense3": (nx,),
    }  # fmt: skip
