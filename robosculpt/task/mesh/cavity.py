"""A segmented cavity placed at the patient (issue 14; the thesis's recommendation 7.2).

The volume to remove is a closed mesh (:mod:`robosculpt.task.mesh.io`) placed in the robot's
base frame by ``origin + R p_file``. The *access frame* generalises the cone's section frame
(4.1.1): its z axis z_s is ``access`` (out of the cavity), its x and y axes are those of R turned
by the smallest rotation taking the file's z onto ``access``, and its origin o_b is the centroid of
the *opening*: the cavity's outline on the opening plane, normal to z_s through the lowest rim point of
the cap (where the skull cuts the cavity), found robustly (:func:`~robosculpt.task.mesh.opening.find_opening`).
Local coordinates ``l = R_s^T (p - o_b)`` have l_z <= 0 inside the cavity below the opening; the bone is what
lies below the skull (the cap's plane extended) outside the cavity.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ... import schema
from ..._validate import finite_number, finite_vector
from ...errors import InvalidInput
from ...model.rotations import minimal_rotation
from ..cone.cavity import Cone
from ..cone.clearance import PARALLEL_TOL, axis_crossing
from .opening import (
    MIN_OPENING_SHARE,
    as_trimesh,
    find_cap,
    find_opening,
    largest_section,
    opening_offset,
    plane_section,
    polygons,
)

__all__ = [
    "MeshCavity",
    "CriticalStructure",
    "rim_clearance",
    "meshes_from_arrays",
    "polygons",
    "MIN_OPENING_SHARE",
]


@dataclass(frozen=True, eq=False)
class CriticalStructure:
    """A structure the burr and shaft keep ``margin`` (m) away from: a closed mesh in the world (m)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    margin: float

    def trimesh(self) -> Any:
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


@dataclass(frozen=True, eq=False)
class MeshCavity:
    """A closed cavity mesh in the world with its access frame (module docstring).

    Attributes:
        vertices: (V, 3) m, world; faces: (F, 3) vertex indices, outward normals.
        rotation: R_s, the access frame (z_s = access, out of the cavity).
        opening_centre: o_b (m), the centroid of the opening, on the opening plane.
        clearance_margin: c_cl (m) of the clearance sphere (4.21).
        critical: the structures to keep away from.
        source: the file the mesh came from, for messages.
        skull: the skull's plane z = a x + b y + c in the access frame (origin o_b).
        outline: the opening (shapely, local x, y, m; :func:`~robosculpt.task.mesh.opening.find_opening`).
        band: the mesh's resolution at the rim (m): sections within it below the opening plane are the opening.
        segments: the image segments the meshes were made of (role, segment name, file, file SHA-256), if any.
        image_frame: [R | o] (3, 4): the file's (image's) frame at the robot, p = R p_file + o (m).
        registration: what ``[registration]`` did (:class:`~robosculpt.task.mesh.registered.Registered`), if given:
            the critical margins are then the inflated ones.
        smoothed: the mesh is a blurred label map's surface (its cap rounds below the skull's plane towards the rim):
            the rim's rule (:mod:`robosculpt.task.mesh.rim`) applies, over :func:`~robosculpt.task.mesh.rim.rim_band`.
    """

    vertices: np.ndarray
    faces: np.ndarray
    rotation: np.ndarray
    opening_centre: np.ndarray
    clearance_margin: float = 0.005
    critical: tuple[CriticalStructure, ...] = field(default_factory=tuple)
    source: str = "cavity"
    skull: np.ndarray = field(default_factory=lambda: np.zeros(3))
    outline: Any = None
    band: float = 0.0
    segments: tuple[tuple[str, str, str, str], ...] = ()
    image_frame: np.ndarray | None = None
    registration: Any = None
    smoothed: bool = False

    # --------------------------------------------------------------- placement
    @classmethod
    def place(
        cls,
        mesh: Any,
        *,
        origin: ArrayLike,
        rotation: np.ndarray,
        access: ArrayLike | None,
        clearance_margin: float = 0.005,
        critical: tuple[tuple[str, Any, float], ...] = (),
        source: str = "cavity",
        x_axis: ArrayLike | None = None,
        registration: Any = None,
    ) -> MeshCavity:
        """Place a file-frame mesh (m) at ``origin + rotation p`` and find its opening along ``access``.

        Args:
            mesh: a closed trimesh in the file's frame (m).
            origin: where the file's origin sits in the base frame (m).
            rotation: the file frame's orientation in the base frame.
            access: out of the cavity, in the file's frame (any length > 0); None: its opening's normal
                (:func:`~robosculpt.task.mesh.access.opening_normal`).
            clearance_margin: c_cl (m).
            critical: (name, file-frame mesh, margin) of each critical structure.
            source: for messages.
            x_axis: x_s in the base frame, projected onto the plane normal to the access (the tool's roll about its
                axis follows it, (4.8)); default the file frame's x turned onto the access by the least rotation.
            registration: what ``[registration]`` did, when it gave ``origin`` and ``rotation``.

        Raises:
            InvalidInput: a zero access vector, or no opening along it; an x_axis along the access.
        """
        origin = finite_vector(origin, "cavity.origin", 3)
        if access is None:
            from .access import opening_normal

            access = opening_normal(mesh, source)
        a = finite_vector(access, "cavity.access", 3)
        if np.linalg.norm(a) < 1e-12:
            raise InvalidInput("the access direction is zero", field="cavity.access", value=a.tolist(), expected="a direction")
        R_s = rotation @ minimal_rotation(a)
        if x_axis is not None:
            R_s = _turned_to(R_s, finite_vector(x_axis, "cavity.x_axis", 3))
        world = np.asarray(mesh.vertices) @ rotation.T + origin
        faces = np.asarray(mesh.faces, dtype=np.int64)
        local = (world - origin) @ R_s
        local_mesh = as_trimesh(local, faces)
        cap = find_cap(local_mesh)
        if cap is None:
            raise InvalidInput(
                "the cavity has no opening along the access direction (no flat face of it looks out within 25 degrees of it)",
                field="cavity.access",
                value=a.tolist(),
                expected="the direction out of the cavity through its opening, in the file's frame",
            )
        plane, rim = cap.plane, cap.rim
        opening, biggest = find_opening(local_mesh, cap), largest_section(local_mesh, rim)
        if opening.is_empty or opening.area < MIN_OPENING_SHARE * biggest:
            area = opening.area
            raise InvalidInput(
                f"the cavity has no opening along the access direction (its section at the rim's lowest point holds "
                f"{area * 1e6:.3g} mm^2, under {MIN_OPENING_SHARE:.0%} of its largest section, {biggest * 1e6:.3g} mm^2)",
                field="cavity.access",
                value=a.tolist(),
                expected="the direction out of the cavity, in the file's frame",
            )
        c = opening.centroid
        o_b = origin + R_s @ np.array([c.x, c.y, rim])
        crit = tuple(
            CriticalStructure(name, np.asarray(m.vertices) @ rotation.T + origin, np.asarray(m.faces, dtype=np.int64), margin)
            for name, m, margin in critical
        )
        c_cl = finite_number(clearance_margin, "cavity.clearance_margin", nonneg=True)
        # the skull's plane z = a x + b y + c in the access frame (origin o_b): the cap's plane extended
        skull = np.array([plane[0], plane[1], plane[0] * c.x + plane[1] * c.y + plane[2] - rim])
        from shapely import affinity

        outline = affinity.translate(opening, -c.x, -c.y)  # in the access frame, whose origin is the opening's centroid
        frame = np.column_stack([rotation, origin])
        band = cap.band
        return cls(world, faces, R_s, o_b, c_cl, crit, source, skull, outline, band, image_frame=frame, registration=registration)

    def moved(self, move: Callable[[np.ndarray], np.ndarray], turn: np.ndarray, clearance_margin: float) -> MeshCavity:
        """The cavity and its critical structures moved by the rigid map ``move`` (points) of rotation ``turn``."""
        from dataclasses import replace

        crit = tuple(replace(c, vertices=move(c.vertices)) for c in self.critical)
        c_cl = finite_number(clearance_margin, "cavity.clearance_margin", nonneg=True)
        vertices, centre = move(self.vertices), move(self.opening_centre)
        return MeshCavity(
            vertices,
            self.faces,
            turn @ self.rotation,
            centre,
            c_cl,
            crit,
            self.source,
            self.skull,
            self.outline,
            self.band,
            self.segments,
            None if self.image_frame is None else np.column_stack([turn @ self.image_frame[:, :3], move(self.image_frame[:, 3])]),
            None if self.registration is None else self.registration.moved(move, turn),
            self.smoothed,
        )

    # --------------------------------------------------------------- frames
    @property
    def z_axis(self) -> np.ndarray:
        return self.rotation[:, 2]

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in the access frame: R_s^T (p - o_b)."""
        return (np.asarray(points) - self.opening_centre) @ self.rotation

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_local`."""
        return self.opening_centre + np.asarray(local) @ self.rotation.T

    @functools.cached_property
    def local_vertices(self) -> np.ndarray:
        return self.to_local(self.vertices)

    @functools.cached_property
    def local_mesh(self) -> Any:
        """The cavity as a trimesh in the access frame (m), built once for every section and field."""
        return as_trimesh(self.local_vertices, self.faces)

    @property
    def depth(self) -> float:
        """Depth (m) of the cavity's lowest point below the opening plane."""
        return float(-self.local_vertices[:, 2].min())

    @property
    def top_height(self) -> float:
        """Height (m) of the cavity's highest point above the opening plane: 0 for a flat cap square to the access."""
        return max(float(self.local_vertices[:, 2].max()), 0.0)

    def skull_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height (m, access frame) of the skull's surface over (x, y): the cap's plane extended (0 for a flat cap)."""
        a, b, c = self.skull
        return np.asarray(a * np.asarray(x) + b * np.asarray(y) + c)

    def trimesh(self) -> Any:
        """The cavity as a trimesh in the world (m)."""
        return as_trimesh(self.vertices, self.faces)

    # --------------------------------------------------------------- sections
    def section(self, height: float) -> Any:
        """The cavity's section at local height ``height`` (m, <= 0): a shapely (Multi)Polygon in local x, y.

        Within :attr:`band` below the opening plane (the mesh's resolution at the rim) it is the opening: the
        sections there are the crease's, not the wall's.
        """
        if -self.band < height < 0.0:
            return self.opening
        return plane_section(self.local_mesh, float(height))

    @functools.cached_property
    def opening(self) -> Any:
        """The opening (shapely, local x, y): its outline on the opening plane, found when the cavity was placed."""
        if self.outline is not None:
            return self.outline
        return plane_section(self.local_mesh, -self.top_offset)

    @property
    def top_offset(self) -> float:
        """How far below the opening plane a section is the opening's (m): a hair (:func:`opening_offset`)."""
        return opening_offset(self.depth)

    @property
    def opening_radius(self) -> float:
        """r_b: the farthest rim point from o_b (m)."""
        return float(np.linalg.norm(self.rim_points_local()[:, :2], axis=1).max())

    def rim_points_local(self) -> np.ndarray:
        """The opening's outline (closed rings) as local points on the opening plane, (K, 3)."""
        rings = [np.asarray(g.exterior.coords) for g in polygons(self.opening)]
        pts = np.vstack(rings)
        return np.column_stack([pts, np.zeros(len(pts))])

    def volume(self) -> float:
        """The cavity's volume (m^3)."""
        return float(self.local_mesh.volume)

    def meshes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """(name, vertices, faces) of the cavity and each critical structure, in the world (m)."""
        return [("cavity", self.vertices, self.faces)] + [(c.name, c.vertices, c.faces) for c in self.critical]

    # --------------------------------------------------------------- result files
    def fitted_cone(self, section_depth: float) -> Cone:
        """The cone of a section path on this cavity: o_s = o_b - hbar_s z_s, r_s and r_b the equivalent radii
        sqrt(A / pi) of the section at depth hbar_s and of the opening."""
        section = self.section(-section_depth)
        if section.is_empty:
            raise InvalidInput(
                "the cavity has no section at this depth",
                field="cavity.section_depth",
                value=section_depth,
                expected=f"< the cavity's depth, {self.depth:.4g} m",
            )
        return self._cone(section_depth, float(np.sqrt(section.area / np.pi)), float(np.sqrt(self.opening.area / np.pi)))

    def frame_cone(self, section_depth: float, section_radius: float) -> Cone:
        """The cone sharing the access frame: o_s = o_b - hbar_s z_s, r_b, c_cl (for the patient and the sphere of (4.21))."""
        r_b = self.opening_radius
        return self._cone(section_depth, min(section_radius, 0.999 * r_b), r_b)

    def _cone(self, section_depth: float, section_radius: float, opening_radius: float) -> Cone:
        """The cone in the access frame with o_s = o_b - hbar_s z_s, reaching the cavity's bottom."""
        return Cone(
            origin=self.opening_centre - section_depth * self.z_axis,
            rotation=self.rotation,
            section_radius=section_radius,
            opening_radius=opening_radius,
            section_depth=section_depth,
            clearance_margin=self.clearance_margin,
            height=max(self.depth, section_depth),
        )

    def rim_clearance(self, p_world: np.ndarray, z_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d_cl, k_cl) of (4.15) generalised (:func:`rim_clearance`)."""
        return rim_clearance(self, p_world, z_d)

    def arrays(self) -> dict[str, np.ndarray]:
        """The meshes of a task file: the cavity, the critical structures (concatenated), their margins."""
        out = {
            schema.CAVITY_VERTICES: self.vertices,
            schema.CAVITY_FACES: self.faces,
            schema.CAVITY_FRAME: np.column_stack([self.rotation, self.opening_centre]),
        }
        if self.critical:
            offsets = np.cumsum([0] + [len(c.vertices) for c in self.critical])
            out[schema.CRITICAL_VERTICES] = np.vstack([c.vertices for c in self.critical])
            out[schema.CRITICAL_FACES] = np.vstack([c.faces + o for c, o in zip(self.critical, offsets, strict=False)])
            out[schema.CRITICAL_FACE_OWNER] = np.concatenate([np.full(len(c.faces), i) for i, c in enumerate(self.critical)])
            out[schema.CRITICAL_MARGINS] = np.array([c.margin for c in self.critical])
            out[schema.CRITICAL_NAMES] = np.array([c.name for c in self.critical])
        if self.image_frame is not None:
            out[schema.IMAGE_FRAME] = np.asarray(self.image_frame, dtype=float)
        if self.registration is not None:
            out.update(self.registration.arrays())
        if self.segments:
            for i, key in enumerate((schema.SEGMENT_ROLES, schema.SEGMENT_NAMES, schema.SEGMENT_FILES, schema.SEGMENT_SHA256)):
                out[key] = np.array([s[i] for s in self.segments])
        return out


def rim_clearance(cavity: MeshCavity, p_world: np.ndarray, z_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d_cl, k_cl) of (4.15) generalised: the signed distance (+ inside) from where the tool axis crosses the
    opening plane to the rim, and how far along the axis that crossing is (m)."""
    import shapely

    m, n, k, zz = axis_crossing(cavity.opening_centre, cavity.rotation, p_world, z_d)
    ok = np.abs(zz) > PARALLEL_TOL
    m, n = np.where(ok, m, 0.0), np.where(ok, n, 0.0)
    dist = shapely.distance(cavity.opening.boundary, shapely.points(m, n))
    inside = shapely.contains_xy(cavity.opening, m, n)
    return np.where(ok, np.where(inside, dist, -dist), -np.inf), k


def meshes_from_arrays(data: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices, faces) of the cavity and each critical structure saved by :meth:`MeshCavity.arrays`."""
    out: list[tuple[str, np.ndarray, np.ndarray]] = []
    if schema.CAVITY_VERTICES not in data:
        return out
    out.append(("cavity", np.asarray(data[schema.CAVITY_VERTICES]), np.asarray(data[schema.CAVITY_FACES])))
    if schema.CRITICAL_VERTICES in data:
        verts = np.asarray(data[schema.CRITICAL_VERTICES])
        faces = np.asarray(data[schema.CRITICAL_FACES])
        owner = np.asarray(data[schema.CRITICAL_FACE_OWNER])
        names = [str(n) for n in np.asarray(data[schema.CRITICAL_NAMES]).ravel()]
        for i, name in enumerate(names):
            f = faces[owner == i]
            used = np.unique(f)
            remap = np.full(len(verts), -1)
            remap[used] = np.arange(len(used))
            out.append((name, verts[used], remap[f]))
    return out


def _turned_to(R_s: np.ndarray, x_axis: np.ndarray) -> np.ndarray:
    """The access frame ``R_s`` turned about its z_s so that its x_s is ``x_axis`` (base frame) projected onto the
    plane normal to z_s."""
    z = R_s[:, 2]
    x = x_axis - float(x_axis @ z) * z
    if np.linalg.norm(x) < 1e-6 * max(float(np.linalg.norm(x_axis)), 1e-300):
        raise InvalidInput(
            "x_axis lies along the access direction",
            field="cavity.x_axis",
            value=x_axis.tolist(),
            expected="a direction across it",
        )
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
