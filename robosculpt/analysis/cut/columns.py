"""The column (dexel) model of a cut: the lattice, the cavity's crossings and the removed intervals of each column."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import InvalidInput
from ...task.mesh.rim import snap_to_skull
from . import _columns, _shaft
from .scene import CutScene

__all__ = ["Columns", "sweep_columns", "MAX_COLUMNS", "CAPACITY"]

#: Most columns of the lattice: with :data:`CAPACITY` intervals each (16 bytes an interval, for the removed volume and
#: the shaft's), about 0.8 GiB.
MAX_COLUMNS = 1 << 22
#: Disjoint removed intervals a column holds (beyond, the nearest two join: counted in ``Columns.overflow``).
CAPACITY = 6
#: Share of a voxel by which the lattice is offset (irrational, so that few columns pass through a mesh's edge; those
#: that do, where the mesh's coordinates share the irrational, cross one of its two triangles: ``_columns.rasterise``).
_OFFSET = math.sqrt(2.0) - 1.0
#: A crossing within this share of a voxel of the skull's plane is on it: the cavity's cap misses the plane fitted to
#: it, by rounding (1e-18 m) on a clean mesh and by its own roughness (10-20 um) on a smoothed segmentation, and the
#: sliver of "bone" between them, finer than the columns resolve, would be a shaft's contact as deep as the shaft.
#: Below the plane the crossings within the cavity's band (the planner's rule at the rim, :mod:`robosculpt.task.mesh.rim`)
#: are on it too: a smoothed cap rounds below the plane towards its rim by up to the band.
SKULL_SNAP = 0.5


@dataclass(frozen=True, eq=False)
class Columns:
    """Columns along z_s at ``(x0 + i h, y0 + j h)``, column ``i ny + j`` (access frame, m).

    Attributes:
        start, z: the cavity mesh's crossings of column c, ``z[start[c]:start[c + 1]]`` (sorted; inside between
            crossings 2k and 2k + 1).
        store, count: the removed intervals of column c, ``store[:count[c], c]`` (sorted, disjoint, below the skull).
        keys: the samples kept as the path's keypoints.
        added: (len(keys),) length-sum (m) each keypoint's chord newly removed (entry 0: the first ball).
        overflow: how often a full column joined two intervals.
    """

    x0: float
    y0: float
    h: float
    nx: int
    ny: int
    start: np.ndarray
    z: np.ndarray
    store: np.ndarray
    count: np.ndarray
    keys: np.ndarray
    added: np.ndarray
    overflow: np.ndarray

    @property
    def lattice(self) -> dict[str, Any]:
        """The lattice's keyword arguments of the kernels."""
        return dict(x0=self.x0, y0=self.y0, h=self.h, nx=self.nx, ny=self.ny)

    def column(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(column index, within the lattice) of the nearest column of each local point (n, 3)."""
        i = np.rint((points[:, 0] - self.x0) / self.h).astype(np.int64)
        j = np.rint((points[:, 1] - self.y0) / self.h).astype(np.int64)
        ok = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        return np.clip(i, 0, self.nx - 1) * self.ny + np.clip(j, 0, self.ny - 1), ok

    def in_cavity(self, points: np.ndarray) -> np.ndarray:
        """Whether each local point lies in the cavity on its nearest column."""
        col, ok = self.column(points)
        below = np.zeros(len(points), dtype=np.int64)  # crossings below each point
        for e in range(int(np.max(np.diff(self.start))) if len(self.start) > 1 else 0):
            has = self.start[col] + e < self.start[col + 1]
            below[has] += self.z[self.start[col[has]] + e] < points[has, 2]
        return np.asarray(ok & (below % 2 == 1))

    def removed(self, points: np.ndarray) -> np.ndarray:
        """Whether each local point lies in a removed interval of its nearest column."""
        col, ok = self.column(points)
        out = np.zeros(len(points), dtype=bool)
        for q in range(self.store.shape[0]):
            has = q < self.count[col]
            lo, hi = self.store[q, col, 0], self.store[q, col, 1]
            out |= has & (lo <= points[:, 2]) & (points[:, 2] <= hi)
        return out & ok


def sweep_columns(scene: CutScene, local_centres: np.ndarray, active: np.ndarray, h: float) -> Columns:
    """The lattice over the cavity's footprint and the active burr centres (grown by the larger of the burr's and the
    shaft's radius and two voxels), the cavity's crossings, and the ball swept along the keypoints' chords.

    Raises:
        InvalidInput: the lattice would hold more than :data:`MAX_COLUMNS` columns (field ``voxel``).
    """
    r = scene.burr_radius
    lv = scene.local_vertices
    xy = np.vstack([lv[:, :2], local_centres[active, :2]]) if active.any() else lv[:, :2]
    base_lo, base_hi = xy.min(axis=0), xy.max(axis=0)
    reach = max(r, scene.shaft_radius)

    def shape(pitch: float) -> tuple[int, int]:
        span = base_hi - base_lo + 2 * (reach + 2 * pitch)
        nx, ny = (int(v) for v in np.ceil(span / pitch).astype(np.int64) + 1)
        return nx, ny

    nx, ny = shape(h)
    if nx * ny > MAX_COLUMNS:
        smallest = math.sqrt(float(np.prod(base_hi - base_lo + 2 * reach)) / MAX_COLUMNS)
        while math.prod(shape(smallest)) > MAX_COLUMNS:
            smallest *= 1.01
        shown = float(f"{smallest * 1.005:.3g}")
        shown = shown if math.prod(shape(shown)) <= MAX_COLUMNS else float(f"{smallest * 1.02:.3g}")
        span = base_hi - base_lo + 2 * (reach + 2 * h)
        raise InvalidInput(
            f"the voxel is too small: {nx} x {ny} columns over the {1e3 * span[0]:.3g} x {1e3 * span[1]:.3g} mm "
            f"footprint of the cut, over the {MAX_COLUMNS} the simulation holds",
            field="voxel",
            value=h,
            expected=f">= {shown:.3g} m",
        )
    lo = base_lo - (reach + 2 * h)
    x0, y0 = float(lo[0] + _OFFSET * h), float(lo[1] + _OFFSET * h)
    lattice: dict[str, Any] = dict(x0=x0, y0=y0, h=h, nx=nx, ny=ny)
    start, z = _columns.rasterise(vertices=np.ascontiguousarray(lv), faces=np.ascontiguousarray(scene.faces), **lattice)
    _snap_to_skull(z, start, scene, lattice, SKULL_SNAP * h)
    store = np.empty((CAPACITY, nx * ny, 2))
    count = np.zeros(nx * ny, dtype=np.int64)
    overflow = np.zeros(1, dtype=np.int64)
    keys = _shaft.keypoints(points=np.ascontiguousarray(local_centres), tol=h / 10)
    added = _columns.sweep_burr(
        keys=np.ascontiguousarray(local_centres[keys]),
        r=r,
        skull=np.ascontiguousarray(scene.skull, dtype=float),
        store=store,
        count=count,
        overflow=overflow,
        **lattice,
    )
    return Columns(x0, y0, h, nx, ny, start, z, store, count, keys, added, overflow)


def _snap_to_skull(z: np.ndarray, start: np.ndarray, scene: CutScene, lattice: dict[str, Any], tol: float) -> None:
    """Put the crossings within ``tol`` (m) of the skull's plane, or within the scene's band below it, on it (in place:
    :func:`robosculpt.task.mesh.rim.snap_to_skull`)."""
    column = np.repeat(np.arange(len(start) - 1), np.diff(start))
    i, j = np.divmod(column, lattice["ny"])
    skull = scene.skull_height(lattice["x0"] + i * lattice["h"], lattice["y0"] + j * lattice["h"])
    snap_to_skull(z, skull, max(tol, scene.band), tol)
