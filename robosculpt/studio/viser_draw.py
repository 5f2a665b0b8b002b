"""The viser adapter of the scene description (:mod:`robosculpt.view.scene_items`): each item as a
viser node, optionally below a parent frame (the studio's placement gizmo at the section frame).

Spelling only, no decision: viser's world is z-up as the robot's; a cylinder or a mesh is a
double-sided triangle mesh (:meth:`~robosculpt.view.scene_items.Cylinder.mesh`), a sphere or an
ellipsoid an icosphere (scaled), a box viser's box, a line its segments (0.8 mm thick), a triad a frame.
An item's node is ``PARENT/KEY``, or ``PARENT/KEY_PART`` for one of several of a role.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..view.scene_items import Box, Cylinder, Ellipsoid, Item, Mesh, Polyline, Sphere, Triad

if TYPE_CHECKING:
    import viser

__all__ = ["draw_items", "node_name", "rgb", "wxyz", "LINE_THICKNESS"]

#: Thickness (m) of the path lines.
LINE_THICKNESS = 0.0008


def rgb(colour: int) -> tuple[int, int, int]:
    """0xRRGGBB as an (r, g, b) tuple of 0-255."""
    return ((colour >> 16) & 255, (colour >> 8) & 255, colour & 255)


def wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    import viser.transforms as tf

    return np.asarray(tf.SO3.from_matrix(np.asarray(R, dtype=float)).wxyz)


def node_name(item: Item, parent: str = "") -> str:
    """The viser node of an item below ``parent``."""
    return f"{parent}/{item.key}" + (f"_{item.part}" if item.part else "")


def draw_items(
    scene: viser.SceneApi, items: Iterable[Item], parent: str = "", frame: np.ndarray | None = None
) -> dict[str, viser.SceneNodeHandle]:
    """Add each item to ``scene`` (a ``viser.SceneApi``) below ``parent``, whose world pose is ``frame`` (4x4; None: the world).

    Returns:
        The nodes' handles by name (remove them with ``handle.remove()``).
    """
    T = np.eye(4) if frame is None else np.asarray(frame, dtype=float)
    R, o = T[:3, :3], T[:3, 3]

    def local(p: np.ndarray) -> np.ndarray:
        return (np.asarray(p, dtype=float) - o) @ R

    handles: dict[str, viser.SceneNodeHandle] = {}
    for item in items:
        name = node_name(item, parent)
        if isinstance(item, Triad):
            M = item.pose
            handles[name] = scene.add_frame(
                name, axes_length=item.scale, axes_radius=0.075 * item.scale, position=local(M[:3, 3]), wxyz=wxyz(R.T @ M[:3, :3])
            )
            continue
        look = item.look
        style: dict[str, Any] = {
            "color": rgb(look.colour),
            "opacity": look.opacity if look.opacity < 1 else None,
            "visible": look.visible is not False,
        }
        if isinstance(item, (Mesh, Cylinder)):
            vertices, faces = (item.vertices, item.faces) if isinstance(item, Mesh) else item.mesh()
            handles[name] = scene.add_mesh_simple(name, local(vertices), faces, side="double", **style)
        elif isinstance(item, Sphere):
            handles[name] = scene.add_icosphere(name, radius=float(item.radius), position=local(item.centre), **style)
        elif isinstance(item, Ellipsoid):
            M = item.pose
            a, b, c = (float(s) for s in item.semi_axes)
            handles[name] = scene.add_icosphere(
                name, radius=1.0, scale=(a, b, c), position=local(M[:3, 3]), wxyz=wxyz(R.T @ M[:3, :3]), **style
            )
        elif isinstance(item, Box):
            handles[name] = scene.add_box(name, dimensions=tuple(item.size), position=local(item.centre), **style)
        elif isinstance(item, Polyline) and len(item.points) >= 2:  # a single point draws no line
            segments = local(item.segments())
            handles[name] = scene.add_line_segments(
                name, segments, rgb(look.colour), thickness=LINE_THICKNESS, visible=style["visible"]
            )
    return handles
