"""The cut simulation (issue 23): the burr's ball swept along the achieved tool poses through a column model of the
material, the shaft's capsule tested against the bone, and the measures of :class:`CutResult`.

Everything runs in the access frame. The columns (dexels) stand along z_s on an x-y lattice of pitch ``voxel``
covering the cavity's footprint and the burr centres below the skull, grown by the larger of the burr's and the
shaft's radius and two voxels; the lattice is offset by an irrational share of a voxel so that no column meets a
mesh edge. The cavity is each column's crossings of its mesh (ray parity); the material is what lies below the skull;
the bone is the material outside the cavity. The achieved path is decimated to keypoints whose chords stay within
voxel/10 of the samples, and the ball swept along each chord (a capsule: one interval a column, in closed form) is
merged into the columns it covers, which gives the bone newly removed by each chord: the engagement, spread over its
samples as a rate (m^3/s). Bone beyond the lattice is not modelled.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ... import schema
from ..._validate import finite_number
from ...errors import InvalidInput
from . import _columns, _shaft
from ._distance import MeshDistance
from .measures import COARSE_PITCH, MAX_SURFACE_FACES, Coarse, critical_distances, overcut_depth, reachable_share
from .measures import residual_distance, surface, wall_faces
from .result import CutResult
from .scene import CutScene

if TYPE_CHECKING:
    from ...model.robot import Robot

__all__ = ["achieved_poses", "simulate_cut", "simulate_run", "MAX_COLUMNS", "CAPACITY"]

#: Most columns of the lattice: with :data:`CAPACITY` intervals each (16 bytes an interval, for the removed volume and
#: the shaft's), about 0.8 GiB.
MAX_COLUMNS = 1 << 22
#: Disjoint removed intervals a column holds (beyond, the nearest two join: counted, never silent).
CAPACITY = 6
#: Share of a voxel by which the lattice is offset (irrational, so that no column passes through a mesh's edge).
_OFFSET = math.sqrt(2.0) - 1.0


def achieved_poses(robot: Robot, data: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The run's achieved tool poses: (t (n,), burr centres (n, 3), tool axes z_e (n, 3)), base frame, FK of q(t).

    Raises:
        InvalidInput: the file has no ``t`` or ``q`` of the robot's joints.
    """
    from ...model.chain import KinematicChain

    for key in (schema.T, schema.Q):
        if key not in data:
            raise InvalidInput(f"the file has no {key!r} array: a run is expected", field=key, expected="a run (robosculpt ik)")
    t = np.asarray(data[schema.T], dtype=float).ravel()
    q = np.asarray(data[schema.Q], dtype=float)
    if q.ndim != 2 or q.shape != (len(t), robot.nq) or not np.all(np.isfinite(q)):
        raise InvalidInput("the run's joint path does not fit the robot", field=schema.Q, value=q.shape, expected=f"({len(t)}, {robot.nq})")
    chain = KinematicChain.of(robot)
    if chain is not None:
        position, rotation, _ = chain.kinematics(q)
    else:
        poses = np.array([robot.fk(row) for row in q])
        position, rotation = poses[:, :3, 3], poses[:, :3, :3]
    return t, np.ascontiguousarray(position), np.ascontiguousarray(rotation[:, :, 2])


def simulate_run(data: Mapping[str, Any], robot: Robot, *, voxel: float = 5e-5) -> CutResult:
    """:func:`simulate_cut` of a mesh task's run: its scene and its achieved poses through ``robot``."""
    scene = CutScene.from_arrays(data)
    t, centres, axes = achieved_poses(robot, data)
    return simulate_cut(scene, t, centres, axes, voxel=voxel)


def simulate_cut(scene: CutScene, t: np.ndarray, centres: np.ndarray, axes: np.ndarray, *, voxel: float = 5e-5) -> CutResult:
    """What the burr (and the shaft) remove along the poses (module docstring).

    Args:
        scene: the cavity, the skull, the structures and the tool.
        t: (n,) times (s), increasing.
        centres: (n, 3) burr centres, base frame (m).
        axes: (n, 3) tool axes z_e, towards the tip (unit), base frame.
        voxel: the columns' pitch (m).

    Raises:
        InvalidInput: a bad voxel (not positive, or a lattice over :data:`MAX_COLUMNS`), or bad poses.
    """
    start_clock = time.perf_counter()
    h = finite_number(voxel, "voxel", positive=True)
    t = np.asarray(t, dtype=float).ravel()
    n = len(t)
    centres = _poses(centres, n, "burr_centre")
    axes = _poses(axes, n, "tool_axis")
    if n < 1 or np.any(np.diff(t) < 0):
        raise InvalidInput("the times must be at least one and increasing", field="t", value=n)
    r, rs, ls = scene.burr_radius, scene.shaft_radius, scene.shaft_length
    lc = scene.to_local(centres)
    la = axes @ scene.rotation
    lv = scene.local_vertices
    skull = np.ascontiguousarray(scene.skull, dtype=float)
    top = scene.skull_height(lc[:, 0], lc[:, 1])
    active = lc[:, 2] - r < top  # the ball reaches below the skull
    grow = max(r, rs) + 2 * h
    xy = np.vstack([lv[:, :2], lc[active, :2]]) if active.any() else lv[:, :2]
    lo, hi = xy.min(axis=0) - grow, xy.max(axis=0) + grow
    nx, ny = (int(v) for v in np.ceil((hi - lo) / h).astype(np.int64) + 1)
    if nx * ny > MAX_COLUMNS:
        area = float(np.prod(hi - lo))
        raise InvalidInput(
            f"the voxel is too small: {nx} x {ny} columns over the cavity's {1e3 * (hi - lo)[0]:.3g} x "
            f"{1e3 * (hi - lo)[1]:.3g} mm footprint, over the {MAX_COLUMNS} the grid holds",
            field="voxel",
            value=h,
            expected=f">= {math.sqrt(area / MAX_COLUMNS) * 1.01:.3g} m",
        )
    x0, y0 = float(lo[0] + _OFFSET * h), float(lo[1] + _OFFSET * h)
    lattice = dict(x0=x0, y0=y0, h=h, nx=nx, ny=ny)
    start, zc = _columns.rasterise(vertices=np.ascontiguousarray(lv), faces=scene.faces, **lattice)
    store = np.empty((nx * ny, CAPACITY, 2))
    count = np.zeros(nx * ny, dtype=np.int64)
    overflow = np.zeros(1, dtype=np.int64)

    # the burr: chords between keypoints, each chord's new removal spread over its samples as a rate
    keys = _shaft.keypoints(points=np.ascontiguousarray(lc), tol=h / 10)
    added = _columns.sweep_burr(keys=np.ascontiguousarray(lc[keys]), r=r, skull=skull, store=store, count=count, overflow=overflow, **lattice)
    engagement = _engagement(t, keys, added * h * h)

    # the measures of the columns
    heights = np.asarray(scene.layer_heights, dtype=float)
    upper = np.concatenate([[np.inf], heights[:-1]])
    lower = np.concatenate([heights[:-1], [-np.inf]]) if len(heights) else np.zeros(0)
    cav, both, removed, slab_cav, slab_both = _columns.column_measures(
        start=start, z=zc, store=store, count=count, skull=skull, lower=lower, upper=upper, **lattice
    )
    area = h * h
    cavity_volume, uncut_volume, overcut_volume = cav * area, (cav - both) * area, (removed - both) * area
    layer_uncut = np.where(slab_cav > 0, 1.0 - slab_both / np.maximum(slab_cav, 1e-300), 0.0)

    # the coarse grid: the reachable volume, the shaft's screening, the surfaces
    zmin = min(float(lv[:, 2].min()), float(lc[active, 2].min()) if active.any() else 0.0) - grow
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    zcap = float(scene.skull_height(corners[:, 0], corners[:, 1]).max())
    pitch = max(COARSE_PITCH, h)
    coarse = Coarse.covering(np.array([lo[0], lo[1], zmin]), np.array([hi[0], hi[1], zcap + r + 2 * pitch]), pitch)
    lab = _labels(coarse, start, zc, store, count, skull, lattice)
    reachable_volume = cavity_volume * reachable_share(lab, pitch, r)

    # the shaft: screened on the coarse grid's distance to the bone, then swept through the columns where near
    check = _shaft_near(coarse, lab, lc, la, r, rs, ls, h)
    sstore = np.empty((nx * ny, CAPACITY, 2))
    scount = np.zeros(nx * ny, dtype=np.int64)
    deepest, _, first, _ = _shaft.shaft_sweep(
        centres=np.ascontiguousarray(lc), axes=np.ascontiguousarray(la), t=t, check=check, burr_radius=r, shaft_radius=rs,
        shaft_length=ls, skull=skull, zcap=zcap, start=start, z=zc, store=sstore, count=scount, overflow=overflow, **lattice,
    )  # fmt: skip
    shaft_cut = float(sum(np.sum(sstore[c, : scount[c], 1] - sstore[c, : scount[c], 0]) for c in np.flatnonzero(scount))) * area

    # exact geometry: the overcut's depth, the critical distances, the residual thickness
    below = np.column_stack([lc[:, :2], np.minimum(lc[:, 2], top - 1e-3 * h)])  # over the opening: inside it
    inside = _inside(below, start, zc, lattice)
    cavity_distance = MeshDistance(lv, wall_faces(scene))
    max_overcut, point_local, k = overcut_depth(scene, cavity_distance, lc, inside, active)
    crit_d, crit_t = critical_distances(scene, centres, t, active)
    wall = residual_distance(lv, lc[active], r)

    # the surfaces for the view, on a grid of at most about MAX_SURFACE_FACES faces each
    spitch = max(h, math.sqrt(2.5 * float(scene.trimesh().area) / MAX_SURFACE_FACES))
    sgrid = Coarse.covering(coarse.origin, coarse.origin + pitch * (np.array(coarse.shape) - 1), spitch)
    slab = lab if sgrid.pitch == coarse.pitch else _labels(sgrid, start, zc, store, count, skull, lattice)
    rem_v, rem_f = surface((slab & 2) != 0, sgrid)
    res_v, res_f = surface(((slab & 1) != 0) & ((slab & 2) == 0), sgrid)
    res_thick = residual_distance(res_v, lc[active], r)
    return CutResult(
        t=t,
        burr_centre=centres,
        tool_axis=axes,
        engagement=engagement,
        voxel=h,
        cavity_volume=cavity_volume,
        reachable_volume=reachable_volume,
        uncut_volume=uncut_volume,
        layer_heights=heights,
        layer_uncut_fraction=layer_uncut,
        overcut_volume=overcut_volume,
        max_overcut=max_overcut,
        max_overcut_point=scene.to_world(point_local) if k >= 0 else np.full(3, np.nan),
        max_overcut_time=float(t[k]) if k >= 0 else math.inf,
        critical_names=tuple(s.name for s in scene.structures),
        critical_margins=np.array([s.margin for s in scene.structures], dtype=float),
        min_critical_distance=crit_d,
        min_critical_time=crit_t,
        shaft_cut_volume=shaft_cut,
        max_shaft_depth=deepest,
        shaft_first_time=first,
        wall_thickness=wall,
        removed_vertices=scene.to_world(rem_v),
        removed_faces=rem_f,
        residual_vertices=scene.to_world(res_v),
        residual_faces=res_f,
        residual_thickness=res_thick,
        seconds=time.perf_counter() - start_clock,
    )


def _poses(value: Any, n: int, field: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n, 3) or not np.all(np.isfinite(arr)):
        raise InvalidInput("the poses must be finite (n, 3) with one row a time", field=field, value=arr.shape, expected=f"({n}, 3)")
    return np.ascontiguousarray(arr)


def _engagement(t: np.ndarray, keys: np.ndarray, volume: np.ndarray) -> np.ndarray:
    """Per sample, the rate (m^3/s) of the chord it lies on (sample 0: the first ball over the first step)."""
    rate = np.zeros(len(t))
    if len(keys) == 0:
        return rate
    dt0 = t[1] - t[0] if len(t) > 1 else 1.0
    rate[0] = volume[0] / max(dt0, 1e-12)
    for k in range(1, len(keys)):
        a, b = keys[k - 1], keys[k]
        dt = t[b] - t[a]
        rate[a + 1 : b + 1] = volume[k] / dt if dt > 0 else 0.0
    return rate


def _labels(grid: Coarse, start: np.ndarray, zc: np.ndarray, store: np.ndarray, count: np.ndarray, skull: np.ndarray, lattice: dict[str, Any]) -> np.ndarray:
    return _columns.labels(
        start=start, z=zc, store=store, count=count, skull=skull, origin=grid.origin, pitch=grid.pitch,
        shape=np.array(grid.shape, dtype=np.int64), **lattice,
    )  # fmt: skip


def _inside(points: np.ndarray, start: np.ndarray, zc: np.ndarray, lattice: dict[str, Any]) -> np.ndarray:
    """Whether each local point lies in the cavity on its nearest column."""
    i = np.clip(np.rint((points[:, 0] - lattice["x0"]) / lattice["h"]).astype(np.int64), 0, lattice["nx"] - 1)
    j = np.clip(np.rint((points[:, 1] - lattice["y0"]) / lattice["h"]).astype(np.int64), 0, lattice["ny"] - 1)
    col = i * lattice["ny"] + j
    out = np.zeros(len(points), dtype=bool)
    for q, c in enumerate(col):
        zs = zc[start[c] : start[c + 1]]
        out[q] = bool(np.searchsorted(zs, points[q, 2]) % 2)
    return out


def _shaft_near(coarse: Coarse, lab: np.ndarray, lc: np.ndarray, la: np.ndarray, r: float, rs: float, ls: float, h: float) -> np.ndarray:
    """The samples whose shaft may come within reach of the bone (the coarse grid's distance, less its error)."""
    from scipy.ndimage import distance_transform_edt

    bone = ((lab & 4) != 0) & ((lab & 1) == 0)
    dist = distance_transform_edt(~bone, sampling=coarse.pitch)
    spacing = coarse.pitch
    lam = np.arange(min(r, ls), ls + spacing, spacing)
    lam = lam[lam <= ls + 1e-12]
    pts = lc[:, None, :] - lam[None, :, None] * la[:, None, :]
    idx = np.rint((pts - coarse.origin) / coarse.pitch).astype(np.int64)
    shape = np.array(coarse.shape)
    within = np.all((idx >= 0) & (idx < shape), axis=2)
    idx = np.clip(idx, 0, shape - 1)
    d = dist[idx[..., 0], idx[..., 1], idx[..., 2]]
    # beyond the grid: above it is air (far), beside or below it bone might be (near)
    above = pts[..., 2] > coarse.origin[2] + coarse.pitch * (shape[2] - 1)
    d = np.where(within, d, np.where(above, np.inf, 0.0))
    slack = coarse.pitch * math.sqrt(3.0) + spacing / 2 + h
    near = d.min(axis=1) - slack <= rs
    near[1:] |= near[:-1]  # the sweep from the sample before
    return near
