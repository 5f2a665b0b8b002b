"""What a case of scripts/make_sample_patient.py varies (:class:`Anatomy`); :data:`SHIPPED` is the shipped case.

scripts/make_cohort.py draws anatomies within the literature's ranges and writes each with
make_sample_patient's own generator (``write_case``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Anatomy", "SHIPPED"]


@dataclass(frozen=True)
class Anatomy:
    """What a case varies (image frame LPS, mm; angles in degrees); the defaults are the shipped case (``SHIPPED``).

    scripts/make_cohort.py draws these within the anatomy literature's ranges (its docstring). A default value
    leaves its step of the shipped generator untouched, so that ``SHIPPED`` writes the shipped files bit for bit.

    Attributes:
        skin: the skin's semi-axes (x: left-right, y: anterior-posterior, z: inferior-superior), mm.
        scalp, bone: the soft tissue's and the skull's thickness (mm): the skull's outer and inner tables are
            the skin's ellipsoid shrunk by ``scalp`` and by ``scalp + bone``.
        twist: the cavity turned about the cortex's normal away from "y = anterior" (deg).
        tilt: the cavity's frame turned about its own x, then its y (deg), away from the cortex's normal: the
            cavity's axis leaves the skull's normal (the robot sees the head turn about the cavity).
        scale: cavity.stl's (and the mastoid bone's, the critical structures' routes') scale across (x, y) and
            in depth (z).
        gap: the distance (mm) between the cavity's wall and the facial nerve's and chorda's surface (the
            sinus keeps ``gap + 4``... as shipped: each structure's route is laid at gap + its radius).
        nerve_shift: the facial nerve's route moved (mm, cavity frame) before it is laid on the wall.
        cell_scale: the air cells' radii scaled.
        holder_turn: the head's pose in its holder: a turn (deg) about the robot base's x, y, z (applied
            z y x), about the cavity's opening, after the map that puts the cavity where the mastoid preset's is.
        holder_shift: ... then a shift (mm) in the robot's base frame.
        seed: the air cells' and the fiducials' noise's seed (the noise uses seed + 1).
        temporal, head: the grids (shape, spacing mm, turns about z then x deg, origin LPS mm).
    """

    skin: tuple[float, float, float] = (78.0, 98.0, 88.0)
    scalp: float = 6.0
    bone: float = 6.0
    twist: float = 8.0
    tilt: tuple[float, float] = (0.0, 0.0)
    scale: tuple[float, float] = (1.0, 1.0)
    gap: float = 2.0
    nerve_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cell_scale: float = 1.0
    holder_turn: tuple[float, float, float] = (0.0, 0.0, 0.0)
    holder_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seed: int = 24
    temporal: tuple = ((150, 180, 110), (0.4, 0.4, 0.6), (5.0, -3.0), (-83.0, -10.0, -33.0))
    head: tuple = ((86, 106, 96), (2.0, 2.0, 2.0), (-2.0, 0.0), (-89.0, -92.0, -75.0))

    @property
    def skin_semi(self) -> np.ndarray:
        return np.array(self.skin, dtype=float)

    @property
    def skull_out(self) -> np.ndarray:
        return self.skin_semi - self.scalp

    @property
    def skull_in(self) -> np.ndarray:
        return self.skin_semi - self.scalp - self.bone

    @property
    def stretch(self) -> np.ndarray:
        """The cavity frame's scale (x, y, z)."""
        return np.array([self.scale[0], self.scale[0], self.scale[1]])

    def scaled(self, p: np.ndarray) -> np.ndarray:
        """Points of the shipped cavity frame (mm) stretched by ``scale`` (unchanged when it is 1)."""
        return p if self.scale == (1.0, 1.0) else p * self.stretch


SHIPPED = Anatomy()
