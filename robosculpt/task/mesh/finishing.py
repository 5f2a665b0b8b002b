"""The finishing layers of a layered path (issue 23): between two layers, rings along the wall where it needs them.

Z-level layers d apart leave cusps on a wall sloped at a from the access plane: the balls tangent to the wall at
consecutive layers touch it d / sin a apart, and leave sqrt(r^2 + (d / 2 sin a)^2) - r of bone at the wall midway
(0.06 mm for a 2 mm burr and 1 mm layers on a vertical wall, 0.12 mm at 45 degrees, 0.24 mm at 30).

A finishing layer's region is the burr region at its height, planned exactly as a layer's, so it keeps every
clearance; of its outline, only the stretches that would leave more than :data:`FINISH_CUSP` without it are
milled. The ball at a centre c of the outline touches the wall somewhere outwards, at
w = c + r (cos t n - sin t z) for t in [-90, 90] degrees (n the outline's outward normal, z the access axis):
what the layers above and below would leave there is the distance from w to the nearest of their balls (centres
q on their contour rings at the step-over), |w - q| - r, and the ring is needed where its largest over t exceeds
the tolerance (a w above the opening's plane is in the air; where the ball meets that plane, the wall's top is
a w too). On a steep wall the ring would remove little and cost its length.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .cavity import polygons
from .tool import Tool

__all__ = ["with_finishing", "floor_step", "FINISH_CUSP", "MIN_STRETCH"]

#: A finishing ring is milled where the layers would leave more than this on the wall (m): above a vertical wall's
#: cusp for the shipped burr and layers (0.06 mm), below a 45 degree wall's (0.12 mm).
FINISH_CUSP = 1e-4
#: Shortest stretch of a finishing ring milled (m): shorter ones cost more in moves than they cut.
MIN_STRETCH = 5e-4
#: Spacing (m) at which a ring's outline is tested.
TEST_SPACING = 1e-4
#: Where the ball may touch the wall: tilts (rad) below the outward normal, from straight up (an overhang's ceiling)
#: through sideways to straight down (a floor).
CONTACT_TILTS = tuple(math.radians(a) for a in (-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0))

#: What a finishing layer mills: open or closed polylines (M, 2) along its region's outline, local m.
Stretches = list[np.ndarray]


def floor_step(radius: float) -> float:
    """The step (m) between passes over a flat floor that leaves cusps of :data:`FINISH_CUSP`: passes s apart leave
    r - sqrt(r^2 - s^2 / 4) between them (1.25 mm for a 2 mm burr, against 2 mm at the shipped step-over of 0.5)."""
    cusp = min(FINISH_CUSP, radius)
    return 2.0 * math.sqrt(radius**2 - (radius - cusp) ** 2)


def with_finishing(
    layer: Callable[[float], tuple[Any, dict[str, float]]],
    heights: list[float],
    regions: list[Any],
    left: list[dict[str, float]],
    tool: Tool,
) -> tuple[list[float], list[Any], list[dict[str, float]], list[Stretches | None]]:
    """The layers with ``tool.finish_rings`` finishing layers spread evenly over each gap from the opening down (a
    gap shorter than a layer holds proportionally fewer), in height order; and for each, the stretches a finishing
    layer mills (None: a layer, filled whole). A finishing layer's area left is its layers' (an empty row)."""
    out_h: list[float] = []
    out_r: list[Any] = []
    out_l: list[dict[str, float]] = []
    out_s: list[Stretches | None] = []
    above, upper = 0.0, np.zeros((0, 3))
    step = tool.step_over * 2.0 * tool.burr_radius
    for h, region, removed in zip(heights, regions, left, strict=True):
        lower = _contours(region, h, step)
        rings = int(math.ceil((above - h) / tool.layer_depth * (tool.finish_rings + 1) - 1e-9)) - 1
        for k in range(1, rings + 1):
            mid = above + (h - above) * k / (rings + 1)
            ring, _ = layer(mid)
            stretches = [] if ring.is_empty else needed_stretches(ring, mid, np.vstack([upper, lower]), tool.burr_radius)
            if stretches:
                out_h.append(mid)
                out_r.append(ring)
                out_l.append({})
                out_s.append(stretches)
        out_h.append(h)
        out_r.append(region)
        out_l.append(removed)
        out_s.append(None)
        above, upper = h, lower
    return out_h, out_r, out_l, out_s


def needed_stretches(ring: Any, height: float, neighbours: np.ndarray, radius: float) -> Stretches:
    """The stretches of ``ring``'s outline (shapely, at local ``height``) where the balls of radius ``radius`` at
    ``neighbours`` (K, 3: the outlines of the layers above and below) would leave more than :data:`FINISH_CUSP` on
    the wall (module docstring); a ring needed whole stays closed."""
    from scipy.spatial import cKDTree
    from shapely import contains_xy

    out: Stretches = []
    tree = cKDTree(neighbours) if len(neighbours) else None
    for poly in polygons(ring):
        for line in [poly.exterior, *poly.interiors]:
            dense = np.asarray(line.segmentize(TEST_SPACING).coords)[:, :2]
            if tree is None:
                out.append(dense)
                continue
            tangent = np.roll(dense[:-1], -1, axis=0) - np.roll(dense[:-1], 1, axis=0)
            normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
            probe = dense[:-1] + 1e-6 * normal
            normal[contains_xy(poly, probe[:, 0], probe[:, 1])] *= -1.0  # outward, out of the region
            reaches = [(radius * math.cos(t), height - radius * math.sin(t)) for t in CONTACT_TILTS]
            if -height < radius:  # where the ball meets the opening's plane: the wall's top
                reaches.append((math.sqrt(radius**2 - height**2), -1e-9))
            left = np.zeros(len(normal))
            for sideways, z in reaches:
                if z >= 0.0:  # above the opening's plane: air
                    continue
                wall = np.column_stack([dense[:-1] + sideways * normal, np.full(len(normal), z)])
                left = np.maximum(left, np.asarray(tree.query(wall, k=1)[0]) - radius)
            keep = left > FINISH_CUSP
            if keep.all():
                out.append(dense)
                continue
            out.extend(_runs(dense, keep))
    return out


def _contours(region: Any, height: float, step: float) -> np.ndarray:
    """A layer's burr centres, about: its contour rings ``step`` apart (as the ``contour`` fill mills them) at
    ``height``, as points (K, 3) :data:`TEST_SPACING` apart."""
    parts = [np.zeros((0, 3))]
    level, current = 0, region
    while not current.is_empty and current.area > 1e-12:
        for poly in polygons(current):
            for line in [poly.exterior, *poly.interiors]:
                xy = np.asarray(line.segmentize(TEST_SPACING).coords)[:, :2]
                parts.append(np.column_stack([xy, np.full(len(xy), height)]))
        level += 1
        current = region.buffer(-level * step, quad_segs=8)
    return np.vstack(parts)


def _runs(dense: np.ndarray, keep: np.ndarray) -> Stretches:
    """The runs of a closed ring's points (``dense``: first = last; ``keep`` for all but the last) that ``keep``
    holds, each at least :data:`MIN_STRETCH` long."""
    if not keep.any():
        return []
    start = int(np.argmin(keep))  # a point not kept: the runs start after it, none wraps round
    order = np.r_[np.arange(start, len(keep)), np.arange(0, start)]
    points, flags = dense[:-1][order], keep[order]
    out: Stretches = []
    edges = np.flatnonzero(np.diff(np.r_[0, flags.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        run = points[a:b]
        if len(run) > 1 and float(np.sum(np.linalg.norm(np.diff(run, axis=0), axis=1))) >= MIN_STRETCH:
            out.append(run)
    return out
