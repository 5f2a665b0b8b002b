"""Where the bone is at a cavity's rim (issue 25): one rule for the planner and the cut simulation.

The bone is what lies below the skull's plane (the cap's plane extended, :attr:`MeshCavity.skull
<robosculpt.task.mesh.cavity.MeshCavity.skull>`) outside the cavity. A cavity made from a segmentation is a smoothed
surface: its cap rounds below the fitted plane towards the rim, by up to the mesh's resolution there (the *band*,
:attr:`Cap.band <robosculpt.task.mesh.opening.Cap.band>`: half a voxel for marching cubes, a hair on a clean mesh).
Taken literally, the sliver between that rounded cap and the plane is bone over the cavity's edge, 20-200 um thick;
the planner's 0.2 mm fields hardly see it, the simulation's 0.05 mm columns do, and the two disagreed by 0.7 mm on
the shaft's clearance at the shipped patient's rim (the simulation found the shaft 0.198 mm into that sliver where the
planner had it 0.56 mm clear).

The planner already takes the cavity's sections within the band below the opening plane for the opening
(:meth:`MeshCavity.section <robosculpt.task.mesh.cavity.MeshCavity.section>`). The rule both sides apply is the same
statement along the access direction: **a crossing of the cavity's surface within ``band`` below the skull's plane is
on the plane** (:func:`snap_to_skull`): over the opening the cavity reaches the skull, and the sliver is not bone.
The planner's distance fields (:func:`~robosculpt.task.mesh.distance_field.cavity_fields`) apply it to their ray
crossings, the simulation (:mod:`robosculpt.analysis.cut.columns`) to its columns' crossings, with the band the run
records (``cavity_band``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["snap_to_skull", "rim_band"]


def snap_to_skull(z: np.ndarray, skull: np.ndarray, below: float, above: float = 0.0) -> np.ndarray:
    """The crossings' heights ``z`` (m, along the access) with those from ``below`` under the skull's height ``skull``
    (m, the plane over each crossing) to ``above`` over it put on the plane (module docstring); in place.

    Args:
        z: (n,) heights of the cavity surface's crossings, access frame.
        skull: (n,) the skull plane's height over each crossing.
        below: the band (m, >= 0): crossings this far below the plane are on it.
        above: crossings this far above the plane are on it (m, >= 0).

    Returns:
        ``z`` (the same array).
    """
    near = (z >= skull - below) & (z <= skull + above)
    z[near] = skull[near]
    return z


def rim_band(cavity: Any) -> float:
    """How far (m) below the skull's plane a :class:`~robosculpt.task.mesh.cavity.MeshCavity`'s crossings are on it:
    its band when it is a smoothed surface (``smoothed``: a blurred label map's), 0 on any other (a clean mesh's or a
    staircase's rim is where its faces are, and an overhang's lip thinner than the band is bone)."""
    return float(cavity.band) if cavity.smoothed else 0.0
