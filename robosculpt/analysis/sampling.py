"""What a workspace map samples and keeps: the sampling box q_mid +- dq ((6.3), (6.4)) and the filter ((6.5), (6.6)).

Below both :mod:`~robosculpt.analysis.workspace` (the map) and :mod:`~robosculpt.analysis.map_chunk` (one work
item), which share these types.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import finite_number, finite_vector
from ..errors import InvalidInput
from ..model.robot import Q_MID
from ..model.rotations import check_rotation, rot_x, rot_y, rot_z

__all__ = ["SamplingBox", "PRESETS", "Filter", "THESIS_FILTER"]


@dataclass(frozen=True)
class SamplingBox:
    """Uniform sampling range q_mid +- dq (rad, m)."""

    q_mid: np.ndarray
    dq: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_mid", finite_vector(self.q_mid, "q_mid"))
        dq = finite_vector(self.dq, "dq", len(self.q_mid))
        if np.any(dq < 0):
            raise InvalidInput("ranges must not be negative", field="dq", value=dq.tolist(), expected=">= 0")
        object.__setattr__(self, "dq", dq)


PI = np.pi
PRESETS = {
    "narrow": SamplingBox(Q_MID, np.array([PI / 5, PI / 4, PI / 10, PI / 10, PI / 4, PI / 10, 0.040])),  # (6.3)
    "wide": SamplingBox(
        Q_MID, np.array([3 * PI / 10, 4 * PI / 10, 3 * PI / 10, 3 * PI / 10, 4 * PI / 10, 3 * PI / 10, 0.040])
    ),  # (6.4)
}


@dataclass(frozen=True)
class Filter:
    """Keep samples whose tool position is in a box and/or whose orientation is near a reference.

    Attributes:
        box_min, box_max: position bounds (m), strict as in (6.6); None for no box.
        reference: R_ref (3x3); None for no orientation filter.
        max_angle: largest angle (rad) of R_ref^T R, as in (6.5) with 0.5 rad.
    """

    box_min: np.ndarray | None = None
    box_max: np.ndarray | None = None
    reference: np.ndarray | None = None
    max_angle: float | None = None

    def __post_init__(self) -> None:
        if (self.box_min is None) != (self.box_max is None):
            raise InvalidInput("a box needs both corners", field="box")
        if self.box_min is not None:
            lo = finite_vector(self.box_min, "box_min", 3)
            hi = finite_vector(self.box_max, "box_max", 3)
            if np.any(lo >= hi):
                k = int(np.flatnonzero(lo >= hi)[0])
                raise InvalidInput(
                    "box minimum must be below its maximum",
                    field=f"box[{'xyz'[k]}]",
                    value=(float(lo[k]), float(hi[k])),
                    expected="min < max",
                )
            object.__setattr__(self, "box_min", lo)
            object.__setattr__(self, "box_max", hi)
        if (self.reference is None) != (self.max_angle is None):
            raise InvalidInput("an orientation filter needs both a reference and a maximum angle", field="reference")
        if self.reference is not None:
            object.__setattr__(self, "reference", check_rotation(self.reference, "reference"))
            a = finite_number(self.max_angle, "max_angle", positive=True)
            object.__setattr__(self, "max_angle", a)

    @property
    def active(self) -> bool:
        return self.box_min is not None or self.reference is not None

    def mask(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Boolean mask of the samples kept, position (N,3) m, rotation (N,3,3)."""
        keep = np.ones(position.shape[0], dtype=bool)
        if self.box_min is not None:
            keep &= np.all((position > self.box_min) & (position < self.box_max), axis=1)
        if self.reference is not None:
            tr = np.einsum("ij,nij->n", self.reference, rotation)
            angle = np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))
            keep &= angle < self.max_angle
        return keep


#: (6.5)-(6.6): R_ref = Ry(1.745) Rz(pi/2) Rx(pi), 0.5 rad; box -0.125<x<0.075, -0.03<y<0.03, 0.075<z<0.275.
THESIS_FILTER = Filter(
    np.array([-0.125, -0.03, 0.075]), np.array([0.075, 0.03, 0.275]), rot_y(1.745) @ rot_z(PI / 2) @ rot_x(PI), 0.5
)
