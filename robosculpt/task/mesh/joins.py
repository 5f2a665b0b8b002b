"""Moves that join the passes of a layered path inside the burr regions (issue 14; pieces and rest machining, issue 23).

Within one piece (a polygon) of a layer's burr region, a move is straight when the segment lies in it,
else along the piece's outline (:func:`link`). Between two pieces of a layer, or from one layer into a
piece of the next, the burr rises through the layers above to the lowest one whose region holds both in
one piece, every layer passed holding the vertical lines (:func:`travel`); a piece no such move reaches
is left (``access``). All points are local (m); regions are shapely geometry in local x, y.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .opening import polygons

__all__ = ["link", "order_and_join", "travel", "COVER_TOL"]

#: Slack (m) of "the region covers this point or segment".
COVER_TOL = 1e-7


def link(a: np.ndarray, b: np.ndarray, piece: Any) -> np.ndarray:
    """A move (K, 2) from a to b inside ``piece`` (a polygon, or the region holding it): straight when the segment
    stays inside, else along the outline of its polygon nearest to a."""
    from shapely.geometry import LineString, Point

    if piece.buffer(COVER_TOL).covers(LineString([a, b])):
        return np.array([a, b])
    poly = min(polygons(piece), key=lambda g: g.distance(Point(a)))
    pts = np.asarray(poly.exterior.coords)[:-1, :2]
    n = len(pts)
    ia = int(np.argmin(np.linalg.norm(pts - a, axis=1)))
    ib = int(np.argmin(np.linalg.norm(pts - b, axis=1)))
    forward = pts[(ia + np.arange((ib - ia) % n + 1)) % n]
    backward = pts[(ia - np.arange((ia - ib) % n + 1)) % n]
    walk = min((forward, backward), key=lambda w: float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum()))
    return np.vstack([a, walk, b])


def order_and_join(loops: list[np.ndarray], piece: Any, start: np.ndarray | None) -> np.ndarray:
    """The loops of one piece in order, each closed ring entered at its point nearest to where the burr is, joined
    inside the piece."""
    out: list[np.ndarray] = []
    here = start
    for loop in loops:
        closed = len(loop) > 2 and np.allclose(loop[0], loop[-1])
        if here is not None and closed:
            ring = loop[:-1]
            i = int(np.argmin(np.round(np.linalg.norm(ring - here, axis=1), 9)))  # a tie within 1e-9 m: the first
            loop = np.vstack([ring[i:], ring[:i], ring[i : i + 1]])
        if here is not None and (out or not np.allclose(here, loop[0])):
            out.append(link(here, loop[0], piece))
        out.append(loop)
        here = loop[-1]
    return np.vstack(out)


def travel(
    x: np.ndarray, m: int, piece_a: Any, piece_b: Any, i: int, heights: list[float], regions: list[Any]
) -> np.ndarray | None:
    """A move (K, 3) from x (in ``piece_a`` of layer m) to a point of ``piece_b`` of layer i >= m, or None.

    It rises at x' (the nearest point to x that every layer from m up to j holds) to the lowest layer j <= min(m, i - 1)
    whose region has one piece P meeting both columns, crosses P to y' (the nearest point of B's column in P), and
    descends to layer i. The move ends at y' on layer i.
    """
    from shapely.geometry import Point
    from shapely.ops import nearest_points

    col_a, col_b = piece_a, piece_b
    for j in range(min(m, i - 1), -1, -1):
        if j < m:
            col_a = col_a.intersection(regions[j])
        col_b = col_b.intersection(regions[j])
        if col_a.is_empty or col_b.is_empty:
            return None
        for poly in polygons(regions[j]):
            pa, pb = poly.intersection(col_a), poly.intersection(col_b)
            if pa.is_empty or pb.is_empty or pa.area < 1e-14 or pb.area < 1e-14:
                continue
            pa, pb = _interior(pa), _interior(pb)
            xa = np.array(nearest_points(pa, Point(x))[0].coords[0])
            yb = np.array(nearest_points(pb, Point(xa))[0].coords[0])
            h_m, h_j, h_i = heights[m], heights[j], heights[i]
            first = link(x, xa, piece_a)
            across = link(xa, yb, poly)
            return np.vstack(
                [
                    np.column_stack([first, np.full(len(first), h_m)]),
                    np.column_stack([across, np.full(len(across), h_j)]),
                    [[yb[0], yb[1], h_i]],
                ]
            )
    return None


def _interior(g: Any) -> Any:
    """``g`` shrunk by a hair where it can be, so that the points picked in it lie strictly inside every region."""
    inner = g.buffer(-10 * COVER_TOL)
    return g if inner.is_empty else inner
