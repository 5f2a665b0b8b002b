"""The thesis's task (chapter 4, section 4.2): a cone, a section path, an orientation law, sampled in time.

:meth:`TaskSpec.sample` gives a :class:`~robosculpt.task.arrays.Task` of arrays; :meth:`TaskSpec.evaluate`
the continuous-time desired state at any times (the accurate integrator uses it). The task file's
``[cone]``, ``[path]`` and ``[orientation]`` tables are read by :mod:`robosculpt.task.cone.tables`.
Desired velocities: ``v`` is analytic; ``w`` is the forward difference (5.26) and ``q7dot`` the forward
difference of q7_d, the last sample repeating the one before (CONVENTIONS.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import finite_number
from ...errors import InvalidInput
from ..arrays import DesiredState, Task, forward_difference, forward_difference_omega, raise_violation
from .cavity import Cone
from .clearance import EdgeClearance, edge_clearance, prismatic_setpoint, prismatic_setpoint_rate
from .orientation import OrientationLaw
from .paths import Path as SectionPath

if TYPE_CHECKING:
    from ...model.robot import Robot


__all__ = ["TaskSpec", "SectionRim", "with_rate", "check_whole_steps", "DEFAULT_STROKE", "MAX_SAMPLES"]

#: Most samples a task may have (duration * rate + 1): about 40 min at 800 Hz, some 2 GB of arrays.
MAX_SAMPLES = 2_000_000
#: Prismatic stroke (m) assumed when no robot is given: 0..0.080 (CONVENTIONS.md, (6.4)).
DEFAULT_STROKE = (0.0, 0.080)


class SectionRim(Protocol):
    """The rim a section path's edge clearance is measured to when the cone was fitted to a mesh cavity
    (:class:`~robosculpt.task.mesh.cavity.MeshCavity`): (4.15) generalised, and the cavity's arrays."""

    def rim_clearance(self, p_world: np.ndarray, z_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d_cl, k_cl) per sample (m)."""

    def arrays(self) -> dict[str, np.ndarray]:
        """The cavity's arrays of a task file."""


def check_whole_steps(duration: float, rate: float) -> None:
    """Raise unless duration (s) * rate (Hz) is at most MAX_SAMPLES - 1 steps, and a whole number (to 1e-6 relative)."""
    steps = duration * rate
    if not math.isfinite(steps) or steps > MAX_SAMPLES - 1:
        raise InvalidInput(
            "too many samples (duration * rate + 1)",
            field="path.rate",
            value=steps,
            expected=f"at most {MAX_SAMPLES} (lower the rate or split the task)",
        )
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise InvalidInput(
            "duration * rate must be a whole number of steps",
            field="path.rate",
            value=rate,
            expected=f"a rate making duration*rate an integer (got {steps})",
        )


@dataclass(frozen=True)
class TaskSpec:
    """A task as specified in chapter 4: cavity, path, orientation law, sampling.

    Attributes:
        cone: The cavity.
        path: Position path on the section (:mod:`robosculpt.task.cone.paths`).
        orientation: The orientation law.
        rate: Sampling rate (Hz).
        stroke: Allowed q7_d range (m).
        name: For titles and messages.
        ik: The raw ``[ik]`` table, validated by :mod:`robosculpt.ik`.
        patient: The raw ``[patient]`` table, validated by :mod:`robosculpt.analysis.collisions`.
        check: Whether :meth:`sample` raises on an infeasible sample.
        mesh: The mesh cavity the cone was fitted to (a section path on a mesh), or None.
    """

    cone: Cone
    path: SectionPath
    orientation: OrientationLaw
    rate: float
    stroke: tuple[float, float] = DEFAULT_STROKE
    name: str = "task"
    ik: dict[str, Any] = field(default_factory=dict)
    patient: dict[str, Any] = field(default_factory=dict)
    check: bool = True
    mesh: SectionRim | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInput("must be a non-empty string", field="name", value=self.name, expected="a task name")
        check_whole_steps(self.duration, self.rate)
        steps = self.duration * self.rate
        if round(steps) < 1:
            raise InvalidInput(
                "too few samples: a task needs at least two (duration * rate >= 1)",
                field="path.rate",
                value=self.rate,
                expected=f">= {1.0 / self.duration:.6g} Hz for a duration of {self.duration:g} s",
            )

    @property
    def duration(self) -> float:
        return float(self.path.duration)

    @property
    def samples(self) -> int:
        return int(round(self.duration * self.rate)) + 1

    def with_cone(self, **changes: Any) -> TaskSpec:
        """A copy with cone fields replaced (placement studies)."""
        return replace(self, cone=replace(self.cone, **changes))

    def with_rate(self, rate: float) -> TaskSpec:
        """The same task sampled at another rate (Hz)."""
        return replace(self, rate=finite_number(rate, "rate", positive=True))

    def with_ik(self, ik: dict[str, Any]) -> TaskSpec:
        """The same task with another ``[ik]`` table."""
        return replace(self, ik=dict(ik))

    def for_robot(self, robot: Robot) -> TaskSpec:
        """The same task with the prismatic stroke of ``robot``'s last joint for the check of (4.20)."""
        if robot.nq and robot.is_prismatic[-1]:
            return replace(self, stroke=(float(robot.limits.lower[-1]), float(robot.limits.upper[-1])))
        return self

    # ---------------------------------------------------------- evaluation
    def evaluate(self, t: ArrayLike) -> DesiredState:
        """The continuous-time desired task at times ``t`` (s), vectorised."""
        return evaluate(self, t)

    def sample(self, check: bool | None = None) -> Task:
        """Sample the task at ``rate``; raise :class:`InfeasibleTask` unless every sample is feasible."""
        return sample(self, check)


def with_rate(spec: TaskSpec, rate: float) -> TaskSpec:
    """The same task sampled at another rate (Hz)."""
    return spec.with_rate(rate)


def evaluate(spec: TaskSpec, t: ArrayLike) -> DesiredState:
    """The continuous-time desired task of ``spec`` at times ``t`` (s), vectorised."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    cone = spec.cone
    p_s = spec.path.position(t)
    v_s = spec.path.velocity(t)
    ang = spec.orientation.angles(p_s, v_s, cone.section_radius)
    R = spec.orientation.rotations(cone.rotation, ang)
    w = spec.orientation.angular_velocity(cone.rotation, ang)
    p = cone.to_world(p_s)
    v = v_s @ cone.rotation.T
    z = R[:, :, 2]
    q7, _ = prismatic_setpoint(cone, p, z)
    q7dot = prismatic_setpoint_rate(cone, p, v, z, w)
    return DesiredState(t, p, R, v, w, q7, q7dot, ang, p_s)


def sample(spec: TaskSpec, check: bool | None = None) -> Task:
    """Sample ``spec`` at its rate; raise :class:`InfeasibleTask` unless every sample is feasible."""
    n = spec.samples
    t = np.arange(n) / spec.rate
    s = evaluate(spec, t)
    ec = edge_clearance(spec.cone, s.p, s.R[:, :, 2])
    _, disc = prismatic_setpoint(spec.cone, s.p, s.R[:, :, 2])
    extras: dict[str, np.ndarray] = {}
    if spec.mesh is not None:  # the section of a mesh: the clearance to the mesh's rim (4.15 generalised)
        edge, crossing = spec.mesh.rim_clearance(s.p, s.R[:, :, 2])
        ec = EdgeClearance(ec.m, ec.n, crossing, edge, ec.axis_normal)
        extras = spec.mesh.arrays()
    if spec.check if check is None else check:
        check_feasible(spec, t, ec, disc, s.q7)
    w_fd = forward_difference_omega(s.R, 1.0 / spec.rate)
    q7dot_fd = forward_difference(s.q7, 1.0 / spec.rate)
    return Task(
        spec=spec,
        t=t,
        p=s.p,
        R=s.R,
        v=s.v,
        w=w_fd,
        q7=s.q7,
        q7dot=q7dot_fd,
        w_exact=s.w,
        q7dot_exact=s.q7dot,
        edge_clearance=ec.clearance,
        crossing_depth=ec.crossing_depth,
        theta=s.angles.theta,
        phi=s.angles.phi,
        alpha=s.angles.alpha,
        extras=extras,
    )


def check_feasible(spec: TaskSpec, t: np.ndarray, ec: EdgeClearance, disc: np.ndarray, q7: np.ndarray) -> None:
    """Raise :class:`InfeasibleTask` at the first violated condition of (4.11)-(4.20), with its times."""
    lo, hi = spec.stroke
    checks = [
        (
            "tool axis parallel to the opening plane (matrix of (4.11) singular)",
            np.abs(ec.axis_normal) <= 1e-9,
            np.abs(ec.axis_normal),
            "|z_d . z_s|",
            "> 0",
        ),
        (
            "tool axis does not cross the opening towards the outside (k_cl <= 0)",
            ec.crossing_depth <= 0,
            ec.crossing_depth,
            "k_cl",
            "> 0 m",
        ),
        (
            "tool axis crosses the opening plane outside the opening (d_cl <= 0)",
            ec.clearance <= 0,
            ec.clearance,
            "d_cl",
            "> 0 m",
        ),
        (
            "no prismatic set-point keeps frame 6 on the clearance sphere (negative discriminant in (4.20))",
            disc < 0,
            disc,
            "discriminant",
            ">= 0 m^2",
        ),
        ("prismatic set-point q7_d outside the stroke", (q7 < lo) | (q7 > hi), q7, "q7_d", f"in [{lo}, {hi}] m"),
    ]
    for message, bad, values, what, expected in checks:
        if np.any(bad):
            idx = np.flatnonzero(bad)
            worst = idx[np.argmin(values[idx])] if what != "q7_d" else idx[np.argmax(np.abs(values[idx] - 0.5 * (lo + hi)))]
            raise_violation(spec.name, t, message, idx, int(worst), what, float(values[worst]), f"expected {expected}")
