"""The layered toolpath of a mesh cavity (issue 14; the thesis's irregular sections, 7.2).

From the opening down, the cavity is cut by planes normal to the access direction every
``layer_depth``. In each layer the burr's centre keeps to the *burr region*: the points at least the
burr radius r from the wall in 3-D, i.e. the cavity eroded by a ball of radius r. With the cavity as
a stack of sections S(h), that is the intersection over dz in [-r, r] of S(h + dz) offset inwards by
sqrt(r^2 - dz^2) (shapely), sampled at :data:`ERODE_STEPS` heights and at the opening plane, less
a tolerance for the smoothing; above the opening plane there is air, not bone, so those heights
impose nothing. The
region is filled with contour-parallel rings (``contour``) or raster lines and a finishing ring
(``raster``) at the step-over; rings, lines and layers are joined by moves that stay in the region
(straight when the segment lies inside it, else along its outline). Below the last whole layer, a
bottom layer sits at the deepest height where the burr still fits (bisection).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import InvalidInput
from .cavity import MeshCavity, polygons
from .tool import Tool

__all__ = [
    "Toolpath",
    "plan_layers",
    "burr_region",
    "check_plan_size",
    "PATTERNS",
    "ERODE_STEPS",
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
#: Share of the cavity's volume allowed below the last layer's reach before it is an error.
UNREACHED_SHARE = 0.05


@dataclass(frozen=True)
class Toolpath:
    """The layered path as a polyline in the access frame.

    Attributes:
        points: (K, 3) burr centres, local m, in milling order (unsmoothed, unsampled).
        layer: (K,) layer of each point, 1 at the top; -k on the move into layer k.
        heights: (L,) local height of each layer (m, < 0).
        regions: the burr region of each layer (shapely, local x, y).
        centroids: (L, 3) local centroid of each region, at its height.
    """

    points: np.ndarray
    layer: np.ndarray
    heights: np.ndarray
    regions: tuple[Any, ...]
    centroids: np.ndarray


def burr_region(cavity: MeshCavity, height: float, radius: float, tolerance: float, sections: dict[float, Any]) -> Any:
    """The burr centre's region at local ``height`` (module docstring); empty when the burr does not fit."""
    from shapely.geometry import MultiPolygon

    region = None
    top = -cavity.top_offset  # above the opening plane the wall is taken as the rim's extrusion (the opening's section)
    offsets = [float(dz) for dz in np.linspace(-radius, radius, ERODE_STEPS) if height + dz < top]
    if height + radius >= top:  # the ball reaches the opening plane: the rim bounds it there too
        offsets.append(top - height)
    for dz in offsets:
        h = round(height + dz, 12)
        if h not in sections:
            sections[h] = cavity.section(h)
        s = sections[h]
        if s.is_empty:
            return MultiPolygon()
        shrunk = s.buffer(-(np.sqrt(max(radius * radius - dz * dz, 0.0)) + tolerance), quad_segs=8)
        region = shrunk if region is None else region.intersection(shrunk)
        if region.is_empty:
            return MultiPolygon()
    return MultiPolygon() if region is None else region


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


def plan_layers(cavity: MeshCavity, tool: Tool, pattern: str, tolerance: float) -> Toolpath:
    """Slice, fill and join the layers (module docstring).

    Raises:
        InvalidInput: the burr does not fit the opening's layer, or the cavity narrows below the burr's
            diameter with more than :data:`UNREACHED_SHARE` of its volume below (naming the layer), or a
            pocket of a layer cannot be reached from the layer above.
    """
    if pattern not in PATTERNS:
        raise InvalidInput("unknown pattern", field="path.pattern", value=pattern, expected=" | ".join(PATTERNS))
    check_plan_size(cavity, tool)
    r = tool.burr_radius
    sections: dict[float, Any] = {}
    heights: list[float] = []
    regions: list[Any] = []
    k = 1
    while k * tool.layer_depth < cavity.depth:
        h = -k * tool.layer_depth
        region = burr_region(cavity, h, r, tolerance, sections)
        if region.is_empty or region.area < 1e-12:
            break
        if regions:
            _check_reachable(region, regions[-1], k, h)
        heights.append(h)
        regions.append(region)
        k += 1
    if regions:  # the bottom: the deepest height between the last layer and the next where the burr still fits
        bottom = _deepest(cavity, heights[-1], -k * tool.layer_depth, r, tolerance, sections)
        if bottom is not None and heights[-1] - bottom[0] > BOTTOM_STEP * tool.layer_depth:
            heights.append(bottom[0])
            regions.append(bottom[1])
    if not regions:
        message, name, value, expected = _misfit(cavity, -tool.layer_depth, r, tolerance)
        raise InvalidInput(message, field=name, value=value, expected=expected, index=1)
    _check_unreached(cavity, heights[-1] - r, len(regions) + 1, tool)
    step = tool.step_over * 2.0 * r
    chunks: list[tuple[np.ndarray, int]] = []
    position: np.ndarray | None = None
    for i, (h, region) in enumerate(zip(heights, regions, strict=True)):
        loops = _fill(region, step, pattern, outward=(i % 2 == 0))
        layer_pts = _order_and_join(loops, region, position)
        if position is not None:
            chunks.append((_layer_link(position, layer_pts[0], regions[i - 1], region, heights[i - 1], h, i + 1), -(i + 1)))
        chunks.append((np.column_stack([layer_pts, np.full(len(layer_pts), h)]), i + 1))
        position = layer_pts[-1]
    points = np.vstack([c for c, _ in chunks])
    layer = np.concatenate([np.full(len(c), n) for c, n in chunks])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    centroids = np.array([[g.centroid.x, g.centroid.y, h] for g, h in zip(regions, heights, strict=True)])
    return Toolpath(points[keep], layer[keep], np.array(heights), tuple(regions), centroids)


def _misfit(cavity: MeshCavity, height: float, radius: float, tolerance: float) -> tuple[str, str, float, str]:
    """What did not fit where (message, field, value, expected): the first layer at local ``height`` (m), and the
    section within the burr's reach that holds the least of the ball's slice there (the widest circle it holds
    against the slice's diameter)."""
    import shapely

    where = f"the burr (radius {radius * 1e3:.3g} mm) does not fit the cavity's first layer at depth {-height * 1e3:.3g} mm"
    narrower = "a burr narrower than the cavity's sections"
    if -height >= cavity.depth:
        deep = f"a layer depth under the cavity's depth, {cavity.depth:.3g} m"
        return f"{where}: the cavity is only {cavity.depth * 1e3:.3g} mm deep", "tool.layer_depth", -height, deep
    top = -cavity.top_offset
    offsets = [float(dz) for dz in np.linspace(-radius, radius, ERODE_STEPS) if height + dz < top]
    if height + radius >= top:
        offsets.append(top - height)
    worst: tuple[float, float, float, float] | None = None  # (shortfall, depth, widest, needed), m
    for dz in offsets:
        section = cavity.section(round(height + dz, 12))
        need = 2.0 * (np.sqrt(max(radius * radius - dz * dz, 0.0)) + tolerance)
        wide = 0.0 if section.is_empty else 2.0 * float(shapely.maximum_inscribed_circle(section, 1e-6).length)
        if worst is None or need - wide > worst[0]:
            worst = (need - wide, -(height + dz), wide, need)
    assert worst is not None
    short, depth, wide, need = worst
    if short <= 0.0:
        text = "each section within the burr's reach holds its slice of the ball, but not at one place (the wall leans there)"
    elif wide == 0.0:
        text = f"the burr's ball reaches depth {depth * 1e3:.3g} mm, below the cavity's bottom ({cavity.depth * 1e3:.3g} mm)"
    else:
        text = (
            f"the section at depth {depth * 1e3:.3g} mm holds a circle {wide * 1e3:.3g} mm across at most, "
            f"the burr's ball is {need * 1e3:.3g} mm across there (its diameter {2e3 * radius:.3g} mm)"
        )
    return f"{where}: {text}", "tool.burr_radius", radius, narrower


def _deepest(
    cavity: MeshCavity, good: float, bad: float, radius: float, tolerance: float, sections: dict[float, Any]
) -> tuple[float, Any] | None:
    """Bisect (local heights, m) between a layer that fits the burr and a deeper one that does not."""
    best = None
    for _ in range(BISECTIONS):
        mid = 0.5 * (good + bad)
        region = burr_region(cavity, mid, radius, tolerance, sections)
        if region.is_empty or region.area < 1e-12:
            bad = mid
        else:
            good, best = mid, (mid, region)
    return best


def _check_reachable(region: Any, above: Any, layer: int, height: float) -> None:
    for g in polygons(region):
        if not g.intersects(above):
            raise InvalidInput(
                f"layer {layer} at depth {-height * 1e3:.3g} mm: a pocket of {g.area * 1e6:.3g} mm^2 cannot be reached from the "
                "layer above (the cavity narrows below the burr's diameter)",
                field="tool.burr_radius",
                index=layer,
                expected="a smaller burr, or a cavity without undercuts",
            )


def _check_unreached(cavity: MeshCavity, reach: float, layer: int, tool: Tool) -> None:
    """Error when more than UNREACHED_SHARE of the volume lies below the last layer's reach ``reach`` (local m)."""
    if -reach >= cavity.depth:
        return
    hs = np.linspace(reach, -cavity.depth, 16)
    areas = np.array([cavity.section(float(h)).area for h in hs])
    below = float(np.sum(0.5 * (areas[1:] + areas[:-1]) * -np.diff(hs)))
    total = cavity.volume()
    if below > UNREACHED_SHARE * total:
        raise InvalidInput(
            f"layer {layer} at depth {layer * tool.layer_depth * 1e3:.3g} mm has no room for the burr's centre: the cavity "
            f"narrows below the burr's diameter ({2e3 * tool.burr_radius:.3g} mm) and {below / total:.0%} of its volume "
            "lies below",
            field="tool.burr_radius",
            value=tool.burr_radius,
            expected="a burr narrower than the cavity's narrowest section",
            index=layer,
        )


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


def _order_and_join(loops: list[np.ndarray], region: Any, start: np.ndarray | None) -> np.ndarray:
    """The loops in order, each closed ring entered at its point nearest to where the burr is, joined inside the region."""
    out: list[np.ndarray] = []
    here = start
    for loop in loops:
        closed = len(loop) > 2 and np.allclose(loop[0], loop[-1])
        if here is not None and closed:
            ring = loop[:-1]
            i = int(np.argmin(np.round(np.linalg.norm(ring - here, axis=1), 9)))  # a tie within 1e-9 m: the first
            loop = np.vstack([ring[i:], ring[:i], ring[i : i + 1]])
        if here is not None and out:
            out.append(_link(here, loop[0], region))
        out.append(loop)
        here = loop[-1]
    return np.vstack(out)


def _link(a: np.ndarray, b: np.ndarray, region: Any) -> np.ndarray:
    """A move from a to b inside the region: straight when it stays inside, else along the nearest outline."""
    from shapely.geometry import LineString, Point

    if region.buffer(1e-7).covers(LineString([a, b])):
        return np.array([a, b])
    poly = min(polygons(region), key=lambda g: g.distance(Point(a)))
    pts = np.asarray(poly.exterior.coords)[:-1, :2]
    n = len(pts)
    ia = int(np.argmin(np.linalg.norm(pts - a, axis=1)))
    ib = int(np.argmin(np.linalg.norm(pts - b, axis=1)))
    forward = pts[(ia + np.arange((ib - ia) % n + 1)) % n]
    backward = pts[(ia - np.arange((ia - ib) % n + 1)) % n]
    walk = min((forward, backward), key=lambda w: float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()))
    return np.vstack([a, walk, b])


def _layer_link(a: np.ndarray, b: np.ndarray, region_a: Any, region_b: Any, h_a: float, h_b: float, layer: int) -> np.ndarray:
    """From a (end of the layer above, at h_a) down to b (start of the next, at h_b), inside both regions."""
    from shapely.geometry import Point

    if region_a.buffer(1e-7).covers(Point(b)):
        flat = _link(a, b, region_a)
        return np.vstack([np.column_stack([flat, np.full(len(flat), h_a)]), [[b[0], b[1], h_b]]])
    if region_b.buffer(1e-7).covers(Point(a)):
        flat = _link(a, b, region_b)
        return np.vstack([[[a[0], a[1], h_a]], np.column_stack([flat, np.full(len(flat), h_b)])])
    raise InvalidInput(
        f"layer {layer}: no move inside the cavity joins it to the layer above",
        field="tool.layer_depth",
        index=layer,
        expected="a smaller layer depth",
    )
