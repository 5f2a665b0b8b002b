"""The one rule for where a run stops, what it keeps, and what it says (every stepper, batch and online).

A step at sample k reports a :class:`~robosculpt.ik.settings.Status`. When it failed:

* the sample k itself is bad (``SINGULAR``: no rate at q_k; ``NONFINITE``: a non-finite
  rate at q_k; ``ERROR_BOUND``: |e_p| or |e_o| at q_k past its bound): the run stops at
  sample k and keeps samples 0 .. k-1 (at least sample 0, q_0, whose rate the kernel
  set to 0);
* the next configuration is bad (``JOINT_LIMIT``, ``NONFINITE_NEXT``: q_{k+1} outside the
  limits or non-finite): the run stops at sample k+1 and keeps samples 0 .. k.

So a kept result never holds a non-finite joint value, rate or error, nor a configuration outside the
limits; the one non-finite number it can hold is the condition number of a kept sample whose
sigma_min(J_aug) is exactly 0 (inf: J_aug is singular there). An intermediate stage of the RK4 step
that fails stops the run at sample k+1 (q_{k+1} cannot be computed), keeping 0 .. k: as
``NONFINITE_NEXT`` for a non-finite stage rate, as ``SINGULAR`` (at k+1) for a singular stage.

The constrained formulation's own stops (``INFEASIBLE``: no rate meets the constraints at q_k;
``STUCK``: the path's speed stayed near 0, or the path did not end within the run's step budget)
stop the run at sample k and keep 0 .. k: q_k is inside the limits and clear of the margins, and
its row records the step that showed the run could not go on (its active set, its distances).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConstraintError, DivergenceError, JointLimitViolation, RobosculptError, SingularConfiguration
from .settings import KernelParams, Status

__all__ = ["Failure", "stopping_point", "describe", "failure_error"]


@dataclass(frozen=True)
class Failure:
    """Where and why a run stopped: kind, sample index, time (s), message and the step's status."""

    kind: str
    index: int
    time: float
    message: str
    status: Status = Status.OK


def stopping_point(status: Status, k: int) -> tuple[int, int]:
    """(index of the bad sample, samples kept) for a failed step at sample k (module docstring)."""
    if status.at_next_sample:
        return k + 1, k + 1
    if status in (Status.INFEASIBLE, Status.STUCK):
        return k, k + 1
    return k, max(k, 1)


_ERROR_CLASS: dict[Status, type[RobosculptError]] = {
    Status.SINGULAR: SingularConfiguration,
    Status.NONFINITE: DivergenceError,
    Status.NONFINITE_NEXT: DivergenceError,
    Status.JOINT_LIMIT: JointLimitViolation,
    Status.ERROR_BOUND: DivergenceError,
    Status.INFEASIBLE: ConstraintError,
    Status.STUCK: ConstraintError,
}


def describe(
    status: Status,
    index: int,
    time: float,
    params: KernelParams,
    joint_names: tuple[str, ...],
    *,
    sigma_min: float,
    error: np.ndarray,
    q_bad: np.ndarray,
) -> Failure:
    """The :class:`Failure` of a stopped run.

    Args:
        status: The failed step's status.
        index, time: The bad sample (from :func:`stopping_point`) and its time (s).
        params: The run's kernel parameters (thresholds, bounds, limits).
        joint_names: Names for the joint-limit message.
        sigma_min: sigma_min(J_aug) (or its bound) at the step.
        error: The 7 task errors (e_p, e_o, e_q) at the step.
        q_bad: The configuration that left the limits (``JOINT_LIMIT``).
    """
    if status is Status.SINGULAR:
        msg = (
            f"J_aug is near-singular: sigma_min = {sigma_min:.3g} < threshold {params.sigma_threshold:.3g} "
            "(use fallback='dls' / --dls to continue with damped least squares)"
        )
    elif status is Status.ERROR_BOUND:
        ep, eo = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:6]))
        msg = (
            f"task error grew past its bound: |e_p| = {ep:.3g} m (bound {params.position_error_bound:.3g}), "
            f"|e_o| = {eo:.3g} rad (bound {params.orientation_error_bound:.3g}); the step is unstable or the pose unreachable"
        )
    elif status is Status.JOINT_LIMIT:
        bad = params.outside_limits(q_bad)
        j = int(bad[0]) if bad.size else 0
        msg = f"joint {joint_names[j]} leaves its limits: {q_bad[j]:.6g} outside [{params.lower[j]:.6g}, {params.upper[j]:.6g}]"
    elif status is Status.NONFINITE:
        msg = "a non-finite joint rate appeared"
    else:
        msg = "a non-finite joint value appeared"
    return Failure(status.kind, int(index), float(time), msg, status)


def failure_error(failure: Failure, *, result: Any = None, state: Any = None) -> RobosculptError:
    """The :class:`~robosculpt.errors.RobosculptError` of a failure, carrying time, index and the result or state."""
    cls = _ERROR_CLASS.get(failure.status, RobosculptError)
    return cls(failure.message, time=failure.time, index=failure.index, result=result, state=state)
