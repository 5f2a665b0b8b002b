"""Signed distances to the bone and to the critical structures on a voxel grid (issue 14).

The orientation search asks millions of "how far is this point from the bone?" questions; an
exact mesh query is some 10 us each, a trilinear look-up in a precomputed field well under 0.1 us.
Each field is the exact Euclidean distance transform (:mod:`robosculpt.task.mesh._edt`, a numba kernel: scipy's
values bit for bit at a quarter of its time, issue 23) of an occupancy grid in the cavity's access frame: positive
outside the set, negative inside, in metres, exact to about half a voxel (``pitch * sqrt(3) / 2`` at worst; the
tests compare it with trimesh's exact signed distance).

The bone is what lies below the skull outside the cavity, the cavity's crossings within its band below the skull
taken on it (:mod:`robosculpt.task.mesh.rim`, the rule the cut simulation shares), the skull taken as the plane through the
cavity's highest point (the opening plane for a flat cap square to the access; above it for a
tilted one, which errs on the safe side). Above that plane its distance is closed-form: the height
over the skull outside the opening, ``hypot(height, d_rim)`` over it, with d_rim the in-plane
distance to the rim from a 2-D field of the opening.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import InvalidInput
from .cavity import MeshCavity
from .rim import rim_band, snap_to_skull

__all__ = ["Grid", "CavityFields", "cavity_fields", "field_grid", "occupancy", "MAX_FIELD_VOXELS"]

#: Most voxels of a cavity's distance fields: 2**24, about 1.3 GiB at the peak of their computation with one critical
#: structure (measured: 73 bytes a voxel for the shipped mastoid, 1.08 million voxels at 0.2 mm). A cavity of about
#: 50 x 50 x 40 mm fits at the 0.2 mm pitch of mesh tasks.
MAX_FIELD_VOXELS = 1 << 24
#: Peak bytes a voxel while the fields are computed, and more for each critical structure (for the message's GiB).
BYTES_PER_VOXEL, BYTES_PER_CRITICAL_VOXEL = 64, 16

#: Distance (m) of the fields of a set with no voxel in the grid (the bone: never, in practice).
FAR = 1.0
#: How far (m) beyond the cavity's grid a critical structure's field reaches: the structure's part within
#: it is voxelised on the same lattice grown by whole voxels, so its distances are true up to this reach.
#: A structure with no part within it is "beyond reach": its clearance is +inf, never a made-up distance.
CRITICAL_REACH = 5e-3
#: Voxel centres within this share of the pitch of the skull's plane lie on it: air over the opening, bone outside it.
ON_PLANE = 1e-3
#: A surface crossing this close (m) to a voxel centre counts as level with it (:func:`occupancy`).
ON_SURFACE = 1e-9


@dataclass(frozen=True)
class Grid:
    """Voxel centres ``origin + pitch * (i, j, k)`` of shape ``shape`` in the access frame (m)."""

    origin: np.ndarray
    pitch: float
    shape: tuple[int, int, int]

    def axis(self, i: int) -> np.ndarray:
        return self.origin[i] + self.pitch * np.arange(self.shape[i])

    def index(self, local: np.ndarray) -> np.ndarray:
        """Fractional voxel indices (3, N) of local points (N, 3)."""
        return ((np.asarray(local) - self.origin) / self.pitch).T


def occupancy(mesh: Any, grid: Grid, rim: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """Voxels whose centre lies inside the closed mesh (given in the grid's frame), by ray parity along z.

    With ``rim`` = (the skull's plane (a, b, c), the band (m)), the crossings within the band below the plane are on
    it (:func:`~robosculpt.task.mesh.rim.snap_to_skull`: the rim's rule, shared with the cut simulation).

    One ray a column (nudged off the voxel centres so that it misses edges and vertices); a voxel
    is inside when an odd number of crossings lie below its centre. A crossing within :data:`ON_SURFACE`
    of the centre is not below it: a centre on a flat cap (a label map's cap on the grid's lattice) is
    inside, whatever the rounding of its height (1e-18 m either way made the opening's layer bone).
    """
    xs, ys, zs = grid.axis(0), grid.axis(1), grid.axis(2)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    nudge = grid.pitch * np.array([1.234567e-3, 2.345678e-3])
    starts = np.column_stack([X.ravel() + nudge[0], Y.ravel() + nudge[1], np.full(X.size, zs[0] - 10 * grid.pitch)])
    dirs = np.tile([0.0, 0.0, 1.0], (X.size, 1))
    locs, ray_idx, _ = mesh.ray.intersects_location(starts, dirs, multiple_hits=True)
    if len(ray_idx) == 0:
        return np.zeros(grid.shape, dtype=bool)
    if rim is not None:
        (a, b, c), band = rim
        locs = np.array(locs, dtype=float)
        x, y = X.ravel()[ray_idx], Y.ravel()[ray_idx]  # the column's centre: the plane over the voxels it decides
        snap_to_skull(locs[:, 2], a * x + b * y + c, band)
    # a crossing at height h lies below the voxel centres zs[k] > h + ON_SURFACE (one level with a centre is not below
    # it): count it from k = searchsorted(zs, h + ON_SURFACE, "right") up
    first = np.searchsorted(zs, locs[:, 2] + ON_SURFACE, side="right")
    counts = np.zeros((X.size, grid.shape[2] + 1), dtype=np.int32)
    np.add.at(counts, (ray_idx, first), 1)
    below = np.cumsum(counts[:, :-1], axis=1)  # crossings below each voxel centre
    return ((below % 2) == 1).reshape(grid.shape)


def signed_distance(mask: np.ndarray, pitch: float, empty: float = FAR) -> np.ndarray:
    """Signed distance (m) to the set ``mask`` of voxels: + outside, - inside, half a voxel at its border;
    ``empty`` everywhere when the set has no voxel.

    Exact (the distance between voxel centres, less half a voxel) everywhere in the grid, by the separable
    transform of :func:`robosculpt.task.mesh._edt.signed_field`: the values of scipy's ``distance_transform_edt``
    bit for bit at a fifth of its time (no feature transform), so no band is needed to make it cheap.
    """
    from ._edt import signed_field

    if not mask.any():
        return np.full(mask.shape, empty)
    if mask.all():
        return np.full(mask.shape, -FAR)
    if mask.ndim == 3:
        return np.asarray(signed_field(np.ascontiguousarray(mask, dtype=bool), float(pitch)))
    return np.asarray(signed_field(np.ascontiguousarray(mask, dtype=bool)[:, :, None], float(pitch)))[:, :, 0]


@dataclass(frozen=True, eq=False)
class CavityFields:
    """The distance fields of one cavity: bone (3-D), opening (2-D, + inside), critical structures (3-D, each
    on the cavity's lattice grown to hold the structure within :data:`CRITICAL_REACH`: (field, margin, grid))."""

    grid: Grid
    bone: np.ndarray
    opening: np.ndarray
    critical: tuple[tuple[np.ndarray, float, Grid], ...]
    inside: np.ndarray
    ceiling: float = 0.0

    def _sample(self, values: np.ndarray, idx: np.ndarray) -> np.ndarray:
        from scipy.ndimage import map_coordinates

        return np.asarray(map_coordinates(values, idx, order=1, mode="nearest"))

    def bone_distance(self, local: np.ndarray) -> np.ndarray:
        """Signed distance (m) of local points (N, 3) to the bone: + in the cavity or the air above it."""
        local = np.asarray(local, dtype=float)
        out = self._sample(self.bone, self.grid.index(local))
        above = local[:, 2] > self.ceiling
        if above.any():
            z = local[above, 2] - self.ceiling
            d_rim = self._sample(self.opening, self.grid.index(local[above])[:2])
            out[above] = np.where(d_rim > 0.0, np.hypot(z, d_rim), z)
        return out

    def critical_clearance(self, local: np.ndarray) -> np.ndarray:
        """min over the critical structures of (signed distance - margin), m, at local points (N, 3); +inf where
        there is none, or none within :data:`CRITICAL_REACH` of the cavity's grid."""
        local = np.asarray(local, dtype=float)
        out = np.full(len(local), np.inf)
        for values, margin, grid in self.critical:
            top = grid.origin[2] + grid.pitch * (grid.shape[2] - 1)
            above = np.maximum(local[:, 2] - top, 0.0)  # beyond the grid's top
            out = np.minimum(out, self._sample(values, grid.index(local)) + above - margin)
        return out

    @property
    def pitch(self) -> float:
        return self.grid.pitch


def field_grid(cavity: MeshCavity, *, pitch: float, margin: float) -> tuple[Grid, float]:
    """The fields' grid and the skull's highest point on it (m), refused before any field is allocated if too large.

    Raises:
        InvalidInput: the grid would hold more than :data:`MAX_FIELD_VOXELS` voxels.
    """
    lo = cavity.local_vertices.min(axis=0) - margin
    hi = cavity.local_vertices.max(axis=0) + margin
    corners = np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
    ceiling = max(float(cavity.skull_height(corners[:, 0], corners[:, 1]).max()), 0.0)  # the skull's highest point on the grid
    hi[2] = ceiling + 2.0 * pitch
    shape = tuple(int(n) for n in np.ceil((hi - lo) / pitch).astype(int) + 1)
    voxels = math.prod(shape)
    per_voxel = BYTES_PER_VOXEL + BYTES_PER_CRITICAL_VOXEL * len(cavity.critical)
    if voxels > MAX_FIELD_VOXELS:
        extent = "x".join(f"{(h - lo_) * 1e3:.0f}" for lo_, h in zip(lo, hi, strict=True))
        raise InvalidInput(
            f"the cavity is too large for its distance fields ({extent} mm at {pitch * 1e3:g} mm: {voxels} voxels, "
            f"about {voxels * per_voxel / 2**30:.1f} GiB)",
            field="cavity.file",
            value=cavity.source,
            expected=f"at most {MAX_FIELD_VOXELS} voxels (about {MAX_FIELD_VOXELS * per_voxel / 2**30:.1f} GiB)",
        )
    return Grid(lo, pitch, (shape[0], shape[1], shape[2])), ceiling


def cavity_fields(cavity: MeshCavity, *, pitch: float, margin: float) -> CavityFields:
    """Fields over the cavity's local bounding box grown by ``margin`` (m) sideways and below, to just above the opening."""
    import trimesh

    grid, ceiling = field_grid(cavity, pitch=pitch, margin=margin)
    inside = occupancy(cavity.local_mesh, grid, (np.asarray(cavity.skull, dtype=float), rim_band(cavity)))
    X, Y = np.meshgrid(grid.axis(0), grid.axis(1), indexing="ij")
    skull = cavity.skull_height(X, Y)
    # a voxel centre on the skull's plane (within ON_PLANE of it) over the opening is air: on a cap square to the access,
    # ray parity puts the layer lying on the cap outside the cavity, and taking it for bone closed the opening with a lid
    lid = ON_PLANE * pitch
    z = grid.axis(2)[None, None, :]
    top = int(np.flatnonzero(grid.axis(2) < -lid)[-1])  # the highest layer strictly below the opening plane
    on_plane = (np.abs(z - skull[:, :, None]) <= lid) & ~inside[:, :, top, None]
    bone = ~inside & ((z < skull[:, :, None] - lid) | on_plane)
    bone_field = signed_distance(bone, pitch)
    opening_field = -signed_distance(inside[:, :, top], pitch)  # + inside the opening: distance to the rim
    critical = []
    for c in cavity.critical:
        local = cavity.to_local(c.vertices)
        cgrid = _grown(grid, local.min(axis=0), local.max(axis=0))
        mask = occupancy(trimesh.Trimesh(local, c.faces, process=False), cgrid)
        critical.append((signed_distance(mask, pitch, empty=np.inf), c.margin, cgrid))
    return CavityFields(grid, bone_field, opening_field, tuple(critical), inside, ceiling)


def _grown(grid: Grid, lo: np.ndarray, hi: np.ndarray) -> Grid:
    """``grid`` grown by whole voxels (the same voxel centres, more of them) to cover the box [lo, hi] (m) as far as
    :data:`CRITICAL_REACH` beyond it."""
    top = grid.origin + grid.pitch * (np.array(grid.shape) - 1)
    lo = np.clip(lo, grid.origin - CRITICAL_REACH, top)
    hi = np.clip(hi, grid.origin, top + CRITICAL_REACH)
    before = np.maximum(np.ceil((grid.origin - lo) / grid.pitch - 1e-9), 0).astype(int)
    after = np.maximum(np.ceil((hi - top) / grid.pitch - 1e-9), 0).astype(int)
    shape = np.array(grid.shape) + before + after
    return Grid(grid.origin - before * grid.pitch, grid.pitch, (int(shape[0]), int(shape[1]), int(shape[2])))
