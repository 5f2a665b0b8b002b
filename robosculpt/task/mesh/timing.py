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

Adaptive feed (issue 23, item 7): given the material the burr meets, an :class:`Engagement` (the volume newly
removed per metre of path, A(s), m^2, from a cut simulation: its engagement in m^3/s at a sample over the speed
there), and a bound Q on the material removal rate (m^3/s), step 2's bound at each node is also Q / A, A the
largest area over the node's two intervals: the feed drops where the engagement would exceed Q and stays at the
feed rate (the maximum) where it is light, and the acceleration passes make every change within a_t. A is a
property of the path's geometry and the bone, not of the feed (the burr is a ball, so the axis does not enter
either): the profile measured on the fixed feed's timing holds for the adapted one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import InvalidInput

__all__ = ["TimedPath", "Engagement", "time_path", "feed_caps", "engagement_profile", "NODE_SPACING"]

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

    def arc_length(self, t: np.ndarray) -> np.ndarray:
        """s(t) (m) along the geometry at times t (s), clamped to the path."""
        return self._s(t)

    def _s(self, t: np.ndarray) -> np.ndarray:
        return np.clip(self.arc(np.clip(t, 0.0, self.duration)), 0.0, self.node_s[-1])


@dataclass(frozen=True, eq=False)
class Engagement:
    """The material the burr meets along a path (module docstring, "Adaptive feed").

    Attributes:
        s: (M,) arc lengths (m) along the path's smoothed geometry (a :class:`TimedPath`'s ``node_s``), non-decreasing.
        area: (M,) the volume newly removed per metre of path at s (m^2), >= 0.
    """

    s: np.ndarray
    area: np.ndarray

    def __post_init__(self) -> None:
        s, area = np.asarray(self.s, dtype=float), np.asarray(self.area, dtype=float)
        if s.ndim != 1 or s.shape != area.shape or len(s) < 1:
            raise InvalidInput("s and area must be 1-D and of one length", field="engagement", value=(s.shape, area.shape))
        if not (np.isfinite(s).all() and np.isfinite(area).all()) or (area < 0).any() or (np.diff(s) < 0).any():
            raise InvalidInput("must be finite, s non-decreasing, area >= 0", field="engagement", expected="a finite profile")
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "area", area)


def feed_caps(s_nodes: np.ndarray, engagement: Engagement, max_rate: float) -> np.ndarray:
    """The adaptive feed's bound (m/s) at nodes s_nodes (m): Q / A with A the largest area of the profile within the
    node's two intervals (and its linear interpolation at the node); +inf where nothing is removed."""
    s_e, a_e = engagement.s, engagement.area
    area = np.interp(s_nodes, s_e, a_e)
    if len(s_nodes) > 1:
        j = np.clip(np.searchsorted(s_nodes, s_e, side="right") - 1, 0, len(s_nodes) - 2)  # the interval of each sample
        per = np.zeros(len(s_nodes) - 1)
        np.maximum.at(per, j, a_e)
        area[:-1] = np.maximum(area[:-1], per)
        area[1:] = np.maximum(area[1:], per)
    with np.errstate(divide="ignore"):
        return np.where(area > 0.0, max_rate / area, np.inf)


def engagement_profile(timed: TimedPath, t: np.ndarray, rate: np.ndarray) -> Engagement:
    """The area A(s) (m^2) the burr meets along ``timed``'s geometry from removal rates ``rate`` (m^3/s) at its times
    ``t`` (s), a cut simulation of its samples (sample 0, the first ball's plunge, left out).

    The removed volume V = cumsum(rate dt) is taken against the arc length s(t) where the rate changes: a simulation
    that spreads a chord's volume evenly over its samples' time (:func:`robosculpt.analysis.cut.simulate_cut`)
    holds one rate along each chord, and within it V is put linear in s, not in t (else a chord through a corner,
    where the feed slows, would make A peak there). A is then V's difference over intervals of
    :data:`NODE_SPACING` (so that a sample at rest, ds = 0, divides nothing).
    """
    t = np.asarray(t, dtype=float)
    rate = np.asarray(rate, dtype=float)
    if t.shape != rate.shape or t.ndim != 1 or len(t) < 2:
        raise InvalidInput(
            "times and rates must be 1-D, of one length, at least 2", field="engagement", value=(t.shape, rate.shape)
        )
    volume = np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(t))])
    s = np.maximum.accumulate(timed.arc_length(t))
    ends = np.concatenate([[0], np.flatnonzero(rate[1:-1] != rate[2:]) + 1, [len(t) - 1]])  # where each chord ends
    edges = np.linspace(0.0, timed.node_s[-1], max(int(np.ceil(timed.node_s[-1] / NODE_SPACING)), 1) + 1)
    v_edges = np.interp(edges, s[ends], volume[ends])
    area = np.maximum(np.diff(v_edges), 0.0) / np.diff(edges)
    return Engagement(0.5 * (edges[1:] + edges[:-1]), area)


def time_path(
    points: np.ndarray,
    labels: np.ndarray,
    *,
    feed_rate: float,
    accel_limit: float,
    corner_radius: float,
    rate: float,
    max_engagement: float | None = None,
    engagement: Engagement | None = None,
) -> TimedPath:
    """Smooth and time a polyline (module docstring).

    Args:
        points: (K, 3) vertices (m); labels: (K,) an integer per vertex (the layer).
        feed_rate: f (m/s), the most; accel_limit: a_max (m/s^2); corner_radius: the smoothing width (m).
        rate: samples per second; the duration is stretched to a whole number of samples.
        max_engagement: Q, the most material removal rate (m^3/s); with ``engagement``, the adaptive feed.
        engagement: the area the burr meets along the path (:class:`Engagement`); ignored without Q.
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
    cap = feed_caps(s, engagement, max_engagement) if max_engagement is not None and engagement is not None else None
    v = _speed_profile(geometry, s, feed_rate, accel_limit, cap)
    dt = 2.0 * np.diff(s) / np.maximum(v[1:] + v[:-1], 1e-12)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    samples = int(np.ceil(t[-1] * rate - 1e-9))
    duration = max(samples, 1) / rate
    t *= duration / t[-1]
    arc = CubicSpline(t, s, bc_type="clamped")
    return TimedPath(geometry, arc, duration, s, t, label)


def _speed_profile(geometry: Any, s: np.ndarray, feed: float, accel: float, cap: np.ndarray | None = None) -> np.ndarray:
    """v(s) at the nodes: min(f, sqrt(a_n / kappa), cap), then the tangential limit a_t forwards and backwards, 0 at
    both ends; a_n = a_t = a / sqrt(2), so that the whole acceleration stays within a."""
    accel = accel / np.sqrt(2.0)
    d1, d2 = np.asarray(geometry(s, 1)), np.asarray(geometry(s, 2))
    speed = np.linalg.norm(d1, axis=1)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(speed, 1e-12) ** 3
    v = np.minimum(feed, np.sqrt(accel / np.maximum(kappa, 1e-12)))
    if cap is not None:
        v = np.minimum(v, cap)
    v[0] = v[-1] = 0.0
    ds = np.diff(s)
    for i in range(1, len(v)):  # forward: v dv/ds <= a
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):  # backward
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * accel * ds[i]))
    return v
