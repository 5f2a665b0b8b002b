"""Position paths on the cone section (section 4.1.2), with analytic derivatives.

Each path gives the tool-tip position p_s(t) in the section frame (z = 0) and
its time derivatives, vectorised over an array of times. All paths are at
least twice continuously differentiable on the open interval (0, T).

* :class:`SideToSide`: (4.1), n_t turns over T seconds.
* :class:`UpAndDown`: (4.1) rotated by pi/2 about z_s (Task 2).
* :class:`Spiral`: clockwise Archimedean spiral from the centre (figure 4.5).
* :class:`Raster`: n_layer side-to-side layers joined along the rim
  (figure 4.3), smoothed into a C^2 cubic spline.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._validate import finite_number, positive_int
from ...errors import InvalidInput

__all__ = ["Path", "SideToSide", "UpAndDown", "Spiral", "Raster", "smoothstep", "MAX_WAYPOINTS"]

#: Most waypoints a raster path lays (its spline holds them; the shipped rasters lay a few hundred).
MAX_WAYPOINTS = 1_000_000


def smoothstep(tau: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic time law s = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives in tau.

    s(0) = 0, s(1) = 1, with zero velocity and acceleration at both ends, so a
    path traced along s starts and stops smoothly (C^2 everywhere).
    """
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


class Path(ABC):
    """Base class: a planar path on the section, duration ``T`` seconds."""

    duration: float
    radius: float

    @abstractmethod
    def position(self, t: ArrayLike) -> np.ndarray:
        """p_s(t), shape (N, 3), m."""
        raise NotImplementedError

    @abstractmethod
    def velocity(self, t: ArrayLike) -> np.ndarray:
        """dp_s/dt, shape (N, 3), m/s; finite everywhere."""
        raise NotImplementedError

    @abstractmethod
    def acceleration(self, t: ArrayLike) -> np.ndarray:
        """d^2 p_s/dt^2, shape (N, 3), m/s^2."""
        raise NotImplementedError


@dataclass(frozen=True)
class SideToSide(Path):
    """(4.1): o_x = 2 r_s t/T - r_s, o_y = sin(w_t o_x) sqrt(r_s^2 - o_x^2), w_t = n_t pi / (2 r_s).

    ``turns`` must be an even integer: then sin(w_t o_x) vanishes at o_x = +-r_s
    and the velocity tends to 0 there (CONVENTIONS.md), which is returned
    exactly. The acceleration is unbounded at the two ends (it grows like
    1/sqrt(r_s - |o_x|)); it is returned as +-inf exactly at the ends.
    """

    radius: float
    turns: int
    duration: float

    def __post_init__(self) -> None:
        finite_number(self.radius, "cone.section_radius", positive=True)
        finite_number(self.duration, "path.duration", positive=True)
        if (
            isinstance(self.turns, bool)
            or not isinstance(self.turns, (int, float, np.integer))
            or not float(self.turns).is_integer()
            or self.turns <= 0
            or self.turns % 2
        ):
            raise InvalidInput(
                "must be a positive even integer (odd turns make the velocity infinite at the ends of (4.1))",
                field="path.turns",
                value=self.turns,
            )

    @property
    def omega(self) -> float:
        return self.turns * np.pi / (2 * self.radius)

    def _xy(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        r = self.radius
        x = 2 * r * t / self.duration - r
        root = np.sqrt(np.maximum(r * r - x * x, 0.0))
        return t, x, root

    def position(self, t: ArrayLike) -> np.ndarray:
        t, x, root = self._xy(t)
        y = np.sin(self.omega * x) * root
        return np.stack([x, y, np.zeros_like(x)], axis=-1)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        t, x, root = self._xy(t)
        w = self.omega
        xdot = np.full_like(x, 2 * self.radius / self.duration)
        safe = root > 0
        inv_root = np.divide(1.0, root, out=np.zeros_like(root), where=safe)
        dfdx = w * np.cos(w * x) * root - np.sin(w * x) * x * inv_root
        return np.stack([xdot, dfdx * xdot, np.zeros_like(x)], axis=-1)

    def acceleration(self, t: ArrayLike) -> np.ndarray:
        t, x, root = self._xy(t)
        w, r = self.omega, self.radius
        xdot = 2 * r / self.duration
        safe = root > 0
        inv_root = np.divide(1.0, root, out=np.full_like(root, np.inf), where=safe)
        sin, cos = np.sin(w * x), np.cos(w * x)
        with np.errstate(invalid="ignore"):
            f2 = -w * w * sin * root - 2 * w * cos * x * inv_root - sin * r * r * inv_root**3
        f2 = np.where(safe, f2, np.where(x > 0, -np.inf, np.inf))
        return np.stack([np.zeros_like(x), f2 * xdot**2, np.zeros_like(x)], axis=-1)


def _rotate_quarter(v: np.ndarray) -> np.ndarray:
    """Rotate section-frame vectors by +pi/2 about z_s: (x, y) -> (-y, x)."""
    out = np.empty_like(v)
    out[..., 0] = -v[..., 1]
    out[..., 1] = v[..., 0]
    out[..., 2] = v[..., 2]
    return out


@dataclass(frozen=True)
class UpAndDown(Path):
    """Task 2's path: :class:`SideToSide` rotated by pi/2 about z_s."""

    radius: float
    turns: int
    duration: float
    _base: SideToSide = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_base", SideToSide(self.radius, self.turns, self.duration))

    def position(self, t: ArrayLike) -> np.ndarray:
        return _rotate_quarter(self._base.position(t))

    def velocity(self, t: ArrayLike) -> np.ndarray:
        return _rotate_quarter(self._base.velocity(t))

    def acceleration(self, t: ArrayLike) -> np.ndarray:
        return _rotate_quarter(self._base.acceleration(t))


@dataclass(frozen=True)
class Spiral(Path):
    """Clockwise Archimedean spiral from the centre out to r_s (figure 4.5).

    The geometry follows the thesis's parameters: consecutive points are
    ``radial_step`` (m) apart in radius and ``angular_step`` (rad) apart in
    angle, so the spiral has r_s / radial_step points and winds through
    (r_s / radial_step) * angular_step rad. It is traced with the quintic
    :func:`smoothstep` time law, so it starts and stops at rest and is C^2.
    Clockwise is seen from the opening (looking along -z_s).
    """

    radius: float
    duration: float
    radial_step: float = 4e-6
    angular_step: float = 0.01

    def __post_init__(self) -> None:
        finite_number(self.radial_step, "path.radial_step", positive=True)
        finite_number(self.angular_step, "path.angular_step", positive=True)
        finite_number(self.duration, "path.duration", positive=True)
        if self.radial_step >= self.radius:
            raise InvalidInput(
                "radial step must be smaller than the section radius",
                field="path.radial_step",
                value=self.radial_step,
                expected=f"< {self.radius}",
            )

    @property
    def total_angle(self) -> float:
        """Angle (rad) swept by the whole spiral."""
        return self.radius / self.radial_step * self.angular_step

    def _law(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return smoothstep(np.asarray(t, dtype=float) / self.duration)

    def position(self, t: ArrayLike) -> np.ndarray:
        s, _, _ = self._law(t)
        rho, phi = self.radius * s, self.total_angle * s
        return np.stack([rho * np.cos(phi), -rho * np.sin(phi), np.zeros_like(s)], axis=-1)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        s, ds, _ = self._law(t)
        sdot = ds / self.duration
        r, P = self.radius, self.total_angle
        c, sn = np.cos(P * s), np.sin(P * s)
        dx = r * (c - P * s * sn)
        dy = -r * (sn + P * s * c)
        return np.stack([dx * sdot, dy * sdot, np.zeros_like(s)], axis=-1)

    def acceleration(self, t: ArrayLike) -> np.ndarray:
        s, ds, dds = self._law(t)
        T = self.duration
        sdot, sddot = ds / T, dds / T**2
        r, P = self.radius, self.total_angle
        c, sn = np.cos(P * s), np.sin(P * s)
        dx = r * (c - P * s * sn)
        dy = -r * (sn + P * s * c)
        ddx = r * (-2 * P * sn - P * P * s * c)
        ddy = -r * (2 * P * c - P * P * s * sn)
        return np.stack([ddx * sdot**2 + dx * sddot, ddy * sdot**2 + dy * sddot, np.zeros_like(s)], axis=-1)


@dataclass(frozen=True)
class Raster(Path):
    """``layers`` side-to-side lines across the section joined along its rim (figure 4.3).

    Waypoints are laid ``step`` m apart along each chord and along the rim
    arcs that join consecutive chords (boustrophedon), on a disc of radius
    r_s - step so that the smoothed curve stays inside the section. A cubic
    spline through the waypoints, parametrised by arc length, makes the path
    C^2; it is traced with the :func:`smoothstep` time law.
    """

    radius: float
    layers: int
    duration: float
    step: float = 0.001
    _spline: Any = field(init=False, repr=False, compare=False)
    length: float = field(init=False, compare=False)

    def __post_init__(self) -> None:
        positive_int(self.layers, "path.layers")
        finite_number(self.duration, "path.duration", positive=True)
        finite_number(self.step, "path.step", positive=True)
        if self.step * 4 >= self.radius:
            raise InvalidInput(
                "point spacing too coarse for the section", field="path.step", value=self.step, expected=f"< {self.radius / 4}"
            )
        # waypoints: at most 2r/step + 2 per chord plus 2 pi r/step along the rim arcs; bounded before they are laid
        estimate = self.layers * (2 * self.radius / self.step + 3) + 2 * math.pi * self.radius / self.step
        if estimate > MAX_WAYPOINTS:
            raise InvalidInput(
                "too many waypoints (layers x section width / step)",
                field="path.layers",
                value=self.layers,
                expected=f"at most {MAX_WAYPOINTS} waypoints: fewer layers or a larger path.step",
            )
        from scipy.interpolate import CubicSpline

        pts = self._waypoints()
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-12])
        pts = pts[keep]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        object.__setattr__(self, "_spline", CubicSpline(s, pts, bc_type="clamped"))
        object.__setattr__(self, "length", float(s[-1]))

    def _waypoints(self) -> np.ndarray:
        r = self.radius - self.step
        n = self.layers
        ys = np.linspace(-r, r, n + 2)[1:-1] if n > 1 else np.array([0.0])
        out = []
        for k, y in enumerate(ys):
            half = np.sqrt(r * r - y * y)
            m = max(int(np.ceil(2 * half / self.step)), 1)
            xs = np.linspace(-half, half, m + 1)
            if k % 2:
                xs = xs[::-1]
            out.append(np.stack([xs, np.full_like(xs, y)], axis=1))
            if k + 1 < len(ys):  # arc along the rim to the next chord, on the side we ended
                a0 = np.arctan2(y, xs[-1])
                y1 = ys[k + 1]
                x1 = np.sign(xs[-1]) * np.sqrt(r * r - y1 * y1)
                a1 = np.arctan2(y1, x1)
                da = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi
                ma = max(int(np.ceil(abs(da) * r / self.step)), 1)
                ang = a0 + da * np.linspace(0, 1, ma + 1)[1:-1]
                out.append(np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1))
        xy = np.vstack(out)
        return xy

    def _law(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = smoothstep(np.asarray(t, dtype=float) / self.duration)
        return s * self.length, ds * self.length / self.duration, dds * self.length / self.duration**2

    def position(self, t: ArrayLike) -> np.ndarray:
        s, _, _ = self._law(t)
        xy = self._spline(s)
        return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], axis=-1)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        s, sd, _ = self._law(t)
        d = self._spline(s, 1) * sd[..., None]
        return np.concatenate([d, np.zeros(d.shape[:-1] + (1,))], axis=-1)

    def acceleration(self, t: ArrayLike) -> np.ndarray:
        s, sd, sdd = self._law(t)
        a = self._spline(s, 2) * (sd**2)[..., None] + self._spline(s, 1) * sdd[..., None]
        return np.concatenate([a, np.zeros(a.shape[:-1] + (1,))], axis=-1)
