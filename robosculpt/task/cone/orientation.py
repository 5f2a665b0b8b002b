"""Desired tool orientation (section 4.1.3): approach, inclination, self-rotation.

``R_d = R_s Rx(pi) Rz(theta) Rx(phi) Rz(alpha)`` (4.2)-(4.3), with

* approach theta by the geometric law (4.4)-(4.5) or a constant,
* inclination phi by the tanh law (4.7) with nominal phibar, or a constant,
* self-rotation alpha = -theta (4.8) or a constant.

atan2 in (4.4) is the usual four-quadrant atan2(y, x) (Matlab's atan2(Y, X)):
(4.6) as printed swaps its arguments, which would give theta = pi/2 on the
centre line instead of 0. All functions are vectorised over samples and also
return the time derivatives of the angles, for the exact omega_d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import finite_number
from ...errors import InvalidInput
from ...model.rotations import rot_x, rot_x_batch, rot_z_batch
from ..arrays import Angles

__all__ = ["OrientationLaw", "Angles"]


@dataclass(frozen=True)
class OrientationLaw:
    """The orientation law of a task.

    Attributes:
        approach: ``"geometric"`` for (4.4)-(4.5) or a constant theta (rad).
        inclination: ``"tanh"`` for (4.7) or a constant phi (rad).
        nominal_inclination: phibar (rad) of (4.7).
        self_rotation: ``"minus_approach"`` for (4.8) or a constant alpha (rad).
    """

    approach: str | float = "geometric"
    inclination: str | float = "tanh"
    nominal_inclination: float = np.pi / 6
    self_rotation: str | float = "minus_approach"

    def __post_init__(self) -> None:
        for key, word in (("approach", "geometric"), ("inclination", "tanh"), ("self_rotation", "minus_approach")):
            v = getattr(self, key)
            if isinstance(v, str):
                if v != word:
                    raise InvalidInput("unknown law", field=f"orientation.{key}", value=v, expected=f"'{word}' or a number (rad)")
            else:
                object.__setattr__(self, key, finite_number(v, f"orientation.{key}"))
        object.__setattr__(
            self, "nominal_inclination", finite_number(self.nominal_inclination, "orientation.nominal_inclination")
        )

    def angles(self, p_s: np.ndarray, v_s: np.ndarray, section_radius: float) -> Angles:
        """theta, phi, alpha and their rates at section positions p_s (N,3) moving at v_s (N,3)."""
        x, y = p_s[:, 0], p_s[:, 1]
        xd, yd = v_s[:, 0], v_s[:, 1]
        r = section_radius
        zeros = np.zeros_like(x)
        if self.approach == "geometric":
            q = (y - r) / (2 * r)
            sx = 2 * x + x * (x / r) ** 2 + x * q**2  # (4.5)
            sy = y + 2 * r
            theta = -(np.arctan2(sy, sx) - np.pi / 2)  # (4.4)
            dsx_dx = 2 + 3 * (x / r) ** 2 + q**2
            dsx_dy = x * q / r
            sxd = dsx_dx * xd + dsx_dy * yd
            syd = yd
            theta_dot = -(sx * syd - sy * sxd) / (sx * sx + sy * sy)
        else:
            theta, theta_dot = np.full_like(x, self.approach), zeros
        if self.inclination == "tanh":
            u = (y + r) / (0.5 * r)
            phi = self.nominal_inclination * np.tanh(u)  # (4.7)
            phi_dot = self.nominal_inclination * (1 - np.tanh(u) ** 2) * yd / (0.5 * r)
        else:
            phi, phi_dot = np.full_like(x, self.inclination), zeros
        if self.self_rotation == "minus_approach":
            alpha, alpha_dot = -theta, -theta_dot  # (4.8)
        else:
            alpha, alpha_dot = np.full_like(x, self.self_rotation), zeros
        return Angles(theta, phi, alpha, theta_dot, phi_dot, alpha_dot)

    @staticmethod
    def rotations(section_rotation: np.ndarray, ang: Angles) -> np.ndarray:
        """R_d (4.2) for every sample, (N, 3, 3)."""
        pre = section_rotation @ rot_x(np.pi)
        Rz_t = rot_z_batch(ang.theta)
        Rx_p = rot_x_batch(ang.phi)
        Rz_a = rot_z_batch(ang.alpha)
        return pre @ Rz_t @ Rx_p @ Rz_a

    @staticmethod
    def angular_velocity(section_rotation: np.ndarray, ang: Angles) -> np.ndarray:
        """Exact omega_d (rad/s, world axes) of R_d(t) of (4.2), (N, 3).

        omega = R_s Rx(pi) (theta_dot e_z + phi_dot Rz(theta) e_x + alpha_dot Rz(theta) Rx(phi) e_z).
        """
        pre = section_rotation @ rot_x(np.pi)
        ct, st = np.cos(ang.theta), np.sin(ang.theta)
        cp, sp = np.cos(ang.phi), np.sin(ang.phi)
        w = np.empty(ang.theta.shape + (3,))
        # Rz(theta) e_x = (ct, st, 0); Rz(theta) Rx(phi) e_z = (st sp, -ct sp, cp)
        w[:, 0] = ang.phi_dot * ct + ang.alpha_dot * st * sp
        w[:, 1] = ang.phi_dot * st - ang.alpha_dot * ct * sp
        w[:, 2] = ang.theta_dot + ang.alpha_dot * cp
        return w @ pre.T
