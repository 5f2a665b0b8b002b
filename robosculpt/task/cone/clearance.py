"""Edge clearance of the tool (4.9)-(4.15) and the prismatic set-point (4.16)-(4.21).

Conventions (CONVENTIONS.md): the opening frame o_b, x_b, y_b is the section
frame moved hbar_s along z_s; the edge clearance uses the *opening* radius,
``d_cl = r_b - sqrt(m^2 + n^2)``; the prismatic set-point takes the + root,
``q7_d = b + sqrt(b^2 - v.v + s_cl^2)`` with ``v = o_d - o_s``, ``b = z_d . v``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cavity import Cone

__all__ = ["EdgeClearance", "edge_clearance", "axis_crossing", "prismatic_setpoint", "prismatic_setpoint_rate", "sphere_setpoint"]

#: |z_d . z_s| below this means the tool axis is parallel to the opening plane.
PARALLEL_TOL = 1e-9


@dataclass(frozen=True)
class EdgeClearance:
    """Solution of (4.11) per sample: m, n (m), crossing depth k_cl (m), clearance d_cl (m).

    ``axis_normal`` is z_d . z_s; where its magnitude is below
    :data:`PARALLEL_TOL` the matrix of (4.11) is singular and m, n, k_cl,
    d_cl are set to -inf (reported as infeasible, never NaN).
    """

    m: np.ndarray
    n: np.ndarray
    crossing_depth: np.ndarray
    clearance: np.ndarray
    axis_normal: np.ndarray


def edge_clearance(cone: Cone, p_world: np.ndarray, z_d: np.ndarray) -> EdgeClearance:
    """Where the tool axis crosses the opening, and how far that is from the rim.

    Solves ``o_d - o_b = m x_b + n y_b + k_cl z_d`` (4.9)-(4.11) in closed form
    in the section frame: with w = R_s^T (o_d - o_b) and z = R_s^T z_d,
    ``k_cl = w_z / z_z``, ``m = w_x - k_cl z_x``, ``n = w_y - k_cl z_y``.

    Args:
        cone: The cavity.
        p_world: Tool positions o_d (N, 3), m.
        z_d: Tool axes (N, 3), unit.
    """
    m, n, k, zz = axis_crossing(cone.opening_centre, cone.rotation, p_world, z_d)
    ok = np.abs(zz) > PARALLEL_TOL
    d = np.where(ok, cone.opening_radius - np.hypot(np.where(ok, m, 0), np.where(ok, n, 0)), -np.inf)
    return EdgeClearance(m, n, k, d, zz)


def axis_crossing(
    opening_centre: np.ndarray, rotation: np.ndarray, p_world: np.ndarray, z_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(m, n, k_cl, z_d . z_s) of (4.11): where the tool axis crosses the opening plane through ``opening_centre``
    normal to ``rotation``'s z, in that frame's x, y (m), and how far along the axis (m); m, n, k_cl are -inf
    where the axis is parallel to the plane (|z_d . z_s| <= :data:`PARALLEL_TOL`)."""
    w = (np.asarray(p_world) - opening_centre) @ rotation
    z = np.asarray(z_d) @ rotation
    zz = z[:, 2]
    ok = np.abs(zz) > PARALLEL_TOL
    k = np.divide(w[:, 2], zz, out=np.full_like(zz, -np.inf), where=ok)
    m = np.where(ok, w[:, 0] - np.where(ok, k, 0.0) * z[:, 0], -np.inf)
    n = np.where(ok, w[:, 1] - np.where(ok, k, 0.0) * z[:, 1], -np.inf)
    return m, n, k, zz


def prismatic_setpoint(cone: Cone, p_world: np.ndarray, z_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q7_d, discriminant) of (4.20): frame 6 on the sphere of radius s_cl about o_s (:func:`sphere_setpoint`)."""
    return sphere_setpoint(p_world, z_d, cone.origin, cone.sphere_radius)


def sphere_setpoint(
    p_world: np.ndarray, z_d: np.ndarray, centre: np.ndarray, radius: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(q7_d, discriminant) of (4.20): the + root that puts frame 6 on the sphere (``centre``, ``radius``).

    With v = o_d - centre and b = z_d . v, the discriminant is ``disc = b^2 - v.v + radius^2``; the root
    ``b + sqrt(disc)`` where it is >= 0, -inf where it is negative (the caller reports those samples as
    infeasible). ``centre`` (3,) or (N, 3) and ``radius`` scalar or (N,): the cone's sphere, or a mesh
    task's sphere of the current layer.
    """
    v = np.asarray(p_world) - centre
    b = np.einsum("ij,ij->i", z_d, v)
    disc = b * b - np.einsum("ij,ij->i", v, v) + radius**2
    root = np.sqrt(np.maximum(disc, 0.0))
    q7 = np.where(disc >= 0, b + root, -np.inf)
    return q7, disc


def prismatic_setpoint_rate(
    cone: Cone, p_world: np.ndarray, v_world: np.ndarray, z_d: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """Exact d(q7_d)/dt (m/s) from the analytic derivative of (4.20).

    With v = o_d - o_s, b = z_d . v, D = b^2 - v.v + s_cl^2, and
    dz_d/dt = omega x z_d: ``q7_dot = b_dot + (b b_dot - v.v_dot) / sqrt(D)``.
    """
    v = np.asarray(p_world) - cone.origin
    zdot = np.cross(omega, z_d)
    b = np.einsum("ij,ij->i", z_d, v)
    bdot = np.einsum("ij,ij->i", zdot, v) + np.einsum("ij,ij->i", z_d, v_world)
    disc = b * b - np.einsum("ij,ij->i", v, v) + cone.sphere_radius**2
    root = np.sqrt(np.maximum(disc, 1e-300))
    return bdot + (b * bdot - np.einsum("ij,ij->i", v, v_world)) / root
