"""The constrained formulation over a task: the initial configuration, the run, the result.

The run is :func:`~robosculpt.ik.loop.integrate` over the :class:`~robosculpt.ik.qp.stepper.QPStepper`:
each step the QP of :class:`~robosculpt.ik.qp.step.ConstrainedStep` at the desired sample of the path
time tau, then q += qdot dt and tau += alpha dt. The run file adds ``alpha``, ``path_time``,
``err_axis``, ``task_residual`` (the rows' least-squares residual: a robot with fewer joints than
rows, or a path the constraints forbid), ``active`` (bits of :data:`~robosculpt.ik.qp.constraints.ACTIVE_BITS`) and
``min_distance_arm_head|arm_table|self`` (lower bounds of the group minima, exact below the
influence distance) to the arrays of ``robosculpt ik``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from ...model.robot import Robot
from ...task.arrays import Task
from ...task.patient import PatientModel
from ..failure import failure_error
from ..initial import InitialConfiguration, initial_configuration
from ..loop import integrate
from ..result import IKResult
from ..settings import Gains, check_robot_and_task
from .settings import ConstrainedSettings
from .step import ConstrainedStep
from .stepper import QPStepper, desired_at

__all__ = ["solve_constrained", "constrained_initial", "constrained_start", "start_error", "tracks_setpoint"]

#: How far (m) beyond the safety margin the initial configuration is pushed, where the freedom allows.
INITIAL_CLEARANCE = 5e-4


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
    d = desired_at(task, 0.0)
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
    stepper = QPStepper(robot, task.cone, patient, gains, settings, q, task.dt, task)
    result = integrate(stepper, task, gains, robot, time_steps=True, progress=progress)
    if patient is not None and patient.head is not None:  # a mesh head: recorded, so that later commands judge with it
        result.extras.update(patient.arrays())
    if result.failure is not None and on_failure == "raise":
        raise failure_error(result.failure, result=result)
    return result
