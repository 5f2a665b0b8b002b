"""A task specification sampled in time: arrays, forward differences (5.26), feasibility (chapter 4).

:func:`evaluate` gives the continuous-time desired state at any times (the
accurate integrator uses it); :func:`sample` gives the :class:`Task` at the
task's rate. Desired velocities: ``v`` is analytic; ``w`` is the forward
difference (5.26) and ``q7dot`` the forward difference of q7_d, the last
sample repeating the one before (CONVENTIONS.md), so the thesis integrator
keeps the prismatic error exactly zero; ``w_exact`` and ``q7dot_exact`` are
the analytic rates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..errors import InfeasibleTask
from .cavity import Cone
from .cavity_mesh import rim_clearance
from .clearance import EdgeClearance, edge_clearance, prismatic_setpoint, prismatic_setpoint_rate
from .orientation import Angles

if TYPE_CHECKING:
    from .spec import TaskSpec

__all__ = ["DesiredState", "Task", "evaluate", "sample", "forward_difference", "forward_difference_omega", "raise_violation"]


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

    spec: TaskSpec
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


def evaluate(spec: TaskSpec, t: Any) -> DesiredState:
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
        edge, crossing = rim_clearance(spec.mesh, s.p, s.R[:, :, 2])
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
