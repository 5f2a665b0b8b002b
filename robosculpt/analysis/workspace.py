"""Workspace sampling for the manipulability maps (chapter 6): boxes, filters, the map.

Sampling draws q uniformly in q_mid +- dq ((6.3) "narrow", (6.4) "wide"). The
random numbers of block b (``BLOCK`` samples) come from
``default_rng([seed, b])``, so the samples and their order do not depend on
the chunk size or the number of worker processes. Each chunk is sampled,
measured (:func:`robosculpt.model.measures_batch`, of J or J_aug) and filtered
in a worker (:mod:`robosculpt.analysis.executor`: a spawn pool, or Dask); workers on this
host write their kept rows straight into shared files, so nothing is pickled back or
concatenated, and memory is one chunk per worker plus the map.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from .._validate import bounded_int, finite_number, finite_vector, positive_int
from ..errors import InvalidInput
from ..model.measures import check_jacobian, measures_batch, task_rows
from ..model.provenance import RobotRecord
from ..model.robot import Q_MID, Robot
from ..model.rotations import check_rotation, rot_x, rot_y, rot_z
from .executor import Executor, ProcessExecutor, SerialExecutor
from .grid import Grid
from .map_store import collect_chunks, map_specs, save_npz_stored

__all__ = [
    "SamplingBox",
    "PRESETS",
    "Filter",
    "THESIS_FILTER",
    "ManipulabilityMap",
    "sample_workspace",
    "save_map",
    "BLOCK",
]

BLOCK = 4096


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


@dataclass(frozen=True)
class ManipulabilityMap:
    """Kept samples of a workspace sampling run.

    Attributes:
        q (K,7), position (K,3), rotation (K,3,3), mu1, mu2, mu3 (K,), sigma (K,6|7);
        jacobian: which Jacobian the measures are of; drawn: samples drawn;
        seconds: wall time; box: the sampling box; filter: the filter applied;
        index: index of each kept sample among all drawn (K,).
        space: the task rows of J the measures use; robot: the robot sampled (provenance).
    """

    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    mu1: np.ndarray
    mu2: np.ndarray
    mu3: np.ndarray
    sigma: np.ndarray
    index: np.ndarray
    jacobian: str
    drawn: int
    seconds: float
    box: SamplingBox
    filter: Filter
    space: str = "full"
    robot: RobotRecord | None = None

    @property
    def kept(self) -> int:
        return self.q.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        """The named arrays of a map file (the ``map`` kind of :mod:`robosculpt.schema`)."""
        return {
            schema.Q: self.q,
            schema.POSITION: self.position,
            schema.Z_AXIS: self.rotation[:, :, 2],
            schema.ROTATION: self.rotation,
            schema.MU1: self.mu1,
            schema.MU2: self.mu2,
            schema.MU3: self.mu3,
            schema.SIGMA: self.sigma,
            schema.INDEX: self.index,
            schema.JACOBIAN: np.array(self.jacobian),
            schema.DRAWN: np.array(self.drawn),
            schema.SECONDS: np.array(self.seconds),
            schema.Q_MID: self.box.q_mid,
            schema.DQ: self.box.dq,
            schema.KIND: np.array(schema.MAP.kind),
            schema.SPACE: np.array(self.space),
        } | (self.robot.arrays() if self.robot is not None else {})


def _block_samples(box: SamplingBox, seed: int, block: int) -> np.ndarray:
    rng = np.random.default_rng([seed, block])
    u = rng.random((BLOCK, box.q_mid.shape[0]))
    return box.q_mid + (2.0 * u - 1.0) * box.dq


_WORKER: dict[str, Robot] = {}


def _worker_init(urdf: str, tool_frame: str, package_dirs: tuple[str, ...]) -> Robot:
    """The robot of a worker, built once per URDF and tool frame."""
    key = f"{tool_frame}\n{urdf}"
    if key not in _WORKER:
        _WORKER.clear()
        _WORKER[key] = Robot.from_urdf_string(urdf, tool_frame, source="<worker>", package_dirs=package_dirs)
    return _WORKER[key]


def _chunk(args: tuple[Any, ...]) -> dict[str, np.ndarray] | int:
    """Sample blocks [b0, b1), measure and filter (runs in a worker).

    With a :class:`~robosculpt.analysis.executor.SharedHandle` the kept rows are written into the
    shared arrays at rows [first, first + kept) and only their count comes back; without one
    (workers on other hosts) the kept arrays come back.
    """
    import pinocchio as pin

    init, box, seed, b0, b1, total, jacobian, space, filt, shared = args
    robot = _worker_init(*init)
    q = np.concatenate([_block_samples(box, seed, b) for b in range(b0, b1)])
    first = b0 * BLOCK
    n = min(q.shape[0], total - first)
    q = q[:n]
    m, d, fid = robot.model, robot.data, robot.tool_id
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    cfj, oMf = pin.computeFrameJacobian, d.oMf
    J = np.empty((n, 6, robot.nq))
    T = np.empty((n, 4, 4))
    rows = J.reshape(n, 6) if robot.nq == 1 else J  # a 1-joint Jacobian comes back as (6,)
    for i, qi in enumerate(q):  # the hot loop: one call and one copy each
        rows[i] = cfj(m, d, qi, fid, rf)
        T[i] = oMf[fid].homogeneous
    pos, rot = T[:, :3, 3], T[:, :3, :3]
    keep = filt.mask(pos, rot) if filt.active else np.ones(n, dtype=bool)
    meas = measures_batch(J[keep], jacobian, space)
    out = {
        schema.Q: q[keep],
        schema.POSITION: pos[keep],
        schema.ROTATION: rot[keep],
        schema.MU1: meas.mu1,
        schema.MU2: meas.mu2,
        schema.MU3: meas.mu3,
        schema.SIGMA: meas.sigma,
        schema.INDEX: np.flatnonzero(keep) + first,
    }
    if shared is None:
        return out
    kept = int(keep.sum())
    for name, value in out.items():
        shared.open(name)[first : first + kept] = value  # the worker's mapping of the parent's array
    return kept


def default_box(robot: Robot) -> SamplingBox:
    """The sampling box of a robot: (6.4) for RoBoSculpt's layout, else its limits (revolute ranges at most +-pi)."""
    if robot.is_robosculpt:
        return PRESETS["wide"]
    half = 0.5 * (robot.limits.upper - robot.limits.lower)
    half = np.where(robot.is_prismatic, half, np.minimum(half, np.pi))
    return SamplingBox(robot.q_mid, half)


def sample_workspace(
    samples: int,
    box: SamplingBox | str | None = None,
    *,
    robot: Robot | None = None,
    jacobian: str | None = None,
    space: str = "full",
    filter: Filter | None = None,
    seed: int = 0,
    chunk: int = 65536,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> ManipulabilityMap:
    """Sample the workspace uniformly in q_mid +- dq and keep what passes the filter.

    Args:
        samples: Number of configurations drawn (> 0).
        box: A :class:`SamplingBox`, a preset name (``"wide"`` (6.4), ``"narrow"`` (6.3), for
            RoBoSculpt's layout), or None for :func:`default_box`.
        robot: The robot (default: the committed RoBoSculpt model).
        jacobian: ``"geometric"`` (6xN J) or ``"augmented"`` (J_aug) for the measures; None:
            augmented where the robot has RoBoSculpt's clearance joint, else geometric.
        space: Task rows of J: ``full``, ``position`` or ``orientation``.
        filter: Applied while sampling; None keeps everything.
        seed: Random seed; results do not depend on ``chunk`` or ``workers``.
        chunk: Samples per work item (rounded up to whole blocks of 4096).
        workers: Worker processes (default: all cores; 1 runs in this process), without ``executor``.
        progress: Optional callable ``progress(done, total)``.
        executor: Where the chunks run (:mod:`robosculpt.analysis.executor`, e.g. a Dask cluster);
            default: a spawn pool of ``workers`` processes, closed at the end.
    """
    import time

    samples = positive_int(samples, "samples")
    chunk = positive_int(chunk, "chunk")
    seed = bounded_int(seed, "seed", 2**63 - 1, lower=0)
    robot = robot or Robot.default()
    jacobian = check_jacobian(jacobian or ("augmented" if robot.is_robosculpt else "geometric"))
    task_rows(np.zeros((6, robot.nq)), space)
    if box is None:
        box = default_box(robot)
    elif isinstance(box, str):
        if box not in PRESETS:
            raise InvalidInput("unknown sampling preset", field="preset", value=box, expected="wide or narrow")
        box = PRESETS[box]
    if box.q_mid.shape[0] != robot.nq:
        raise InvalidInput(
            "the sampling box does not fit the robot", field="preset", value=box.q_mid.shape[0], expected=f"{robot.nq} joints"
        )
    filt = filter or Filter()
    init = (robot.urdf_text or "", robot.tool_frame, robot.package_dirs)
    blocks_per_chunk = max(1, -(-chunk // BLOCK))
    nblocks = -(-samples // BLOCK)
    items = [
        (init, box, seed, b, min(b + blocks_per_chunk, nblocks), samples, jacobian, space, filt)
        for b in range(0, nblocks, blocks_per_chunk)
    ]
    t0 = time.perf_counter()
    own = executor is None
    if executor is None:
        n = (os.cpu_count() or 1) if workers is None else positive_int(workers, "workers")
        executor = SerialExecutor() if n == 1 or len(items) == 1 else ProcessExecutor(n)
    try:
        cat = collect_chunks(executor, _chunk, items, map_specs(robot, samples, jacobian, space), BLOCK, progress)
    finally:
        if own:
            executor.close()
    seconds = time.perf_counter() - t0
    return ManipulabilityMap(
        cat[schema.Q],
        cat[schema.POSITION],
        cat[schema.ROTATION],
        cat[schema.MU1],
        cat[schema.MU2],
        cat[schema.MU3],
        cat[schema.SIGMA],
        cat[schema.INDEX],
        jacobian,
        samples,
        seconds,
        box,
        filt,
        space,
        RobotRecord.of(robot),
    )


def save_map(path: str | Path, result: ManipulabilityMap, grid: Grid | None = None) -> None:
    """Write a map (and its grid) as a ``map`` result file, atomically."""
    arrays = result.arrays()
    if grid is not None:
        arrays.update(grid.arrays())
    save_npz_stored(path, arrays)
