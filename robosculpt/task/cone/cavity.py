"""The ear cavity approximated by a cone (section 4.1.1).

Frames (CONVENTIONS.md): a point p_s in the section frame maps to the world as
``o_s + R_s p_s``; z_s points out of the cavity, towards the opening. The
opening is the plane through ``o_b = o_s + hbar_s z_s`` spanned by x_s, y_s,
with radius r_b > r_s. The cone is drawn from the opening (radius r_b) down to
depth h_c below it, its radius shrinking linearly through r_s at the section.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import schema
from ..._validate import finite_number, finite_vector
from ...errors import InvalidInput
from ...model.rotations import check_rotation

__all__ = ["Cone", "MAX_CONE_LENGTH", "MIN_CONE_LENGTH"]

#: Largest cone dimension (m): an ear cavity is millimetres; beyond this the clearance sphere's terms overflow.
MAX_CONE_LENGTH = 10.0
#: Smallest radius, depth and height (m): below a micrometre the path's and the orientation law's terms (r_s^2,
#: sx^2 + sy^2) underflow and the sampled task is NaN.
MIN_CONE_LENGTH = 1e-6


@dataclass(frozen=True)
class Cone:
    """Cone approximation of the ear volume.

    Attributes:
        origin: o_s, section-frame origin in the world (m), shape (3,).
        rotation: R_s, section-frame orientation, (3, 3).
        section_radius: r_s (m), radius of the milled section.
        opening_radius: r_b (m), radius of the cavity opening; r_b > r_s.
        section_depth: hbar_s (m), distance from the section up to the opening.
        clearance_margin: c_cl (m) of (4.21).
        height: h_c (m), depth of the drawn cone below the opening.
    """

    origin: np.ndarray
    rotation: np.ndarray
    section_radius: float = 0.020
    opening_radius: float = 0.030
    section_depth: float = 0.020
    clearance_margin: float = 0.005
    height: float = 0.060

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", finite_vector(self.origin, "cone.origin", 3))
        object.__setattr__(self, "rotation", check_rotation(self.rotation, "cone.rotation"))
        for key in ("section_radius", "opening_radius", "section_depth", "height"):
            object.__setattr__(self, key, finite_number(getattr(self, key), f"cone.{key}", positive=True))
        object.__setattr__(self, "clearance_margin", finite_number(self.clearance_margin, "cone.clearance_margin", nonneg=True))
        for key in ("section_radius", "opening_radius", "section_depth", "clearance_margin", "height"):
            if getattr(self, key) > MAX_CONE_LENGTH:
                raise InvalidInput(
                    "too large", field=f"cone.{key}", value=getattr(self, key), expected=f"at most {MAX_CONE_LENGTH:g} m"
                )
            if key != "clearance_margin" and getattr(self, key) < MIN_CONE_LENGTH:
                raise InvalidInput(
                    "too small", field=f"cone.{key}", value=getattr(self, key), expected=f"at least {MIN_CONE_LENGTH:g} m"
                )
        if self.section_radius >= self.opening_radius:
            raise InvalidInput(
                "section radius must be smaller than the opening radius",
                field="cone.section_radius",
                value=self.section_radius,
                expected=f"< opening_radius = {self.opening_radius}",
            )
        if self.height < self.section_depth:
            raise InvalidInput(
                "the drawn cone must reach the section",
                field="cone.height",
                value=self.height,
                expected=f">= section_depth = {self.section_depth}",
            )

    # --------------------------------------------------------- result files
    def arrays(self) -> dict[str, np.ndarray]:
        """``cone_origin``, ``cone_rotation`` and ``cone_dims`` = (r_s, r_b, hbar_s, c_cl, h_c) of result files."""
        dims = [self.section_radius, self.opening_radius, self.section_depth, self.clearance_margin, self.height]
        return {schema.CONE_ORIGIN: self.origin, schema.CONE_ROTATION: self.rotation, schema.CONE_DIMS: np.array(dims)}

    @classmethod
    def from_arrays(cls, data: Mapping[str, Any], source: str = "file") -> Cone:
        """The cone saved by :meth:`arrays` in a task, IK or report file."""
        missing = [k for k in schema.CONE if k not in data]
        if missing:
            raise InvalidInput("the file does not describe the cavity", field=source, value=missing)
        dims = np.asarray(data[schema.CONE_DIMS], dtype=float).ravel()
        if dims.shape != (5,):
            raise InvalidInput(
                f"{schema.CONE_DIMS} needs 5 values", field=f"{source}: {schema.CONE_DIMS}", value=dims.shape, expected="(5,)"
            )
        return cls(data[schema.CONE_ORIGIN], data[schema.CONE_ROTATION], *(float(v) for v in dims))

    # --------------------------------------------------------- derived
    @property
    def x_axis(self) -> np.ndarray:
        return self.rotation[:, 0]

    @property
    def y_axis(self) -> np.ndarray:
        return self.rotation[:, 1]

    @property
    def z_axis(self) -> np.ndarray:
        """z_s: out of the cavity, towards the opening."""
        return self.rotation[:, 2]

    @property
    def opening_centre(self) -> np.ndarray:
        """o_b = o_s + hbar_s z_s (m)."""
        return self.origin + self.section_depth * self.z_axis

    @property
    def sphere_radius(self) -> float:
        """s_cl = sqrt(r_b^2 + hbar_s^2) + c_cl (4.21), m."""
        return float(np.hypot(self.opening_radius, self.section_depth) + self.clearance_margin)

    def to_world(self, points_section: np.ndarray) -> np.ndarray:
        """Map points (..., 3) from the section frame to the world: o_s + R_s p_s."""
        return self.origin + np.asarray(points_section) @ self.rotation.T

    def to_section(self, points_world: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_world`."""
        return (np.asarray(points_world) - self.origin) @ self.rotation

    def radius_at_depth(self, depth: Any) -> np.ndarray:
        """Wall radius (m) at ``depth`` below the opening (0 at the opening), clamped at 0."""
        depth = np.asarray(depth, dtype=float)
        slope = (self.opening_radius - self.section_radius) / self.section_depth
        return np.maximum(self.opening_radius - slope * depth, 0.0)

    def mesh(self, segments: int = 48) -> tuple[np.ndarray, np.ndarray]:
        """Triangle mesh of the cone wall and the section disc, in world coordinates.

        Returns:
            vertices (V, 3) in m and faces (F, 3) as vertex indices. Rings:
            the opening (r_b), the section (r_s) and the bottom at depth h_c.
        """
        if segments < 3:
            raise InvalidInput("a mesh needs at least 3 segments", field="segments", value=segments)
        ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
        ring = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
        depths = np.array([0.0, self.section_depth, self.height])
        radii = self.radius_at_depth(depths)
        rings = [ring * r + np.array([0.0, 0.0, self.section_depth - d]) for r, d in zip(radii, depths, strict=True)]
        centre = np.array([[0.0, 0.0, 0.0]])
        verts = np.vstack(rings + [centre])
        faces = []
        for k in range(2):  # wall: opening->section, section->bottom
            a0, b0 = k * segments, (k + 1) * segments
            for i in range(segments):
                j = (i + 1) % segments
                faces.append((a0 + i, b0 + i, b0 + j))
                faces.append((a0 + i, b0 + j, a0 + j))
        c = 3 * segments
        for i in range(segments):  # section disc
            j = (i + 1) % segments
            faces.append((c, segments + i, segments + j))
        return self.to_world(verts), np.array(faces, dtype=np.int64)

    def circle(self, which: str = "opening", segments: int = 96) -> np.ndarray:
        """Closed polyline (segments+1, 3) of the opening or section circle, world coordinates."""
        ang = np.linspace(0.0, 2 * np.pi, segments + 1)
        if which == "opening":
            r, z = self.opening_radius, self.section_depth
        elif which == "section":
            r, z = self.section_radius, 0.0
        else:
            raise InvalidInput("unknown circle", field="which", value=which, expected="'opening' or 'section'")
        pts = np.stack([r * np.cos(ang), r * np.sin(ang), np.full_like(ang, z)], axis=1)
        return self.to_world(pts)
