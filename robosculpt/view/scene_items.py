"""The scene described once: what a 3-D view draws of a task or a run, its colours and opacities.

Both live views render this description with a thin adapter: the meshcat scene of the static page
and ``view --open`` (:mod:`robosculpt.view.meshcat_draw`, used by :class:`~robosculpt.view.Scene`)
and the studio's viser scene (:mod:`robosculpt.studio.scene`). What an item is (a cone of height h_c,
a loop of the opening circle, the head ellipsoid), where it is and how it looks is decided here;
an adapter only says how its library spells it (three.js primitives and their y-up axis in meshcat,
triangle meshes under the placement gizmo in viser).

Every item is in world coordinates (m) and carries a ``key``, the role it plays (the keys of
:data:`robosculpt.view.nodes.PATHS`, plus ``"cavity"`` and ``"critical"`` for a mesh cavity and its
critical structures), and a ``part`` naming one of several items of one role (``"layer_003"``, ``"1_nerve"``).

==================  ==============================================================================
``cone``            the cone (4.1.1) as a frustum: opening radius r_b at the top, radius at depth h_c
``section``         the section disc of radius r_s at o_s (a flat cylinder)
``opening``         the opening circle (radius r_b, at o_b), a closed line
``clearance_sphere``  the sphere of radius s_cl (4.21) around o_s, toggled
``cavity``          a mesh cavity (drawn instead of the cone), translucent in the cone's orange
``critical``        each critical structure of a mesh cavity, magenta
``head``, ``table`` the patient (:class:`~robosculpt.task.PatientModel`): the head (ellipsoid or mesh), toggled, its table
``desired``         the desired tool-tip path p_d, one line a layer for a mesh task (two shades)
``achieved``        the achieved tool-tip path (FK of q)
``tool_axes``       desired tool-axis traces (figures 4.19-4.20): segments p_d - L z_d .. p_d
``o_s``             the section frame's triad
``removed``         a simulated cut's removed volume (its surface), translucent grey
``residual``        the cavity the cut left (its surface), coloured by the residual thickness
==================  ==============================================================================
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .. import schema
from ..task.cone.cavity import Cone
from ..task.patient import PatientModel
from .nodes import COLOURS, pose

__all__ = [
    "Look",
    "Mesh",
    "Cylinder",
    "Sphere",
    "Ellipsoid",
    "Box",
    "Polyline",
    "Triad",
    "Item",
    "cavity_items",
    "patient_items",
    "desired_items",
    "achieved_item",
    "tool_axes_item",
    "section_frame_item",
    "cut_items",
    "thickness_colours",
    "SECTION_THICKNESS",
]

#: Thickness (m) of the section disc (a flat cylinder).
SECTION_THICKNESS = 0.0005


@dataclass(frozen=True)
class Look:
    """How an item looks.

    Attributes:
        colour: 0xRRGGBB.
        opacity: 1 opaque .. 0 invisible.
        depth_write: False for a translucent shell that must not hide what lies inside it (the cone, the head).
        visible: initial visibility of an item the page lets the user toggle; None: always shown.
    """

    colour: int
    opacity: float = 1.0
    depth_write: bool = True
    visible: bool | None = None


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: vertices (V, 3) in m, faces (F, 3) as vertex indices; ``colours`` (V, 3) in 0..1 colour
    each vertex (then ``look.colour`` is what a renderer without vertex colours draws)."""

    key: str
    vertices: np.ndarray
    faces: np.ndarray
    look: Look
    part: str = ""
    colours: np.ndarray | None = None


@dataclass(frozen=True)
class Cylinder:
    """A cylinder or frustum along the z axis of ``pose`` (4x4), centred on its origin: height (m),
    radius_top at +height/2, radius_bottom at -height/2 (m)."""

    key: str
    height: float
    radius_top: float
    radius_bottom: float
    pose: np.ndarray
    look: Look
    part: str = ""

    def mesh(self, segments: int = 48) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (world, m) and faces of its wall and both caps (a radius of 0 makes an apex)."""
        ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
        ring = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
        h = 0.5 * self.height
        top, bottom = ring * self.radius_top + [0.0, 0.0, h], ring * self.radius_bottom + [0.0, 0.0, -h]
        local = np.vstack([top, bottom, [[0.0, 0.0, h], [0.0, 0.0, -h]]])
        i = np.arange(segments)
        j = (i + 1) % segments
        n = segments
        wall = np.r_[np.c_[i, j, n + i], np.c_[j, n + j, n + i]]
        caps = np.r_[np.c_[np.full(n, 2 * n), j, i], np.c_[np.full(n, 2 * n + 1), n + i, n + j]]
        vertices = local @ self.pose[:3, :3].T + self.pose[:3, 3]
        return vertices, np.r_[wall, caps].astype(np.int64)


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` (m) around ``centre`` (m)."""

    key: str
    radius: float
    centre: np.ndarray
    look: Look
    part: str = ""


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid of semi-axes (m) along the axes of ``pose`` (4x4)."""

    key: str
    semi_axes: np.ndarray
    pose: np.ndarray
    look: Look
    part: str = ""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box of side lengths ``size`` (m) centred on ``centre`` (m)."""

    key: str
    size: np.ndarray
    centre: np.ndarray
    look: Look
    part: str = ""


@dataclass(frozen=True)
class Polyline:
    """Points (N, 3) in m joined as a ``strip`` (p0-p1-...), a ``loop`` (closed) or ``segments`` (pairs)."""

    key: str
    points: np.ndarray
    look: Look
    kind: Literal["strip", "loop", "segments"] = "strip"
    part: str = ""

    def segments(self) -> np.ndarray:
        """The line as (M, 2, 3) segments (what a renderer without strips draws)."""
        p = self.points
        if self.kind == "segments":
            return p.reshape(-1, 2, 3)
        if self.kind == "loop":
            p = np.vstack([p, p[:1]])
        return np.stack([p[:-1], p[1:]], axis=1)


@dataclass(frozen=True)
class Triad:
    """The x, y, z axes (red, green, blue) of ``pose`` (4x4), each ``scale`` m long."""

    key: str
    pose: np.ndarray
    scale: float
    part: str = ""


Item = Mesh | Cylinder | Sphere | Ellipsoid | Box | Polyline | Triad


def _translucent(colour: int, opacity: float, visible: bool | None = None) -> Look:
    return Look(colour, opacity, depth_write=False, visible=visible)


def cavity_items(
    cone: Cone | None, meshes: Sequence[tuple[str, np.ndarray, np.ndarray]] = (), show_sphere: bool = True
) -> list[Item]:
    """The cavity: a mesh cavity and its critical structures when given, else the cone (4.1.1), its
    section disc and opening circle, and the clearance sphere (4.21); [] without either."""
    if meshes:
        items: list[Item] = []
        for i, (name, vertices, faces) in enumerate(meshes):
            look = _translucent(COLOURS["cone"], 0.45) if i == 0 else _translucent(COLOURS["critical"], 0.9)
            part = f"{i}_{name.replace(' ', '_')}"
            items.append(
                Mesh("cavity" if i == 0 else "critical", np.asarray(vertices, float), np.asarray(faces, np.int64), look, part)
            )
        return items
    if cone is None:
        return []
    z = cone.z_axis
    bottom = float(cone.radius_at_depth(cone.height))
    return [
        Cylinder(
            "cone",
            cone.height,
            cone.opening_radius,
            bottom,
            pose(cone.rotation, cone.opening_centre - 0.5 * cone.height * z),
            _translucent(COLOURS["cone"], 0.45),
        ),
        Cylinder(
            "section",
            SECTION_THICKNESS,
            cone.section_radius,
            cone.section_radius,
            pose(cone.rotation, cone.origin),
            Look(COLOURS["section"], 0.8),
        ),
        Polyline("opening", cone.circle("opening"), Look(COLOURS["opening"]), "loop"),
        Sphere("clearance_sphere", cone.sphere_radius, cone.origin, _translucent(COLOURS["clearance_sphere"], 0.12, show_sphere)),
    ]


def patient_items(patient: PatientModel | None, show_head: bool = True) -> list[Item]:
    """The head, its ellipsoid or its mesh (translucent, toggled), and the table under it when the patient has one."""
    if patient is None:
        return []
    look = _translucent(COLOURS["head"], 0.22, show_head)
    items: list[Item] = [
        Mesh("head", patient.surface.vertices, patient.surface.faces, look)
        if patient.surface is not None
        else Ellipsoid("head", patient.semi_axes, pose(patient.rotation, patient.centre), look)
    ]
    if patient.table_centre is not None and patient.table_size is not None:
        items.append(Box("table", patient.table_size, patient.table_centre, Look(COLOURS["table"], 0.5)))
    return items


def desired_items(points: np.ndarray, layers: np.ndarray | None = None) -> list[Item]:
    """The desired tool-tip path through ``points`` (m, (N, 3)): one line, or one a layer (alternate shades)
    when each point's layer is given."""
    if layers is None:
        return [Polyline("desired", points, Look(COLOURS["desired"]))]
    layers = np.asarray(layers)
    return [
        Polyline("desired", points[layers == k], Look(COLOURS["layers"][int(k) % 2]), part=f"layer_{int(k):03d}")
        for k in np.unique(layers)
    ]


def achieved_item(points: np.ndarray) -> Polyline:
    """The achieved tool-tip path through ``points`` (m, (N, 3))."""
    return Polyline("achieved", points, Look(COLOURS["achieved"]))


def tool_axes_item(tips: np.ndarray, axes: np.ndarray, length: float) -> Polyline:
    """Tool-axis traces: a segment ``tip - length * axis .. tip`` at each tip (m, (K, 3)); axes (K, 3) unit z_d."""
    tails = tips - length * axes
    return Polyline("tool_axes", np.stack([tails, tips], axis=1).reshape(-1, 3), Look(COLOURS["tool_axes"]), "segments")


def section_frame_item(cone: Cone, scale: float) -> Triad:
    """The section frame (o_s, R_s)'s triad."""
    return Triad("o_s", pose(cone.rotation, cone.origin), scale)


def thickness_colours(thickness: np.ndarray, top: float) -> np.ndarray:
    """(V, 3) colours in 0..1 of residual thicknesses (m): the residual ramp's first colour at 0, its last at ``top``."""
    ramp = np.array([[(c >> 16) & 255, (c >> 8) & 255, c & 255] for c in COLOURS["residual"]], dtype=float) / 255.0
    s = np.clip(np.asarray(thickness, dtype=float) / max(float(top), 1e-12), 0.0, 1.0)[:, None]
    return (1.0 - s) * ramp[0] + s * ramp[1]


def cut_items(cut: Mapping[str, Any], path: bool = True, show_residual: bool = True) -> list[Item]:
    """A simulated cut (a ``cut`` file's arrays): the removed volume (translucent), the residual material coloured
    by its thickness (:func:`thickness_colours`, up to the thickest) and, when ``path``, the achieved burr path."""
    items: list[Item] = []
    removed_f = np.asarray(cut[schema.REMOVED_FACES], dtype=np.int64)
    if len(removed_f):
        items.append(
            Mesh("removed", np.asarray(cut[schema.REMOVED_VERTICES], float), removed_f, _translucent(COLOURS["removed"], 0.3))
        )
    residual_f = np.asarray(cut[schema.RESIDUAL_FACES], dtype=np.int64)
    if len(residual_f):
        thick = np.asarray(cut[schema.RESIDUAL_THICKNESS], dtype=float)
        top = float(thick.max()) if thick.size else 0.0
        look = Look(COLOURS["residual"][1], 1.0, visible=show_residual)
        items.append(
            Mesh(
                "residual",
                np.asarray(cut[schema.RESIDUAL_VERTICES], float),
                residual_f,
                look,
                colours=thickness_colours(thick, top),
            )
        )
    if path:
        items.append(achieved_item(np.asarray(cut[schema.BURR_CENTRE], dtype=float)))
    return items
