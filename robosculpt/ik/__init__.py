"""Closed-loop inverse kinematics (chapter 5): settings, the kernel step, integrators, results.

* :func:`initial_configuration` (section 5.3), then :func:`solve` with the thesis
  integrator (forward Euler (5.39)) or the accurate one (RK4 on (5.38));
* :mod:`robosculpt.ik.loop`: one :func:`integrate` over a :class:`Stepper` (:class:`EulerStepper`,
  :class:`RK4Stepper`, the constrained :class:`~robosculpt.ik.qp.QPStepper`) with the one stopping rule;
* :class:`OnlineIK`: one desired sample in, the next q out, by the same steppers;
* :class:`KernelParams`, :class:`Status` and :mod:`robosculpt.ik.failure`: the named
  protocol between the Python loops and the numba step;
* :mod:`robosculpt.ik.qp`: the constrained formulation (a QP a step: limits, clearance, collisions).

Imports neither :mod:`robosculpt.view` nor :mod:`robosculpt.cli`.
"""

from .failure import Failure, describe, failure_error, stopping_point
from .initial import InitialConfiguration, initial_configuration
from .integrators import ON_FAILURE, SpecRun, run_spec, solve, solve_accurate, solve_thesis
from .loop import Buffers, Stepper, integrate
from .online import OnlineIK, StepResult, StepState
from .qp import (
    CLEARANCES,
    FORMULATIONS,
    ROWS,
    ConstrainedSettings,
    check_formulation,
    constrained_initial,
    parse_locks,
    solve_constrained,
    sphere_clearance,
)
from .result import IKResult
from .settings import (
    DLS_DAMPING,
    FALLBACKS,
    INTEGRATORS,
    LIMIT_TOLERANCE,
    ORIENTATION_ERROR_BOUND,
    POSITION_ERROR_BOUND,
    SIGMA_THRESHOLD,
    Gains,
    KernelParams,
    Status,
    check_integrator,
    gains_from_task,
)
from .steppers import EulerStepper, RK4Stepper
from .table import IK_KEYS, IKTable, read_ik

__all__ = [
    "IKTable",
    "IK_KEYS",
    "read_ik",
    "ConstrainedSettings",
    "solve_constrained",
    "constrained_initial",
    "parse_locks",
    "check_formulation",
    "sphere_clearance",
    "FORMULATIONS",
    "CLEARANCES",
    "ROWS",
    "Gains",
    "KernelParams",
    "Status",
    "Failure",
    "IKResult",
    "InitialConfiguration",
    "OnlineIK",
    "Buffers",
    "Stepper",
    "integrate",
    "EulerStepper",
    "RK4Stepper",
    "StepResult",
    "StepState",
    "SpecRun",
    "initial_configuration",
    "solve",
    "solve_thesis",
    "solve_accurate",
    "run_spec",
    "gains_from_task",
    "check_integrator",
    "stopping_point",
    "describe",
    "failure_error",
    "SIGMA_THRESHOLD",
    "POSITION_ERROR_BOUND",
    "ORIENTATION_ERROR_BOUND",
    "DLS_DAMPING",
    "LIMIT_TOLERANCE",
    "INTEGRATORS",
    "FALLBACKS",
    "ON_FAILURE",
]
