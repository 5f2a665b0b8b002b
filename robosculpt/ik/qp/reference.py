"""Today's constrained step in plain Python and NumPy: the reference the compiled step is checked against.

:class:`PythonStep` is the step as it was before :mod:`robosculpt.ik.qp.kernels` (issue 25): every block
built with NumPy from Pinocchio's per-call accessors and coal's per-pair results. The package runs
:class:`~robosculpt.ik.qp.step.ConstrainedStep`; this one stays so that tests compare the two on the same
configurations (same active sets, rates within the QP's tolerance), and as the readable statement of the
step's mathematics (:mod:`robosculpt.ik.qp.settings`).
"""

from __future__ import annotations

import numpy as np

from ...model.robot import Robot
from ...task.cone.cavity import Cone
from ...task.patient import PatientModel
from ..settings import Gains
from .constraints import ACTIVE_BITS, StepContext, step_constraints
from .settings import ConstrainedSettings
from .solver import solve_qp
from .step import ON_PATH, Desired, StepOutcome
from .terms import task_rows

__all__ = ["PythonStep"]


def _residual(A: np.ndarray, fb: np.ndarray, x: np.ndarray) -> float:
    return float(np.abs(A @ x - fb).max())


class PythonStep:
    """The QP step for one robot, cavity and patient, in Python (the module docstring)."""

    def __init__(
        self,
        robot: Robot,
        cone: Cone | None,
        patient: PatientModel | None,
        gains: Gains,
        settings: ConstrainedSettings,
        q_ref: np.ndarray,
    ) -> None:
        self.robot = robot
        self.gains = gains
        self.settings = settings
        self.q_ref = np.array(q_ref, dtype=float)
        bound = step_constraints(robot, cone, patient, settings, self.q_ref)
        self.limits, self.constraints = bound.limits, bound.constraints
        self.sphere, self.collisions = bound.sphere, bound.collisions
        self.has_clearance_joint = bound.has_clearance_joint

    def step(self, q: np.ndarray, dt: float, time: float, d: Desired, *, feed_forward: bool = True) -> StepOutcome:
        """The QP step at q towards the desired sample ``d``; ``feed_forward=False`` holds alpha at 0."""
        import pinocchio as pin

        r, st, g = self.robot, self.settings, self.gains
        n = r.nq
        pin.computeJointJacobians(r.model, r.data, q)
        pin.updateFramePlacements(r.model, r.data)
        M = r.data.oMf[r.tool_id]
        J = np.reshape(pin.getFrameJacobian(r.model, r.data, r.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED), (6, n))
        rows = task_rows(st.rows, J, M.rotation, M.translation, d.p, d.R, d.v, d.w, g.position, g.orientation)
        A = np.hstack([rows.A, -rows.ff[:, None]])
        H = A.T @ A
        f = -A.T @ rows.fb
        e_q = d.q7 - q[-1] if self.has_clearance_joint else 0.0
        if st.clearance == "equality" and self.has_clearance_joint:
            a = np.zeros(n + 1)
            a[n - 1], a[n] = 1.0, -d.q7dot
            H += st.prismatic_weight * np.outer(a, a)
            f -= st.prismatic_weight * a * (g.prismatic * e_q)
        H[:n, :n] += st.posture_weight * np.eye(n)
        f[:n] -= st.posture_weight * st.posture_gain * (self.q_ref - q)
        H[n, n] += st.speed_weight
        f[n] -= st.speed_weight
        ctx = StepContext(r, q, dt, time)
        lo, hi = self.limits.bounds(ctx)
        blocks = [c.rows(ctx) for c in self.constraints]
        names = [nm for _, _, ns in blocks for nm in ns]
        G = np.hstack([np.vstack([b[0] for b in blocks] + [np.zeros((0, n))]), np.zeros((len(names), 1))])
        h = np.concatenate([b[1] for b in blocks] + [np.zeros(0)])
        lower, upper = np.append(lo, 1.0 if feed_forward else 0.0), np.append(hi, 1.0 if feed_forward else 0.0)
        sol = solve_qp(H, f, lower, upper, G, h)  # first at full speed (alpha = 1) ...
        if feed_forward and (not sol.ok or self._held_off(H, f, A, rows.fb, sol.x, n)):
            lower[n] = 0.0  # ... and only when the constraints keep the tool off its path, let alpha drop
            slowed = solve_qp(H, f, lower, upper, G, h)
            sol = slowed if slowed.ok or not sol.ok else sol
        qdot, alpha = sol.x[:n].copy(), float(sol.x[n])
        qdot[self.limits.locked] = 0.0  # exactly: the QP's tolerance would let a locked joint creep
        if alpha > 1.0 - 1e-12 and feed_forward:
            alpha = 1.0
        active, active_names = self._active(sol.multipliers, lo, hi, qdot, names, n)
        x = np.append(qdot, alpha)
        return StepOutcome(qdot, alpha, sol.ok, sol.exitflag, rows, float(e_q), active, active_names, J, _residual(A, rows.fb, x))

    def _held_off(self, H: np.ndarray, f: np.ndarray, A: np.ndarray, fb: np.ndarray, x: np.ndarray, n: int) -> bool:
        """True when the limits and constraints keep the tool off its path at full speed: the residual is
        above that of the unconstrained fit (0 for a robot that can follow the rows; the least-squares
        residual of one with fewer joints than rows, which slowing down must not trade for)."""
        r = _residual(A, fb, x)
        if r <= ON_PATH:
            return False
        wide = np.where(self.limits.locked, 0.0, 1e30)  # locked joints stay out of the fit
        lower, upper = np.append(-wide, 1.0), np.append(wide, 1.0)
        free = solve_qp(H, f, lower, upper, np.zeros((0, n + 1)), np.zeros(0))
        return (not free.ok) or r > _residual(A, fb, free.x) + ON_PATH

    def _active(
        self, lam: np.ndarray, lo: np.ndarray, hi: np.ndarray, qdot: np.ndarray, names: list[str], n: int
    ) -> tuple[int, tuple[str, ...]]:
        active = 0
        found: list[str] = []
        bound = np.abs(lam[:n]) > 1e-12
        at_speed = np.abs(np.abs(qdot) - self.limits.v_max) <= 1e-12
        if np.any(bound & at_speed):
            active |= ACTIVE_BITS["joint_velocity"]
            found.append("joint_velocity")
        if np.any(bound & ~at_speed & ~self.limits.locked):
            active |= ACTIVE_BITS["joint_position"]
            found.append("joint_position")
        for k, name in enumerate(names):
            if lam[n + 1 + k] > 1e-12:
                active |= ACTIVE_BITS[name]
                found.append(name)
        return active, tuple(dict.fromkeys(found))
