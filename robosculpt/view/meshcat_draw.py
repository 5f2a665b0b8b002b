"""The meshcat adapter of the scene description (:mod:`robosculpt.view.scene_items`): each item as a
three.js object at its node of :data:`robosculpt.view.nodes.PATHS`.

Spelling only, no decision: a cylinder is three.js's ``CylinderGeometry``, whose axis is y (hence
``@ Y_UP``); a sphere, an ellipsoid and a box are meshcat's primitives; a line is ``Line``,
``LineLoop`` or ``LineSegments`` of float32 vertices; a triad is meshcat's ``triad``. Materials are
Lambert (lines: basic, 2 px); a translucent shell does not write depth.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from .nodes import PATHS, Y_UP, translation
from .scene_items import Box, Cylinder, Ellipsoid, Item, Look, Mesh, Polyline, Sphere, Triad

__all__ = ["draw_items", "item_path"]

#: Nodes of the keys that are not in PATHS: a mesh cavity's parts hang under ``cavity/mesh``.
_PATHS = {**PATHS, "cavity": PATHS["cavity_mesh"], "critical": PATHS["cavity_mesh"]}


def item_path(item: Item) -> str:
    """The meshcat node of an item: ``PATHS[key]``, then ``/part`` when it has one."""
    base = _PATHS[item.key]
    return f"{base}/{item.part}" if item.part else base


def _material(g: Any, look: Look) -> Any:
    extra: dict[str, Any] = {} if look.depth_write else {"depthWrite": False}
    return g.MeshLambertMaterial(color=look.colour, opacity=look.opacity, transparent=look.opacity < 1, **extra)


def draw_items(vis: Any, items: Iterable[Item]) -> None:
    """Send each item to the meshcat visualizer ``vis`` (a ``meshcat.Visualizer``)."""
    import meshcat.geometry as g

    for item in items:
        node = vis[item_path(item)]
        if isinstance(item, Mesh) and item.colours is not None:  # vertex colours: a white material that takes them
            colours = np.ascontiguousarray(item.colours, dtype=np.float32)
            material = g.MeshLambertMaterial(
                color=0xFFFFFF, vertexColors=True, opacity=item.look.opacity, transparent=item.look.opacity < 1
            )
            node.set_object(g.TriangularMeshGeometry(item.vertices, item.faces, color=colours), material)
        elif isinstance(item, Mesh):
            node.set_object(g.TriangularMeshGeometry(item.vertices, item.faces), _material(g, item.look))
        elif isinstance(item, Cylinder):
            shape = g.Cylinder(item.height, radiusTop=item.radius_top, radiusBottom=item.radius_bottom)
            node.set_object(shape, _material(g, item.look))
            node.set_transform(item.pose @ Y_UP)
        elif isinstance(item, Sphere):
            node.set_object(g.Sphere(item.radius), _material(g, item.look))
            node.set_transform(translation(item.centre))
        elif isinstance(item, Ellipsoid):
            node.set_object(g.Ellipsoid(item.semi_axes), _material(g, item.look))
            node.set_transform(item.pose)
        elif isinstance(item, Box):
            node.set_object(g.Box(item.size), _material(g, item.look))
            node.set_transform(translation(item.centre))
        elif isinstance(item, Polyline):
            kind = {"strip": g.Line, "loop": g.LineLoop, "segments": g.LineSegments}[item.kind]
            geometry = g.PointsGeometry(np.ascontiguousarray(item.points, dtype=np.float32).T)
            node.set_object(kind(geometry, g.LineBasicMaterial(color=item.look.colour, linewidth=2)))
        elif isinstance(item, Triad):
            node.set_object(g.triad(item.scale))
            node.set_transform(item.pose)
        if not isinstance(item, Triad) and item.look.visible is not None:
            node.set_property("visible", bool(item.look.visible))
