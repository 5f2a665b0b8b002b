"""Closed-loop IK over a sampled task with the augmented Jacobian (chapter 5, appendix A).

* :func:`solve_thesis`: forward Euler (5.39) over the sampled task, exactly as the thesis;
* :func:`solve_accurate`: classical Runge-Kutta 4 on qdot = f(t, q) of (5.38) with the
  continuous-time task (exact omega_d and q7dot_d);
* :func:`solve` picks one; :func:`run_spec` runs a task file end to end.

Both stop by the one rule of :mod:`robosculpt.ik.failure` (near-singular J_aug, a
non-finite value, a joint limit, a task error past its bound) and keep the
trajectory up to the last good sample. By default the matching
:class:`~robosculpt.errors.RobosculptError` is raised with the partial result as
``error.result``; pass ``on_failure="return"`` to get the result instead.
``fallback="dls"`` continues through near-singularities with damped least squares,
flagged per sample.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidInput
from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec, DesiredState, Task
from . import _kernels as K
from .failure import failure_error
from .initial import InitialConfiguration, initial_configuration
from .loop import Buffers, integrate
from .online import warmup
from .qp import ConstrainedSettings, check_formulation, constrained_start, solve_constrained, tracks_setpoint
from .result import IKResult
from .settings import Gains, KernelParams, check_integrator, check_robot_and_task, gains_from_task
from .steppers import EulerStepper, RK4Stepper
from .table import read_ik

__all__ = ["solve", "solve_thesis", "solve_accurate", "run_spec", "SpecRun", "ON_FAILURE"]

#: ``raise``: a stopped run raises its error (``error.result`` holds the partial result); ``return``: it is returned.
ON_FAILURE = ("raise", "return")
Progress = Callable[[int, int], None]


#: Largest magnitude (m, m/s, rad/s) a desired value may have: past it a task is garbage, and the
#: rates it produces would overflow the trajectory's derivatives.
MAX_DESIRED = 1e9


def _desired(task_like: Task | DesiredState, field: str, rows_per_sample: int = 1) -> np.ndarray:
    """Packed desired rows, refusing NaN, inf and absurd magnitudes (the boundary of the kernels).

    ``rows_per_sample`` is 2 for the accurate integrator's half-step grid, so that the message
    names the sample (and its time), not the row.
    """
    D = K.pack_desired(task_like.p, task_like.R, task_like.v, task_like.w, task_like.q7, task_like.q7dot)
    good = np.isfinite(D).all(axis=1) & (np.abs(D) <= MAX_DESIRED).all(axis=1)
    if not good.all():
        row = int(np.flatnonzero(~good)[0])
        k = row // rows_per_sample
        time = float(np.asarray(task_like.t)[row])
        raise InvalidInput(
            "the desired task holds NaN, inf or a value past 1e9 (m, m/s, rad/s)",
            field=field,
            value=f"sample {k}",
            expected="finite values of physical size",
            time=time,
            index=k,
        )
    return D


def _setup(
    robot: Robot, task: Task, q0: ArrayLike | None, gains: Gains | None, on_failure: str, options: dict[str, Any]
) -> tuple[Gains, KernelParams, np.ndarray]:
    """Validated (gains, kernel parameters, q0) of a run; compiles the kernels outside the loop."""
    if on_failure not in ON_FAILURE:
        raise InvalidInput("unknown failure handling", field="on_failure", value=on_failure, expected="'raise' or 'return'")
    gains = gains or Gains()
    params = KernelParams.for_robot(robot, gains, **options)
    warmup(robot)
    if q0 is None:
        q0 = initial_configuration(robot, task).q
    return gains, params, robot.check_q(q0, within_limits=True, field="q0")


def _finish(result: IKResult, on_failure: str) -> IKResult:
    if result.failure is not None and on_failure == "raise":
        raise failure_error(result.failure, result=result)
    return result


def solve_thesis(
    robot: Robot,
    task: Task,
    q0: ArrayLike | None = None,
    gains: Gains | None = None,
    *,
    on_failure: str = "raise",
    time_steps: bool = False,
    progress: Progress | None = None,
    **options: Any,
) -> IKResult:
    """Forward-Euler integration of (5.39) over a sampled task, as in the thesis (:class:`EulerStepper`).

    Args:
        robot: The robot.
        task: The sampled task (uses v, w by (5.26), q7, q7dot forward difference).
        q0: Initial configuration; default :func:`initial_configuration` from q_mid.
        gains: :class:`Gains` (default unit gains; ``Gains.uniform(0)`` is open loop).
        on_failure: ``"raise"`` (error carries ``.result``) or ``"return"``.
        time_steps: Time every step (for the median step time); otherwise the
            median is the total loop time divided by the steps.
        progress: Optional callable ``progress(k, n)`` called every 1000 steps.
        **options: ``sigma_threshold``, ``fallback`` ("dls"), ``damping``,
            ``position_error_bound``, ``orientation_error_bound`` (:meth:`KernelParams.for_robot`).
    """
    check_robot_and_task(robot, task)
    gains, params, q0 = _setup(robot, task, q0, gains, on_failure, options)
    D = _desired(task, "task")
    buf = Buffers.allocate(task.n, 7)
    buf.Q[0] = q0
    stepper = EulerStepper(robot, params, D, buf, task.dt, task.t)
    result = integrate(stepper, task, gains, robot, time_steps=time_steps, progress=progress)
    return _finish(result, on_failure)


def solve_accurate(
    robot: Robot,
    task: Task,
    q0: ArrayLike | None = None,
    gains: Gains | None = None,
    *,
    on_failure: str = "raise",
    progress: Progress | None = None,
    **options: Any,
) -> IKResult:
    """Classical Runge-Kutta 4 on qdot = f(t, q) of (5.38) with the continuous-time task (:class:`RK4Stepper`).

    The desired state at t_k, t_k + dt/2 and t_{k+1} comes from
    :meth:`TaskSpec.evaluate` (analytic p, v, R, exact omega_d and q7dot_d).
    Errors, rates and sigma are reported at the samples t_k. Arguments as
    :func:`solve_thesis`.
    """
    check_robot_and_task(robot, task)
    gains, params, q0 = _setup(robot, task, q0, gains, on_failure, options)
    n, dt = task.n, task.dt
    D = _desired(task.spec.evaluate(np.arange(2 * n - 1) * (0.5 * dt)), "task", rows_per_sample=2)
    buf = Buffers.allocate(n, 7)
    buf.Q[0] = q0
    stepper = RK4Stepper(robot, params, D, buf, dt, task.t)
    return _finish(integrate(stepper, task, gains, robot, progress=progress), on_failure)


def solve(
    robot: Robot,
    task: Task | AnyTaskSpec,
    q0: ArrayLike | None = None,
    gains: Gains | None = None,
    *,
    integrator: str = "thesis",
    **kwargs: Any,
) -> IKResult:
    """Track a task with the thesis (Euler) or the accurate (RK4) integrator; see the module docstring."""
    check_robot_and_task(robot, task, spec=True)
    check_integrator(integrator)
    if not isinstance(task, Task):  # a specification: sample it
        task = task.sample()
    fn = solve_thesis if integrator == "thesis" else solve_accurate
    return fn(robot, task, q0, gains, **kwargs)


@dataclass(frozen=True)
class SpecRun:
    """What :func:`run_spec` did: the initial configuration and the IK result."""

    initial: InitialConfiguration
    result: IKResult


def check_constrained_integrator(integrator: str | None, table_integrator: str) -> None:
    """Refuse an integrator the constrained formulation would not use: its step is forward Euler on the QP's rate
    (q += qdot dt, the path time by alpha dt), so ``accurate`` (RK4), given or in the task's ``[ik]`` table, would be
    silently ignored. For finer tracking raise the task's rate (``--rate``) or the gains."""
    field, value = ("integrator", integrator) if integrator is not None else ("ik.integrator", table_integrator)
    if value != "thesis":
        raise InvalidInput(
            "the constrained formulation steps q += qdot dt itself (forward Euler on the QP's rate); "
            "for finer tracking raise the rate or the gains",
            field=field,
            value=value,
            expected="thesis (or no integrator) with formulation = constrained",
        )


def free_stroke(spec: AnyTaskSpec) -> AnyTaskSpec:
    """``spec`` with no bound on q7_d (a run that does not track the set-point)."""
    keep = {"plan": spec.layer_plan} if hasattr(spec, "layer_plan") else {}  # a mesh task keeps its planned path
    return replace(spec, stroke=(-np.inf, np.inf), **keep)  # type: ignore[type-var]


def run_spec(
    robot: Robot,
    spec: AnyTaskSpec,
    *,
    integrator: str | None = None,
    gains: Gains | None = None,
    guess: ArrayLike | None = None,
    starts: int = 1,
    fallback: str | None = None,
    progress: Progress | None = None,
    formulation: str | None = None,
    constrained: ConstrainedSettings | None = None,
) -> SpecRun:
    """A task file end to end: sample, initial configuration (section 5.3), then :func:`solve`.

    Settings left as None come from the task's ``[ik]`` table (``formulation``, ``integrator``,
    the three gains, ``initial_guess``, the constrained keys), else the defaults (the augmented
    formulation with the thesis integrator, K = 1, q_mid). ``formulation="constrained"`` runs
    :func:`~robosculpt.ik.solve_constrained` with ``constrained`` (default: from ``[ik]``).
    A run that stops early is returned (``result.failure``), not raised.
    """
    check_robot_and_task(robot, spec, spec=True)
    table = read_ik(spec.ik)
    formulation = check_formulation(formulation or table.formulation)
    spec = spec.for_robot(robot)
    gains = gains if gains is not None else gains_from_task(spec)
    guess = guess if guess is not None else table.initial_guess
    if formulation == "constrained":
        check_constrained_integrator(integrator, table.integrator)
        settings = constrained or ConstrainedSettings.from_table(table)
        if not tracks_setpoint(robot, settings):  # no q7_d row: its stroke check is not this robot's concern
            spec = free_stroke(spec)
        task = spec.sample()
        start = constrained_start(robot, task, settings, gains, guess)
        result = solve_constrained(robot, task, start.q, gains, settings, on_failure="return", progress=progress)
        return SpecRun(replace(start, sigma_min=float(result.sigma[0, -1])), result)
    integrator = check_integrator(integrator or table.integrator)
    task = spec.sample()
    init = initial_configuration(robot, task, guess, starts=starts)
    result = solve(robot, task, init.q, gains, integrator=integrator, on_failure="return", fallback=fallback, progress=progress)
    _record_mesh_head(result)
    return SpecRun(init, result)


def _record_mesh_head(result: IKResult) -> None:
    """A task's mesh head recorded in its run (as the constrained run records it), so that later commands judge the
    run with that head and never read the file it came from; a run with the ellipsoid head gains nothing."""
    patient = result.task.spec.patient
    if patient and patient.get("mesh") is not None:
        from ..task.patient import PatientModel

        result.extras.update(PatientModel.for_cone(result.task.cone, patient).arrays())
