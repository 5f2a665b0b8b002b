"""The constrained formulation over a task: the initial configuration, the loop, the result.

The loop of :mod:`robosculpt.ik.qp.settings`: each step the QP of
:class:`~robosculpt.ik.qp.step.ConstrainedStep` at the desired sample of the path time tau (the
sampled task where tau is a sample, :meth:`TaskSpec.evaluate` between samples when the path was
slowed), then q += qdot dt and tau += alpha dt. The run file adds ``alpha``, ``path_time``,
``err_axis``, ``task_residual`` (the rows' least-squares residual: a robot with fewer joints than
rows, or a path the constraints forbid), ``active`` (bits of :data:`~robosculpt.ik.qp.constraints.ACTIVE_BITS`) and
``min_distance_arm_head|arm_table|self`` (lower bounds of the group minima, exact below the
influence distance) to the arrays of ``robosculpt ik``.
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from ... import schema
from ...model.collision import GROUPS
from ...model.provenance import RobotRecord
from ...model.robot import Robot
from ...task.arrays import Task
from ...task.patient import PatientModel
from ..failure import Failure, failure_error
from ..initial import InitialConfiguration, initial_configuration
from ..result import IKResult, build_result
from ..settings import Gains, Status, check_robot_and_task
from .settings import ConstrainedSettings
from .step import ConstrainedStep, Desired

__all__ = ["solve_constrained", "constrained_initial", "constrained_start", "start_error", "tracks_setpoint"]

#: How far (m) beyond the safety margin the initial configuration is pushed, where the freedom allows.
INITIAL_CLEARANCE = 5e-4
#: Most steps a run may take, in task samples (a slowed path takes more steps than samples).
MAX_STEP_FACTOR = 20


def _desired(task: Task, tau: float) -> Desired:
    """The desired sample at path time tau: the task's sample where tau is one, else interpolated.

    Between samples k and k+1 (fraction f): positions, rates and q7 linearly, the rotation as
    R_k exp(f log(R_k^T R_k+1)) (the same rotation rate over the interval as (5.26) assumes).
    """
    x = tau * task.spec.rate
    i = int(np.floor(x + 1e-9))
    f = x - i
    if i >= task.n - 1 or f < 1e-9:
        i = min(i, task.n - 1)
        return Desired(task.p[i], task.R[i], task.v[i], task.w[i], float(task.q7[i]), float(task.q7dot[i]))
    import pinocchio as pin

    R = task.R[i] @ pin.exp3(f * pin.log3(task.R[i].T @ task.R[i + 1]))

    def lerp(a: np.ndarray) -> np.ndarray:
        return (1.0 - f) * a[i] + f * a[i + 1]

    return Desired(lerp(task.p), R, lerp(task.v), lerp(task.w), float(lerp(task.q7)), float(lerp(task.q7dot)))


def _patient(task: Task, settings: ConstrainedSettings) -> PatientModel | None:
    return PatientModel.for_cone(task.cone, task.spec.patient) if settings.collisions else None


def constrained_initial(
    robot: Robot, task: Task, settings: ConstrainedSettings, gains: Gains, guess: ArrayLike | None = None, iterations: int = 4000
) -> np.ndarray:
    """A start on the task's first pose, inside the limits and clear of the patient where the freedom allows.

    RoBoSculpt's layout starts from :func:`initial_configuration` (section 5.3); other robots from the
    QP itself (alpha = 0, feedback only) from q_mid. Then the same step, at the task's rate with the
    feed-forward off, holds the pose while the dampers push the arm out of the margin.
    """
    return _start(robot, task, settings, gains, guess, iterations)[0]


def tracks_setpoint(robot: Robot, settings: ConstrainedSettings) -> bool:
    """Whether the run tracks the prismatic set-point q7_d of (4.20): the clearance row is an equality on a
    last joint that is prismatic and free (else q7_d and its stroke play no part)."""
    last = robot.joint_names[-1] if robot.nq else ""
    return settings.clearance == "equality" and bool(robot.nq and robot.is_prismatic[-1]) and last not in settings.locked


def start_error(robot: Robot, task: Task, settings: ConstrainedSettings, q: np.ndarray) -> float:
    """|e| of a start against the task's first sample, over the rows the run tracks: the position (m), the
    orientation (rad; for ``rows = axis`` the tool axis's angle, none for ``position``) and, where the
    set-point is tracked, q7_d - q7 (m)."""
    T = robot.fk(q)
    e = [float(np.linalg.norm(task.p[0] - T[:3, 3]))]
    if settings.rows == "full":  # the rotation angle of R_d R^T, by atan2 (exact near 0, unlike acos)
        D = task.R[0] @ T[:3, :3].T
        sin = 0.5 * float(np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]))
        e.append(float(np.arctan2(sin, 0.5 * (float(np.trace(D)) - 1.0))))
    elif settings.rows == "axis":
        a, b = task.R[0][:, 2], T[:3, 2]
        e.append(float(np.arctan2(np.linalg.norm(np.cross(a, b)), float(a @ b))))
    if tracks_setpoint(robot, settings):
        e.append(float(task.q7[0] - q[-1]))
    return float(np.linalg.norm(e))


def constrained_start(
    robot: Robot, task: Task, settings: ConstrainedSettings, gains: Gains, guess: ArrayLike | None = None
) -> InitialConfiguration:
    """:func:`constrained_initial` with its real error (:func:`start_error`) and the steps it took."""
    q, steps = _start(robot, task, settings, gains, guess, 4000)
    return InitialConfiguration(q, start_error(robot, task, settings, q), steps, float("nan"), 1)


def _start(
    robot: Robot, task: Task, settings: ConstrainedSettings, gains: Gains, guess: ArrayLike | None, iterations: int
) -> tuple[np.ndarray, int]:
    """(q, steps) of :func:`constrained_initial`: steps counts the DLS iterations, the reach and the push."""
    steps = 0
    q = robot.check_q(guess, field="initial_guess") if guess is not None else robot.q_mid
    for name, value in settings.locked.items():
        if value is not None:
            q[robot.joint_names.index(name)] = value
    if robot.is_robosculpt and not settings.locked:
        init = initial_configuration(robot, task, guess)
        q, steps = init.q, init.iterations
    d = _desired(task, 0.0)
    if not robot.is_robosculpt or settings.locked:
        reach = ConstrainedStep(robot, None, None, Gains.uniform(0.5), replace(settings, collisions=False), q)
        for _ in range(300):
            reach.q_ref = q  # the posture term only damps here: it must not pull back from the pose
            out = reach.step(q, 1.0, 0.0, d, feed_forward=False)
            q, steps = q + out.qdot, steps + 1
            if np.linalg.norm(out.rows.err_pos) + np.linalg.norm(out.rows.err_ori) < 1e-12:
                break
    step = ConstrainedStep(robot, task.cone, _patient(task, settings), gains, settings, q)
    dt = task.dt
    target = None
    if step.collisions is not None:  # push to a little beyond the margin, so that the run starts clear of it
        target = step.collisions.scene.margin + INITIAL_CLEARANCE
        step.collisions.scene.margin = target + INITIAL_CLEARANCE
    for k in range(iterations):
        out = step.step(q, dt, k * dt, d, feed_forward=False)
        clear = step.collisions is None or min(step.collisions.group_minimum(k * dt).values()) >= (target or 0.0)
        if (clear and (step.sphere is None or step.sphere.distance >= 0)) or not out.ok:
            break
        q, steps = q + out.qdot * dt, steps + 1
    return q, steps


def solve_constrained(
    robot: Robot,
    task: Task,
    q0: ArrayLike | None = None,
    gains: Gains | None = None,
    settings: ConstrainedSettings | None = None,
    *,
    on_failure: str = "raise",
    progress: Callable[[int, int], None] | None = None,
) -> IKResult:
    """Track ``task`` with the constrained formulation; see the module docstring."""
    check_robot_and_task(robot, task)
    settings = settings or ConstrainedSettings()
    gains = gains or Gains()
    q = constrained_initial(robot, task, settings, gains) if q0 is None else robot.check_q(q0, within_limits=True, field="q0")
    patient = _patient(task, settings)
    step = ConstrainedStep(robot, task.cone, patient, gains, settings, q)
    dt, n, end = task.dt, task.n, float(task.t[-1])
    cap = MAX_STEP_FACTOR * n
    N = robot.nq
    Q, QD, E, Jall = np.zeros((cap, N)), np.zeros((cap, N)), np.zeros((cap, 7)), np.zeros((cap, 6, N))
    extras = {
        schema.SPEED_SCALE: np.zeros(cap),
        schema.PATH_TIME: np.zeros(cap),
        schema.ERR_AXIS: np.zeros(cap),
        schema.TASK_RESIDUAL: np.zeros(cap),
        schema.ACTIVE: np.zeros(cap, dtype=np.int64),
        **{schema.min_distance(g): np.full(cap, np.inf) for g in GROUPS},
    }
    tau, slow_since, failure, kept = 0.0, None, None, cap
    step_times = np.zeros(cap)
    clock = wallclock.perf_counter
    start = clock()
    for k in range(cap):
        t_k = k * dt
        t0 = clock()
        out = step.step(q, dt, t_k, _desired(task, tau))
        step_times[k] = clock() - t0
        Q[k], QD[k], Jall[k] = q, out.qdot, out.J
        E[k, :3], E[k, 3:6], E[k, 6] = out.rows.err_pos, out.rows.err_ori, out.err_prismatic
        extras[schema.SPEED_SCALE][k], extras[schema.PATH_TIME][k], extras[schema.ERR_AXIS][k], extras[schema.ACTIVE][k] = (
            out.alpha,
            tau,
            out.rows.err_axis,
            out.active,
        )
        extras[schema.TASK_RESIDUAL][k] = out.residual
        if step.collisions is not None:
            for g, v in step.collisions.group_minimum(t_k).items():
                extras[schema.min_distance(g)][k] = v
        if not out.ok:
            kept = k + 1
            msg = f"no step meets the constraints (QP exit {out.exitflag}); active: {', '.join(out.active_names) or 'none'}"
            failure = Failure("infeasible", k, t_k, msg, Status.INFEASIBLE)
            break
        slow_since = (slow_since if slow_since is not None else t_k) if out.alpha < 0.01 else None
        if slow_since is not None and t_k - slow_since >= settings.stuck_after:
            kept = k + 1
            msg = (
                f"stuck: the path's speed stayed below 1 % for {settings.stuck_after:g} s at path time {tau:.6g} s; "
                f"active: {', '.join(out.active_names) or 'none'}"
            )
            hint = settings.stuck_hint(out.active_names)
            msg += f"; {hint}" if hint else ""
            failure = Failure("stuck", k, t_k, msg, Status.STUCK)
            break
        if tau >= end - 1e-12:
            kept = k + 1
            break
        q = q + out.qdot * dt
        on_grid = abs(tau - k * dt) < 1e-12  # no slowing so far: tau stays exactly on the task's samples
        tau = (k + 1) * dt if (out.alpha == 1.0 and on_grid) else min(tau + out.alpha * dt, end)
        if progress is not None and k % 1000 == 0:
            progress(min(int(tau * task.spec.rate), n), n)
    else:
        failure = Failure(
            "stuck", cap - 1, (cap - 1) * dt, f"the path did not end within {MAX_STEP_FACTOR} x its samples", Status.STUCK
        )
    total = wallclock.perf_counter() - start
    t = np.arange(kept) * dt
    jacobian = "augmented" if robot.is_robosculpt else "geometric"
    result = build_result(
        task,
        "constrained",
        gains,
        (Q, QD, E, Jall, np.zeros(cap, dtype=bool)),
        kept,
        failure,
        step_times[:kept],
        total,
        RobotRecord.of(robot),
        t=t,
        jacobian=jacobian,
        extras=extras,
    )
    if patient is not None and patient.head is not None:  # a mesh head: recorded, so that later commands judge with it
        result.extras.update(patient.arrays())
    if failure is not None and on_failure == "raise":
        raise failure_error(failure, result=result)
    return result
