"""A polyline made C^2 and timed by the feed rate under an acceleration limit (issue 14).

1. The polyline is resampled every :data:`NODE_SPACING` of arc length and its corners rounded by a
   Gaussian filter of width ``corner_radius`` (the path moves at most about that much, inwards at
   convex corners); a cubic spline through the nodes, in arc length s, makes it C^2.
2. The speed along s is at most the feed rate f, at most sqrt(a_n / kappa) where the curvature is
   kappa (normal acceleration), and changes by at most a_t (tangential: v dv/ds <= a_t), starting
   and ending at rest (a forward and a backward pass); a_n = a_t = a_max / sqrt(2), so that the
   whole acceleration stays within a_max.
3. t(s) follows; s(t) is a cubic spline through the nodes, stretched so that the duration is a whole
   number of samples at the task's rate; positions, velocities and accelerations follow by the chain
   rule at any time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TimedPath", "time_path", "NODE_SPACING"]

#: Arc length (m) between the spline's nodes.
NODE_SPACING = 5e-5


@dataclass(frozen=True, eq=False)
class TimedPath:
    """p(t) of a smoothed, timed polyline (module docstring); local frame, m and s.

    Attributes:
        geometry: cubic spline p(s), (3,) per s.
        arc: cubic spline s(t).
        duration: T (s).
        node_s: arc length of the nodes; node_t: their times; node_label: the label (layer) of each node.
    """

    geometry: Any
    arc: Any
    duration: float
    node_s: np.ndarray
    node_t: np.ndarray
    node_label: np.ndarray

    def position(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(self.geometry(self._s(t)))

    def velocity(self, t: np.ndarray) -> np.ndarray:
        t = np.clip(t, 0.0, self.duration)
        return np.asarray(self.geometry(self.arc(t), 1)) * np.asarray(self.arc(t, 1))[:, None]

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        t = np.clip(t, 0.0, self.duration)
        s, sd, sdd = self.arc(t), self.arc(t, 1), self.arc(t, 2)
        return np.asarray(self.geometry(s, 2)) * (sd * sd)[:, None] + np.asarray(self.geometry(s, 1)) * sdd[:, None]

    def label(self, t: np.ndarray) -> np.ndarray:
        """The label (layer) of the node nearest to the path's position at times t."""
        i = np.clip(np.searchsorted(self.node_s, self._s(t)), 0, len(self.node_s) - 1)
        return self.node_label[i]

    def _s(self, t: np.ndarray) -> np.ndarray:
        return np.clip(self.arc(np.clip(t, 0.0, self.duration)), 0.0, self.node_s[-1])


def time_path(
    points: np.ndarray, labels: np.ndarray, *, feed_rate: float, accel_limit: float, corner_radius: float, rate: float
) -> TimedPath:
    """Smooth and time a polyline (module docstring).

    Args:
        points: (K, 3) vertices (m); labels: (K,) an integer per vertex (the layer).
        feed_rate: f (m/s); accel_limit: a_max (m/s^2); corner_radius: the smoothing width (m).
        rate: samples per second; the duration is stretched to a whole number of samples.
    """
    from scipy.interpolate import CubicSpline
    from scipy.ndimage import gaussian_filter1d

    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s_poly = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s_poly[-1] / NODE_SPACING)), 2) + 1
    s_nodes = np.linspace(0.0, s_poly[-1], n)
    nodes = np.column_stack([np.interp(s_nodes, s_poly, points[:, k]) for k in range(3)])
    label = labels[np.clip(np.searchsorted(s_poly, s_nodes, side="right") - 1, 0, len(labels) - 1)]
    sigma = corner_radius / (s_nodes[1] - s_nodes[0])
    smooth = gaussian_filter1d(nodes, sigma, axis=0, mode="nearest") if sigma > 0.5 else nodes
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    s, smooth, label = s[keep], smooth[keep], label[keep]
    geometry = CubicSpline(s, smooth, bc_type="natural")
    v = _speed_profile(geometry, s, feed_rate, accel_limit)
    dt = 2.0 * np.diff(s) / np.maximum(v[1:] + v[:-1], 1e-12)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    samples = int(np.ceil(t[-1] * rate - 1e-9))
    duration = max(samples, 1) / rate
    t *= duration / t[-1]
    arc = CubicSpline(t, s, bc_type="clamped")
    return TimedPath(geometry, arc, duration, s, t, label)


def _speed_profile(geometry: Any, s: np.ndarray, feed: float, accel: float) -> np.ndarray:
    """v(s) at the nodes: min(f, sqrt(a_n / kappa)), then the tangential limit a_t forwards and backwards, 0 at both
    ends; a_n = a_t = a / sqrt(2), so that the whole acceleration stays within a."""
    accel = accel / np.sqrt(2.0)
    d1, d2 = np.asarray(geometry(s, 1)), np.asarray(geometry(s, 2))
    speed = np.linalg.norm(d1, axis=1)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(speed, 1e-12) ** 3
    v = np.minimum(feed, np.sqrt(accel / np.maximum(kappa, 1e-12)))
    v[0] = v[-1] = 0.0
    ds = np.diff(s)
    for i in range(1, len(v)):  # forward: v dv/ds <= a
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # backward
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * accel * ds[i]))
    return v
