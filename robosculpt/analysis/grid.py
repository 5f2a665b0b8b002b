"""Grids of a manipulability measure over the tool positions (figure 6.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import schema
from .._validate import finite_number
from ..errors import InvalidInput, RobosculptError

__all__ = ["Grid", "grid_measure", "MAX_CELLS"]

#: Most cells a grid may have: three arrays of 1e8 cells are 2.4 GB.
MAX_CELLS = 1e8


@dataclass(frozen=True)
class Grid:
    """3-D grid of a measure: per cell mean, minimum and count (cells without samples: NaN-free, count 0).

    ``mean`` and ``minimum`` hold 0 where ``count`` is 0; use ``count > 0`` as the mask.
    Cell (i, j, k) spans origin + resolution * [i, i+1) x [j, j+1) x [k, k+1).
    """

    mean: np.ndarray
    minimum: np.ndarray
    count: np.ndarray
    origin: np.ndarray
    resolution: float

    def cell_of(self, position: np.ndarray) -> np.ndarray:
        return np.floor((np.asarray(position) - self.origin) / self.resolution).astype(np.int64)

    def section(self, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Horizontal section at height z (m): (mean, minimum, count) of the cells containing z, (nx, ny)."""
        k = int(np.floor((z - self.origin[2]) / self.resolution))
        if not 0 <= k < self.count.shape[2]:
            raise InvalidInput(
                "height outside the grid",
                field="z",
                value=z,
                expected=f"[{self.origin[2]:.4g}, {self.origin[2] + self.resolution * self.count.shape[2]:.4g})",
            )
        return self.mean[:, :, k], self.minimum[:, :, k], self.count[:, :, k]

    def arrays(self) -> dict[str, np.ndarray]:
        """The grid's arrays in a map file (:mod:`robosculpt.schema`)."""
        return {
            schema.GRID_MEAN: self.mean,
            schema.GRID_MIN: self.minimum,
            schema.GRID_COUNT: self.count,
            schema.GRID_ORIGIN: self.origin,
            schema.GRID_RESOLUTION: np.array(self.resolution),
        }


def grid_measure(position: np.ndarray, values: np.ndarray, resolution: float) -> Grid:
    """Grid samples at ``resolution`` (m) holding the mean, minimum and count of ``values`` per cell."""
    res = finite_number(resolution, "resolution", positive=True)
    position = np.asarray(position, dtype=float)
    values = np.asarray(values, dtype=float)
    if position.shape[0] == 0:
        raise RobosculptError("no samples to grid (the filter kept none)", field="grid")
    origin = np.floor(position.min(axis=0) / res) * res
    idx = np.floor((position - origin) / res).astype(np.int64)
    shape = tuple(idx.max(axis=0) + 1)
    cells = float(np.prod(np.asarray(shape, dtype=float)))
    if cells > MAX_CELLS:
        raise InvalidInput(
            "grid too fine for the sampled volume",
            field="resolution",
            value=res,
            expected=f"at most {MAX_CELLS:.0e} cells (got {cells:.3g})",
        )
    flat = np.ravel_multi_index(idx.T, shape)
    n = int(np.prod(shape))
    count = np.bincount(flat, minlength=n)
    total = np.bincount(flat, weights=values, minlength=n)
    minimum = np.full(n, np.inf)
    np.minimum.at(minimum, flat, values)
    mean = np.divide(total, count, out=np.zeros(n), where=count > 0)
    minimum[count == 0] = 0.0
    return Grid(mean.reshape(shape), minimum.reshape(shape), count.reshape(shape), origin, res)
