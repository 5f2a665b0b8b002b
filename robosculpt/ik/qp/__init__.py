"""The constrained formulation: each step a small dense QP in the joint rates (beside the thesis's (5.39)).

In the order the data flows:

* :mod:`~robosculpt.ik.qp.settings`: :class:`ConstrainedSettings`, the weights, limits and choices of the step;
* :mod:`~robosculpt.ik.qp.terms`: the objective as terms (tracking the task rows A qdot = alpha ff + fb of ``full``,
  ``axis``, ``position``; the equality clearance; posture; path speed), each adding its part of (H, f);
* :mod:`~robosculpt.ik.qp.constraints`: joint limits, the clearance sphere, the collision dampers;
* :mod:`~robosculpt.ik.qp.broadphase`: per collision pair, how fast its distance can shrink (the broad phase);
* :mod:`~robosculpt.ik.qp.solver`: the dense QP solved with daqp from Python (the reference step's);
* :mod:`~robosculpt.ik.qp.daqp_native`: daqp's C function called from compiled code (the compiled step's QP);
* :mod:`~robosculpt.ik.qp.kinematics`: every joint's placement and Jacobian column in compiled code;
* :mod:`~robosculpt.ik.qp.placements`, :mod:`~robosculpt.ik.qp.jacobians`, :mod:`~robosculpt.ik.qp.kernels`:
  Pinocchio's placements read in place (where it computes them) and the numba kernels of the step's assembly;
* :mod:`~robosculpt.ik.qp.narrow`: the collision pairs' narrow phase in compiled code (GJK, a mesh head's field);
* :mod:`~robosculpt.ik.qp.arena`, :mod:`~robosculpt.ik.qp.compiled`: the step's arrays in three flat buffers and
  the one kernel call that runs the whole step over them;
* :mod:`~robosculpt.ik.qp.step`: one step, in compiled code, and what bound it;
* :mod:`~robosculpt.ik.qp.reference`: the same step in NumPy (the tests' reference);
* :mod:`~robosculpt.ik.qp.path`, :mod:`~robosculpt.ik.qp.batch`: the desired sample at a path time and the run's
  loop, many steps a kernel call;
* :mod:`~robosculpt.ik.qp.stepper`: that loop as a :class:`~robosculpt.ik.loop.Stepper` over the path time;
* :mod:`~robosculpt.ik.qp.run`: the initial configuration and the run (:func:`~robosculpt.ik.loop.integrate`).
"""

from .constraints import ACTIVE_BITS, sphere_clearance
from .run import constrained_initial, constrained_start, solve_constrained, start_error, tracks_setpoint
from .settings import CLEARANCES, FORMULATIONS, ROWS, ConstrainedSettings, check_formulation, parse_locks
from .stepper import MAX_STEP_FACTOR, QPStepper, desired_at

__all__ = [
    "ConstrainedSettings",
    "CLEARANCES",
    "FORMULATIONS",
    "ROWS",
    "ACTIVE_BITS",
    "check_formulation",
    "parse_locks",
    "sphere_clearance",
    "solve_constrained",
    "constrained_initial",
    "constrained_start",
    "start_error",
    "tracks_setpoint",
    "QPStepper",
    "desired_at",
    "MAX_STEP_FACTOR",
]
