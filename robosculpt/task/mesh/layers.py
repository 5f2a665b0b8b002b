"""The layered toolpath of a mesh cavity (issue 14; the thesis's irregular sections, 7.2; rest machining, issue 23).

From the opening down, the cavity is cut by planes normal to the access direction every
``layer_depth``. In each layer the burr's centre keeps to the *burr region*: the points at least the
burr radius r (and a tolerance for the smoothing) from the wall in 3-D, i.e. the cavity eroded by a ball.
With the cavity as a stack of sections S(h), that is the intersection over dz of S(h + dz) offset inwards
by sqrt((r + tol)^2 - dz^2) (shapely), sampled at :data:`ERODE_STEPS` heights, at the ball's bottom and
top and at the opening plane (above it there is air, not bone). The sampling misses a ledge or a rim edge
between the heights, so the region's outline is then checked on the exact meshes and pulled in where the
ball would reach the bone (:mod:`~robosculpt.task.mesh.exact`); the region keeps r + margin from each
critical structure the same way (its sections eroded, then the exact check).

What the tool cannot reach safely is left, not refused (rest machining): the places where no candidate
axis keeps the shaft off the bone and the critical structures or passes through the opening
(:mod:`~robosculpt.task.mesh.reach`), and the pieces of a layer no move inside the regions reaches; the
areas left, per layer and cause, are :attr:`Toolpath.left`. Only a cavity of which nothing can be milled is
refused, naming why. The region is filled with contour-parallel rings (``contour``) or raster lines and a
finishing ring (``raster``) at the step-over; rings, lines, pieces and layers are joined by moves that
stay in the regions (:mod:`~robosculpt.task.mesh.joins`). Below the last whole layer, a bottom layer
sits at the deepest height where the burr still fits (bisection). Between two layers (and between the
opening and the first), ``Tool.finish_rings`` finishing layers mill their region's outline where the wall is shallow: a ball
tangent to the wall at each, they cut the cusps the layers leave on a sloped wall (a layer spacing d leaves
sqrt(r^2 + (d / 2 sin a)^2) - r at the wall on a slope a from the access plane, 0.24 mm for the shipped burr
on a 30 degree slope, 0.06 mm at half the spacing; :mod:`~robosculpt.task.mesh.finishing`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import schema
from ...errors import InvalidInput
from .cavity import MeshCavity, polygons
from .exact import ExactClearance, refine_region
from .finishing import floor_step, with_finishing
from .joins import order_and_join, travel
from .opening import plane_section
from .refusal import refuse_nothing
from .tool import Tool

__all__ = [
    "Toolpath",
    "plan_layers",
    "burr_region",
    "check_plan_size",
    "PATTERNS",
    "ERODE_STEPS",
    "LEFT_CAUSES",
    "Reach",
    "MAX_LAYERS",
    "MAX_PATH_LENGTH",
]

#: Most layers planned (the shipped mastoid has 10; planning takes about half a second a layer).
MAX_LAYERS = 200
#: Longest toolpath planned (m), estimated up front as layers x the cavity's footprint / the distance between passes
#: (the shipped mastoid: 1.4 m estimated, 0.56 m planned).
MAX_PATH_LENGTH = 50.0

PATTERNS = ("contour", "raster")
#: Heights dz in [-r, r] at which the erosion by the burr's ball is sampled (odd: dz = 0 among them).
ERODE_STEPS = 9
#: A bottom layer is added below the last one when it is at least this share of a layer deeper.
BOTTOM_STEP = 0.2
#: Bisections for the bottom layer's height.
BISECTIONS = 5
#: Why part of a layer's burr region is left (the columns of :attr:`Toolpath.left`): within a critical structure's
#: margin, no axis keeping the shaft off the bone, no axis through the opening, no move reaching the piece.
LEFT_CAUSES = schema.LEFT_CAUSES
#: Pieces of a region narrower than twice this (m) are slivers, dropped.
SLIVER = 5e-6

#: ``reach(region, height)``: the part of a region (shapely, local x, y at local height, m) where some candidate tool
#: axis keeps the shaft and the rim clear, and the areas (m^2) it took by cause (``"shaft"``, ``"rim"``, ``"critical"``).
Reach = Callable[[Any, float], tuple[Any, dict[str, float]]]


@dataclass(frozen=True)
class Toolpath:
    """The layered path as a polyline in the access frame.

    Attributes:
        points: (K, 3) burr centres, local m, in milling order (unsmoothed, unsampled).
        layer: (K,) layer of each point, 1 at the top; -k on the move into layer k.
        heights: (L,) local height of each layer (m, < 0).
        regions: the burr region of each layer (shapely, local x, y).
        centroids: (L, 3) local centroid of each region, at its height.
        left: (L, len(LEFT_CAUSES)) area (m^2) of each layer's burr region left out, by cause (:data:`LEFT_CAUSES`).
        unreached: the cavity's volume (m^3) below the deepest layer's reach (where the burr does not fit).
    """

    points: np.ndarray
    layer: np.ndarray
    heights: np.ndarray
    regions: tuple[Any, ...]
    centroids: np.ndarray
    left: np.ndarray
    unreached: float


def burr_region(
    cavity: MeshCavity,
    height: float,
    radius: float,
    tolerance: float,
    sections: dict[Any, Any],  # keyed by height (m), or (structure, height) for the critical structures
    exact: ExactClearance | None = None,
    removed: dict[str, float] | None = None,
) -> Any:
    """The burr centre's region at local ``height`` (module docstring); empty when the burr does not fit.

    With ``exact``, the region also keeps ``radius`` + margin from each critical structure (its sections eroded the
    same way) and its outline is pulled in wherever the exact clearance of the burr is below ``tolerance``
    (:func:`~robosculpt.task.mesh.exact.refine_region`); ``removed`` receives the area (m^2) the critical
    structures took (``"critical"``).
    """
    from shapely.geometry import MultiPolygon

    region = None
    top = -cavity.top_offset  # above the opening plane the wall is taken as the rim's extrusion (the opening's section)
    ball = radius + tolerance  # the ball grown by the tolerance, below as well as sideways
    offsets = [float(dz) for dz in np.append(_ball_heights(radius), (-ball, ball)) if height + dz < top]
    if height + ball >= top:  # the ball reaches the opening plane: the rim bounds it there too
        offsets.append(top - height)
    for dz in offsets:
        h = round(height + dz, 12)
        if h not in sections:
            sections[h] = cavity.section(h)
        s = sections[h]
        if s.is_empty:
            return MultiPolygon()
        shrunk = s.buffer(-np.sqrt(max(ball * ball - dz * dz, 0.0)), quad_segs=8)
        region = shrunk if region is None else region.intersection(shrunk)
        if region.is_empty:
            return MultiPolygon()
    if region is None:
        return MultiPolygon()
    if exact is not None:
        for i, (mesh, margin) in enumerate(exact.critical):
            reach = radius + margin + tolerance
            for dz in _ball_heights(reach):
                key = (i, round(height + dz, 12))
                if key not in sections:
                    sections[key] = plane_section(mesh, key[1])
                if not sections[key].is_empty:
                    before = region.area
                    region = region.difference(sections[key].buffer(np.sqrt(max(reach * reach - dz * dz, 0.0))))
                    if removed is not None:
                        removed["critical"] = removed.get("critical", 0.0) + before - region.area
        region = refine_region(region, height, lambda p: exact.burr(p, radius), accept=tolerance)
    return region


def _ball_heights(radius: float) -> np.ndarray:
    """:data:`ERODE_STEPS` heights dz evenly spaced over [-radius, radius] (shared by layers a multiple of the step
    apart, so that their sections are cut once)."""
    return np.linspace(-radius, radius, ERODE_STEPS)


def check_plan_size(cavity: MeshCavity, tool: Tool) -> None:
    """Refuse, before any planning, a toolpath of more than :data:`MAX_LAYERS` layers or about :data:`MAX_PATH_LENGTH` m.

    Raises:
        InvalidInput: naming ``tool.layer_depth`` (too many layers) or ``tool.step_over`` (too long a path).
    """
    layers = cavity.depth / tool.layer_depth
    if layers > MAX_LAYERS:
        raise InvalidInput(
            f"too many layers ({layers:.3g} for a cavity {cavity.depth * 1e3:.3g} mm deep)",
            field="tool.layer_depth",
            value=tool.layer_depth,
            expected=f"at most {MAX_LAYERS} layers: a layer depth of at least {cavity.depth / MAX_LAYERS:.3g} m",
        )
    extent = cavity.local_vertices.max(axis=0) - cavity.local_vertices.min(axis=0)
    step = tool.step_over * 2.0 * tool.burr_radius
    length = max(layers, 1.0) * float(extent[0] * extent[1]) / step
    if length > MAX_PATH_LENGTH:
        least = tool.step_over * length / MAX_PATH_LENGTH
        hint = f"a step-over of at least {least:.3g}" if least <= 1.0 else "fewer layers or a smaller cavity"
        raise InvalidInput(
            f"the toolpath would be too long (about {length:.3g} m)",
            field="tool.step_over",
            value=tool.step_over,
            expected=f"a path of at most {MAX_PATH_LENGTH:g} m: {hint}",
        )


def plan_layers(
    cavity: MeshCavity,
    tool: Tool,
    pattern: str,
    tolerance: float,
    exact: ExactClearance | None = None,
    reach: Reach | None = None,
) -> Toolpath:
    """Slice, fill and join the layers (module docstring), leaving what cannot be milled safely (rest machining).

    With ``exact`` the regions keep the exact clearances and the critical structures' margins; with ``reach`` each
    region keeps only where some candidate axis clears the shaft and the rim (``reach(region, height)`` gives the
    reachable part and the areas it took, by cause). A piece of a layer that no move inside the regions reaches
    is left (``access``); what lies below the deepest layer is ``unreached``.

    Raises:
        InvalidInput: nothing can be milled (the burr does not fit the first layer, or the first layer is left
            whole), naming why.
    """
    if pattern not in PATTERNS:
        raise InvalidInput("unknown pattern", field="path.pattern", value=pattern, expected=" | ".join(PATTERNS))
    check_plan_size(cavity, tool)
    r = tool.burr_radius
    sections: dict[Any, Any] = {}
    heights: list[float] = []
    regions: list[Any] = []
    left: list[dict[str, float]] = []
    first: dict[str, float] = {}

    def layer(h: float) -> tuple[Any, dict[str, float]]:
        removed: dict[str, float] = {}
        region = burr_region(cavity, h, r, tolerance, sections, exact, removed)
        if reach is not None and not region.is_empty:
            region, more = reach(region, h)
            for key, value in more.items():
                removed[key] = removed.get(key, 0.0) + value
        return _clean(region), removed

    k = 1
    while k * tool.layer_depth < cavity.depth:
        h = -k * tool.layer_depth
        region, removed = layer(h)
        if k == 1:
            first = removed
        if region.is_empty:
            break
        heights.append(h)
        regions.append(region)
        left.append(removed)
        k += 1
    if regions:  # the bottom: the deepest height between the last layer and the next where the burr still fits
        bottom = _deepest(layer, heights[-1], -k * tool.layer_depth)
        if bottom is not None and heights[-1] - bottom[0] > BOTTOM_STEP * tool.layer_depth:
            heights.append(bottom[0])
            regions.append(bottom[1])
            left.append(bottom[2])
    if not regions:
        refuse_nothing(cavity, r, tool, first, tolerance, erode_steps=ERODE_STEPS)
    heights, regions, left, finishing = with_finishing(layer, heights, regions, left, tool)
    steps = [tool.step_over * 2.0 * r] * len(regions)
    steps[-1] = min(steps[-1], floor_step(r))  # the deepest layer is all floor
    points, labels, regions = _join(regions, heights, left, steps, pattern, finishing)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    centroids = np.array([[g.centroid.x, g.centroid.y, h] for g, h in zip(regions, heights, strict=True)])
    table = np.array([[d.get(c, 0.0) for c in LEFT_CAUSES] for d in left], dtype=float).reshape(len(regions), len(LEFT_CAUSES))
    unreached = _unreached(cavity, heights[-1] - r)
    return Toolpath(points[keep], labels[keep], np.array(heights), tuple(regions), centroids, table, unreached)


def _join(
    regions: list[Any],
    heights: list[float],
    left: list[dict[str, float]],
    steps: list[float],
    pattern: str,
    finishing: list[list[np.ndarray] | None],
) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """The layers' pieces filled and joined (:mod:`~robosculpt.task.mesh.joins`): points (K, 3), labels (K,) and the
    regions less the pieces no move reaches (their area added to ``left``'s ``access``; a finishing layer's pieces
    are milled where reached, and what they miss its layers mill)."""
    from shapely.geometry import MultiPolygon, Point

    chunks: list[tuple[np.ndarray, int]] = []
    position: np.ndarray | None = None
    at: tuple[int, Any] = (0, None)  # the layer and the piece the burr is in
    kept: list[Any] = []
    for i, (h, region) in enumerate(zip(heights, regions, strict=True)):
        todo = polygons(region)
        stretches = finishing[i]
        if stretches is not None:  # a finishing layer: only the pieces its stretches run along
            todo = [g for g in todo if any(_along(s, g) for s in stretches)]
        done: list[Any] = []
        while todo:
            if position is None:
                piece, move = max(todo, key=lambda g: g.area), None
            else:
                here = np.asarray(position)
                piece, move = None, None
                for g in sorted(todo, key=lambda g: g.distance(Point(here))):
                    move = travel(here, at[0], at[1], g, i, heights, kept + [region])
                    if move is not None:
                        piece = g
                        break
                if piece is None:
                    break  # the rest of this layer is reached by no move: left
            todo.remove(piece)
            start = None if move is None else move[-1, :2]
            if stretches is None:
                loops = _fill(piece, steps[i], pattern, outward=(i % 2 == 0))
            else:
                loops = [s for s in stretches if _along(s, piece)]
            pts = order_and_join(loops, piece, start)
            if move is not None:
                chunks.append((move, -(i + 1) if at[0] < i else i + 1))
            chunks.append((np.column_stack([pts, np.full(len(pts), h)]), i + 1))
            position, at = pts[-1], (i, piece)
            done.append(piece)
        for g in todo if stretches is None else ():
            left[i]["access"] = left[i].get("access", 0.0) + g.area
        kept.append(MultiPolygon(done) if len(done) != 1 else done[0])
    points = np.vstack([c for c, _ in chunks])
    labels = np.concatenate([np.full(len(c), n) for c, n in chunks])
    return points, labels, kept


def _along(stretch: np.ndarray, piece: Any) -> bool:
    """Whether a finishing stretch runs along this piece's outline."""
    from shapely.geometry import Point

    return bool(piece.buffer(1e-7).contains(Point(stretch[0])))


def _clean(region: Any) -> Any:
    """The region without slivers: pieces narrower than a few microns, where no ring fits."""
    from shapely.geometry import MultiPolygon

    if region.is_empty:
        return MultiPolygon()
    g = region.buffer(-SLIVER).buffer(SLIVER).intersection(region)
    pieces = [p for p in polygons(g) if p.area > 1e-12]
    return MultiPolygon() if not pieces else (pieces[0] if len(pieces) == 1 else MultiPolygon(pieces))


def _deepest(layer: Any, good: float, bad: float) -> tuple[float, Any, dict[str, float]] | None:
    """Bisect (local heights, m) between a layer that fits the burr and a deeper one that does not."""
    best = None
    for _ in range(BISECTIONS):
        mid = 0.5 * (good + bad)
        region, removed = layer(mid)
        if region.is_empty:
            bad = mid
        else:
            good, best = mid, (mid, region, removed)
    return best


def _unreached(cavity: MeshCavity, reach: float) -> float:
    """The cavity's volume (m^3) below the deepest layer's reach ``reach`` (local m), by its sections."""
    if -reach >= cavity.depth:
        return 0.0
    hs = np.linspace(reach, -cavity.depth, 16)
    areas = np.array([cavity.section(float(h)).area for h in hs])
    return float(np.sum(0.5 * (areas[1:] + areas[:-1]) * -np.diff(hs)))


def _rings(geometry: Any) -> list[np.ndarray]:
    out = []
    for g in polygons(geometry):
        out.append(np.asarray(g.exterior.coords)[:, :2])
        out.extend(np.asarray(i.coords)[:, :2] for i in g.interiors)
    return out


def _fill(region: Any, step: float, pattern: str, outward: bool) -> list[np.ndarray]:
    """Open polylines (M, 2) that cover the region, in the order to mill them."""
    loops: list[np.ndarray] = []
    if pattern == "contour":
        level, current = 0, region
        while not current.is_empty and current.area > 1e-12:
            loops.extend(_rings(current))
            level += 1
            current = region.buffer(-level * step, quad_segs=8)
        return loops[::-1] if outward else loops
    from shapely.geometry import LineString

    minx, miny, maxx, maxy = region.bounds
    for j, y in enumerate(np.arange(miny + 0.5 * step, maxy, step)):
        cut = region.intersection(LineString([(minx - 1.0, y), (maxx + 1.0, y)]))
        segs = [
            np.asarray(g.coords)[:, :2] for g in getattr(cut, "geoms", [cut]) if g.geom_type == "LineString" and not g.is_empty
        ]
        segs.sort(key=lambda s: s[:, 0].min())
        for s in segs[:: (1 if j % 2 == 0 else -1)]:
            loops.append(s if (j % 2 == 0) == (s[0, 0] <= s[-1, 0]) else s[::-1])
    loops.extend(_rings(region))  # the finishing pass along the wall
    return loops
