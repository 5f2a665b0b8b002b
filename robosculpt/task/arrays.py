"""The neutral task arrays below every cavity kind: :class:`Task`, :class:`DesiredState`, :class:`AnyTaskSpec`.

A task specification of any kind (the thesis's cone, :mod:`robosculpt.task.cone`; a mesh cavity milled in
layers, :mod:`robosculpt.task.mesh`) has the interface of :class:`AnyTaskSpec` that the IK, the analyses and
the views use, and samples into a :class:`Task` of arrays. Desired velocities: ``w`` is the forward
difference (5.26) and ``q7dot`` the forward difference of q7_d, the last sample repeating the one before
(CONVENTIONS.md), so the thesis integrator keeps the prismatic error exactly zero; ``w_exact`` and
``q7dot_exact`` are the analytic rates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .. import schema
from ..errors import InfeasibleTask

if TYPE_CHECKING:
    from ..model.robot import Robot
    from .cone.cavity import Cone

__all__ = ["Angles", "DesiredState", "Task", "AnyTaskSpec", "forward_difference", "forward_difference_omega", "raise_violation"]


@dataclass(frozen=True)
class Angles:
    """theta, phi, alpha (rad) and their time derivatives (rad/s), each shape (N,)."""

    theta: np.ndarray
    phi: np.ndarray
    alpha: np.ndarray
    theta_dot: np.ndarray
    phi_dot: np.ndarray
    alpha_dot: np.ndarray


@dataclass(frozen=True)
class DesiredState:
    """Continuous-time desired task at times t (N,): the inputs of (5.38).

    Attributes:
        t: times (s); p: positions (N,3) m; R: rotations (N,3,3); v: dp/dt (N,3) m/s;
        w: exact angular velocity (N,3) rad/s; q7: prismatic set-point (N,) m;
        q7dot: its exact rate (N,) m/s; angles: theta, phi, alpha and rates;
        p_section: positions in the section frame (N,3) m.
    """

    t: np.ndarray
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    q7: np.ndarray
    q7dot: np.ndarray
    angles: Angles
    p_section: np.ndarray


@dataclass(frozen=True)
class Task:
    """A sampled task (section 4.2): arrays over N = duration * rate + 1 samples.

    Array names match the ``robosculpt task`` output file (:mod:`robosculpt.schema`).
    """

    spec: AnyTaskSpec
    t: np.ndarray
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    q7: np.ndarray
    q7dot: np.ndarray
    w_exact: np.ndarray
    q7dot_exact: np.ndarray
    edge_clearance: np.ndarray
    crossing_depth: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    alpha: np.ndarray
    #: Arrays beyond the thesis's, written with the others (a mesh task's layers, clearances and meshes).
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        return 1.0 / self.spec.rate

    @property
    def cone(self) -> Cone:
        return self.spec.cone

    def arrays(self) -> dict[str, np.ndarray]:
        """The named arrays written by ``robosculpt task`` (the ``task`` kind of :mod:`robosculpt.schema`)."""
        out: dict[str, np.ndarray] = {
            schema.T: self.t,
            schema.P: self.p,
            schema.R: self.R,
            schema.V: self.v,
            schema.W: self.w,
            schema.Q7: self.q7,
            schema.Q7DOT: self.q7dot,
            schema.EDGE_CLEARANCE: self.edge_clearance,
            schema.CROSSING_DEPTH: self.crossing_depth,
            schema.W_EXACT: self.w_exact,
            schema.Q7DOT_EXACT: self.q7dot_exact,
            schema.THETA: self.theta,
            schema.PHI: self.phi,
            schema.ALPHA: self.alpha,
        }
        out[schema.TASK_NAME] = np.array(self.spec.name)
        out.update(self.cone.arrays())
        out.update(self.extras)
        out[schema.KIND] = np.array(schema.TASK.kind)
        return out

    def summary(self) -> dict[str, Any]:
        return {
            "samples": self.n,
            "duration_s": float(self.t[-1]),
            "rate_hz": self.spec.rate,
            "min_edge_clearance_m": float(self.edge_clearance.min()),
            "min_crossing_depth_m": float(self.crossing_depth.min()),
            "q7_min_m": float(self.q7.min()),
            "q7_max_m": float(self.q7.max()),
            "sphere_radius_m": self.spec.cone.sphere_radius,
        }


def raise_violation(
    name: str, t: np.ndarray, message: str, idx: np.ndarray, worst: int, what: str, value: float, tail: str
) -> None:
    """Raise :class:`InfeasibleTask`: ``message`` at the samples ``idx`` (the first five times), the worst value and ``tail``."""
    times = ", ".join(f"{t[i]:.4g}" for i in idx[:5]) + (" ..." if idx.size > 5 else "")
    raise InfeasibleTask(
        f"{message} at {idx.size} of {t.size} samples (t = {times} s; worst {what} = "
        f"{value:.4g} at t = {t[worst]:.4g} s, {tail})",
        field=name,
        time=float(t[idx[0]]),
        index=int(idx[0]),
    )


def forward_difference_omega(R: np.ndarray, dt: float) -> np.ndarray:
    """omega_d by (5.26): 1/(2 dt) sum over columns of c_k x c_{k+1}; last sample repeats the one before."""
    w = np.empty((R.shape[0], 3))
    if R.shape[0] == 1:
        w[:] = 0.0
        return w
    w[:-1] = np.cross(R[:-1], R[1:], axis=-2).sum(axis=-1) / (2.0 * dt)
    w[-1] = w[-2]
    return w


def forward_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x[k+1] - x[k]) / dt, the last sample repeating the one before (CONVENTIONS.md)."""
    out = np.empty_like(x)
    if x.shape[0] == 1:
        out[:] = 0.0
        return out
    out[:-1] = (x[1:] - x[:-1]) / dt
    out[-1] = out[-2]
    return out


@runtime_checkable
class AnyTaskSpec(Protocol):
    """A task specification: named, sampled at ``rate`` (Hz) over ``duration`` (s), with its ``[ik]`` and ``[patient]``."""

    @property
    def name(self) -> str: ...

    @property
    def rate(self) -> float: ...

    @property
    def ik(self) -> dict[str, Any]: ...

    @property
    def patient(self) -> dict[str, Any]: ...

    @property
    def stroke(self) -> tuple[float, float]: ...

    @property
    def check(self) -> bool: ...

    @property
    def cone(self) -> Cone:
        """The cone of the task, or of the mesh cavity's access frame (the head is placed at it)."""

    @property
    def duration(self) -> float: ...

    @property
    def samples(self) -> int: ...

    def evaluate(self, t: ArrayLike) -> DesiredState:
        """The desired task at times t (s), vectorised."""

    def sample(self, check: bool | None = None) -> Task:
        """The task's arrays at its rate."""

    def with_rate(self, rate: float) -> AnyTaskSpec: ...

    def with_ik(self, ik: dict[str, Any]) -> AnyTaskSpec: ...

    def for_robot(self, robot: Robot) -> AnyTaskSpec: ...

    def with_cone(self, **changes: Any) -> AnyTaskSpec: ...
