"""Where the tool can reach safely (issue 23, rest machining): a burr region less where no tool axis clears.

On a grid of the region (``spacing`` apart), each candidate axis of the axis search
(:func:`~robosculpt.task.mesh.axis_search.candidate_axes`) is scored at the burr's centre by the least of

* the shaft's clearance to the bone and to each critical structure's margin (:func:`shaft_terms`), and
* where the axis crosses the opening plane, its signed distance to the rim (+ inside the opening, d_cl of (4.15)).

A grid point is reachable when its best axis keeps all of them at least ``margin`` (the fields' accuracy) plus
``spacing / sqrt(2)``: every term is 1-Lipschitz in the burr's position for a fixed axis, so the whole square
of the grid around the point is reachable with that axis. The reachable set is the union of those squares;
the region keeps its intersection with it. The points left are charged to the term that bound their best axis
(``shaft``, ``critical`` or ``rim``). The vertical axis is tried first; then each ring of the others only where
no axis did so far.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .axis_search import AxisSearch, candidate_axes, shaft_terms
from .cavity import MeshCavity
from .distance_field import CavityFields
from .layers import Reach
from .tool import Tool

__all__ = ["reach_of", "reachable", "REACH_SPACING"]

#: Spacing (m) of the grid on which reachability is evaluated.
REACH_SPACING = 3e-4
CAUSES = ("shaft", "critical", "rim")


def reach_of(cavity: MeshCavity, fields: CavityFields, tool: Tool, settings: AxisSearch) -> Reach:
    """The ``reach`` of :func:`~robosculpt.task.mesh.layers.plan_layers` for this cavity, tool and search."""
    margin = 0.5 * fields.pitch

    def reach(region: Any, height: float) -> tuple[Any, dict[str, float]]:
        return reachable(region, height, cavity, fields, tool, settings, spacing=REACH_SPACING, margin=margin)

    return reach


def reachable(
    region: Any,
    height: float,
    cavity: MeshCavity,
    fields: CavityFields,
    tool: Tool,
    settings: AxisSearch,
    *,
    spacing: float,
    margin: float,
) -> tuple[Any, dict[str, float]]:
    """The reachable part of ``region`` at local ``height`` and the areas (m^2) left by cause (module docstring)."""
    import shapely

    minx, miny, maxx, maxy = region.bounds
    xs = np.arange(minx + 0.5 * spacing, maxx + spacing, spacing)
    ys = np.arange(miny + 0.5 * spacing, maxy + spacing, spacing)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    near = shapely.intersects_xy(region.buffer(0.75 * spacing), X.ravel(), Y.ravel()).reshape(X.shape)  # squares meeting it
    x, y = X[near], Y[near]
    centres = np.column_stack([x, y, np.full(len(x), height)])
    need = margin + spacing / np.sqrt(2.0)
    cand, _ = candidate_axes(settings)
    terms = _terms(cavity, fields, tool, settings, centres, cand[:1])  # the vertical axis first
    best = terms.min(axis=2)[:, 0]
    cause = np.argmin(terms[:, 0, :], axis=1)
    for lo in range(1, len(cand), settings.per_ring):  # then ring by ring, only where no axis did so far
        todo = np.flatnonzero(best < need)
        if not todo.size:
            break
        t = _terms(cavity, fields, tool, settings, centres[todo], cand[lo : lo + settings.per_ring])
        score = t.min(axis=2)
        k = np.argmax(score, axis=1)
        better = score[np.arange(todo.size), k] > best[todo]
        best[todo[better]] = score[np.arange(todo.size), k][better]
        cause[todo[better]] = np.argmin(t[np.arange(todo.size), k, :], axis=1)[better]
    bad = np.zeros(X.shape, dtype=bool)
    bad[near] = best < need
    if not bad.any():
        return region, {}
    kept = region.difference(_squares(bad, xs, ys, spacing))
    lost = region.area - kept.area
    counts = np.array([np.count_nonzero((best < need) & (cause == j)) for j in range(len(CAUSES))], dtype=float)
    share = counts / max(counts.sum(), 1.0)
    return kept, {name: float(lost * f) for name, f in zip(CAUSES, share, strict=True) if f > 0}


def _squares(bad: np.ndarray, xs: np.ndarray, ys: np.ndarray, spacing: float) -> Any:
    """The union of the grid's squares (side ``spacing``, centres xs x ys) where ``bad``, built from runs along y."""
    import shapely

    boxes = []
    for i in np.flatnonzero(bad.any(axis=1)):
        row = np.concatenate([[False], bad[i], [False]]).astype(np.int8)
        starts, ends = np.flatnonzero(np.diff(row) == 1), np.flatnonzero(np.diff(row) == -1) - 1
        for a, b in zip(starts, ends, strict=True):
            boxes.append(shapely.box(xs[i] - 0.5 * spacing, ys[a] - 0.5 * spacing, xs[i] + 0.5 * spacing, ys[b] + 0.5 * spacing))
    return shapely.union_all(boxes)


def _terms(
    cavity: MeshCavity, fields: CavityFields, tool: Tool, settings: AxisSearch, centres: np.ndarray, cand: np.ndarray
) -> np.ndarray:
    """(N, C, 3): the shaft's bone and critical clearances and the rim's d_cl of N centres with C candidate axes (m)."""
    import shapely

    axes = np.broadcast_to(cand, (len(centres),) + cand.shape)
    bone, crit = shaft_terms(fields, tool, centres, axes, settings.shaft_points)
    lam = centres[:, None, 2] / np.minimum(axes[:, :, 2], -1e-12)  # where c - lam d meets the opening plane z = 0
    cross = centres[:, None, :2] - lam[:, :, None] * axes[:, :, :2]
    cx, cy = cross[..., 0].ravel(), cross[..., 1].ravel()
    opening = cavity.opening
    d = shapely.distance(opening.boundary, shapely.points(cx, cy))
    rim = np.where(shapely.contains_xy(opening, cx, cy), d, -d).reshape(bone.shape)
    return np.stack([bone, crit, rim], axis=2)
