"""The IK's settings, named: gains (5.36), the kernel parameters, the step status.

* :class:`Gains`: the diagonal K_p, K_o, K_q of the closed-loop law (5.35)-(5.38);
* :class:`KernelParams`: every number the numba step reads, with a name, validated
  once, packed by :meth:`KernelParams.pack` into the layout of :mod:`robosculpt.ik._layout`;
* :class:`Status`: what one step reports; :attr:`Status.failed` and
  :attr:`Status.at_next_sample` are the facts the one stopping rule of
  :mod:`robosculpt.ik.failure` reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._validate import finite_number, finite_vector, instance_of
from ..errors import InvalidInput
from . import _layout as L
from .table import INTEGRATORS, read_ik

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..task.arrays import AnyTaskSpec

__all__ = [
    "Gains",
    "KernelParams",
    "Status",
    "SIGMA_THRESHOLD",
    "POSITION_ERROR_BOUND",
    "ORIENTATION_ERROR_BOUND",
    "DLS_DAMPING",
    "LIMIT_TOLERANCE",
    "INTEGRATORS",
    "FALLBACKS",
    "gains_from_task",
    "check_integrator",
    "require_augmented",
]

#: sigma_min(J_aug) below this stops the integrator (or switches to DLS). J_aug
#: mixes m/rad (linear rows) and 1 (angular, prismatic rows); on Tasks 1 and 2
#: sigma_min stays above 0.03, and at q = 0 it is 0.
SIGMA_THRESHOLD = 1e-3
#: Default bounds on the task errors; past them the run is reported as diverging.
POSITION_ERROR_BOUND = 1e-3  # m
ORIENTATION_ERROR_BOUND = 1e-2  # rad
#: Damping (rad/s-scale, squared in the solve) of the damped-least-squares fallback.
DLS_DAMPING = 1e-2
#: A joint may pass its limit by this much (rad or m) before the run stops.
LIMIT_TOLERANCE = 1e-9
#: What to do at a near-singular J_aug: stop (None) or damped least squares.
FALLBACKS = (None, "dls")


class Status(IntEnum):
    """What one IK step reports (the kernel's codes, named)."""

    OK = L.STATUS_OK
    SINGULAR = L.STATUS_SINGULAR
    NONFINITE = L.STATUS_NONFINITE
    JOINT_LIMIT = L.STATUS_JOINT_LIMIT
    ERROR_BOUND = L.STATUS_ERROR_BOUND
    DLS = L.STATUS_DLS
    NONFINITE_NEXT = L.STATUS_NONFINITE_NEXT
    INFEASIBLE = L.STATUS_INFEASIBLE
    STUCK = L.STATUS_STUCK

    @property
    def failed(self) -> bool:
        """True for every status that stops a run."""
        return self not in (Status.OK, Status.DLS)

    @property
    def at_next_sample(self) -> bool:
        """True when the step's own sample k is good and the next configuration q_{k+1} is not."""
        return self in (Status.JOINT_LIMIT, Status.NONFINITE_NEXT)

    @property
    def kind(self) -> str:
        """The failure kind written to result files (``failure_kind``)."""
        return _KINDS[self]


_KINDS = {
    Status.OK: "ok",
    Status.DLS: "dls",
    Status.SINGULAR: "singular",
    Status.NONFINITE: "nonfinite",
    Status.NONFINITE_NEXT: "nonfinite",
    Status.JOINT_LIMIT: "joint_limit",
    Status.ERROR_BOUND: "error_bound",
    Status.INFEASIBLE: "infeasible",
    Status.STUCK: "stuck",
}


def _diagonal(value: object, name: str) -> np.ndarray:
    """A gain diagonal from one number (K I) or three numbers; bools, strings and other lengths are refused."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        arr = np.repeat(finite_number(value, name), 3)
    elif isinstance(value, (list, tuple, np.ndarray)) and len(value) == 3:
        if any(isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) for v in value):
            raise InvalidInput("gains must be numbers", field=name, value=value, expected="a number or 3 numbers (1/s)")
        arr = finite_vector(np.asarray(value, dtype=float), name, 3)
    else:
        raise InvalidInput("must be a number or 3 numbers", field=name, value=value, expected="K or [K_x, K_y, K_z] (1/s)")
    if np.any(arr < 0):
        raise InvalidInput("gains must not be negative", field=name, value=arr.tolist())
    return arr


@dataclass(frozen=True)
class Gains:
    """Diagonal gains of (5.36): K_p, K_o (1/s, 3 each) and K_q (1/s)."""

    position: np.ndarray = field(default_factory=lambda: np.ones(3))
    orientation: np.ndarray = field(default_factory=lambda: np.ones(3))
    prismatic: float = 1.0

    @classmethod
    def of(cls, kp: ArrayLike = 1.0, ko: ArrayLike = 1.0, kq: float = 1.0) -> Gains:
        """Gains from scalars or 3-vectors (diagonals); all must be finite and >= 0."""
        return cls(
            _diagonal(kp, "gain_position"),
            _diagonal(ko, "gain_orientation"),
            finite_number(kq, "gain_prismatic", nonneg=True),
        )

    @classmethod
    def uniform(cls, k: float) -> Gains:
        """K_p = K_o = k I and K_q = k (``uniform(0)`` is the open loop)."""
        return cls.of(k, k, k)

    def vector(self) -> np.ndarray:
        """(K_p, K_o, K_q) as 7 numbers, as result files store them."""
        return np.concatenate([self.position, self.orientation, [self.prismatic]])


@dataclass(frozen=True)
class KernelParams:
    """Every number the IK step reads, named (the kernel gets :meth:`pack`).

    Attributes:
        gains: K_p, K_o, K_q of (5.36).
        lower, upper: joint limits (rad, m), (7,) each.
        sigma_threshold: sigma_min(J_aug) below which the step is singular.
        position_error_bound: |e_p| (m) past which the run diverges.
        orientation_error_bound: |e_o| (rad) past which the run diverges.
        dls_damping: damping of the DLS fallback.
        dls: use the DLS fallback instead of stopping at a singularity.
        limit_tolerance: how far (rad, m) q may pass a limit.
    """

    gains: Gains
    lower: np.ndarray
    upper: np.ndarray
    sigma_threshold: float = SIGMA_THRESHOLD
    position_error_bound: float = POSITION_ERROR_BOUND
    orientation_error_bound: float = ORIENTATION_ERROR_BOUND
    dls_damping: float = DLS_DAMPING
    dls: bool = False
    limit_tolerance: float = LIMIT_TOLERANCE

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        gains: Gains,
        *,
        sigma_threshold: float = SIGMA_THRESHOLD,
        position_error_bound: float = POSITION_ERROR_BOUND,
        orientation_error_bound: float = ORIENTATION_ERROR_BOUND,
        fallback: str | None = None,
        damping: float = DLS_DAMPING,
    ) -> KernelParams:
        """Validated parameters for ``robot`` (7 joints, the last prismatic: the augmented IK's robot)."""
        require_augmented(robot)
        if fallback not in FALLBACKS:
            raise InvalidInput("unknown fallback", field="fallback", value=fallback, expected="None or 'dls'")
        return cls(
            gains=gains,
            lower=np.array(robot.limits.lower, dtype=float),
            upper=np.array(robot.limits.upper, dtype=float),
            sigma_threshold=finite_number(sigma_threshold, "sigma_threshold", nonneg=True),
            position_error_bound=finite_number(position_error_bound, "position_error_bound", positive=True),
            orientation_error_bound=finite_number(orientation_error_bound, "orientation_error_bound", positive=True),
            dls_damping=finite_number(damping, "damping", positive=True),
            dls=fallback == "dls",
        )

    def pack(self) -> np.ndarray:
        """The flat parameter vector of the kernels (layout in :mod:`robosculpt.ik._layout`)."""
        P = np.zeros(L.P_SIZE)
        P[L.P_KP : L.P_KP + 3] = self.gains.position
        P[L.P_KO : L.P_KO + 3] = self.gains.orientation
        P[L.P_KQ] = self.gains.prismatic
        P[L.P_LOWER : L.P_LOWER + 7] = self.lower
        P[L.P_UPPER : L.P_UPPER + 7] = self.upper
        P[L.P_SIGMA_THRESHOLD] = self.sigma_threshold
        P[L.P_POSITION_BOUND] = self.position_error_bound
        P[L.P_ORIENTATION_BOUND] = self.orientation_error_bound
        P[L.P_DLS_DAMPING] = self.dls_damping
        P[L.P_DLS_ENABLED] = 1.0 if self.dls else 0.0
        P[L.P_LIMIT_TOLERANCE] = self.limit_tolerance
        return P

    def outside_limits(self, q: np.ndarray) -> np.ndarray:
        """Indices of the joints of q beyond their limits by more than the tolerance."""
        tol = self.limit_tolerance
        return np.flatnonzero((q < self.lower - tol) | (q > self.upper + tol))


def require_augmented(robot: Robot) -> None:
    """Raise unless ``robot`` has the augmented IK's layout: 7 joints, the last one prismatic (section 5.1)."""
    if robot.nq != 7 or not robot.is_prismatic[-1]:
        kinds = "".join("P" if p else "R" for p in robot.is_prismatic)
        raise InvalidInput(
            "the augmented-Jacobian IK needs RoBoSculpt's layout: 7 joints, the last one prismatic",
            field="urdf",
            value=f"{robot.nq} joints ({kinds})",
            expected="7 joints (RRRRRRP)",
        )


def check_integrator(integrator: str) -> str:
    """Return ``integrator`` if it is one of :data:`INTEGRATORS`, else raise."""
    if integrator not in INTEGRATORS:
        raise InvalidInput("unknown integrator", field="integrator", value=integrator, expected=" or ".join(INTEGRATORS))
    return integrator


def gains_from_task(spec: AnyTaskSpec) -> Gains:
    """Gains of a task file's ``[ik]`` table (default 1), which is parsed (:func:`~robosculpt.ik.table.read_ik`)."""
    ik = read_ik(spec.ik)
    return Gains.of(ik.gain_position, ik.gain_orientation, ik.gain_prismatic)


def check_robot_and_task(robot: object, task: object, *, spec: bool = False) -> None:
    """Raise :class:`InvalidInput` unless ``robot`` is a :class:`~robosculpt.model.Robot` and ``task`` a sampled
    :class:`~robosculpt.task.Task` (``spec``: or a task specification, something with ``sample()`` and ``ik``)."""
    from ..model.robot import Robot
    from ..task.arrays import Task

    instance_of(robot, Robot, "robot", "a Robot (robosculpt.Robot.from_urdf)")
    if spec and not isinstance(task, Task):
        if not (callable(getattr(task, "sample", None)) and isinstance(getattr(task, "ik", None), dict)):
            raise InvalidInput(f"must be a Task or a TaskSpec, not {type(task).__name__}", field="task")
        return
    instance_of(task, Task, "task", "a sampled Task (TaskSpec.sample())")
