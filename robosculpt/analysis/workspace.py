"""Workspace sampling for the manipulability maps (chapter 6): boxes, filters, the map.

Sampling draws q uniformly in q_mid +- dq ((6.3) "narrow", (6.4) "wide"), in blocks whose
random numbers do not depend on the chunk size, the engine or the number of workers
(:mod:`robosculpt.analysis.map_chunk`). Each chunk is sampled, filtered and measured
(:func:`robosculpt.model.measures_batch`, of J or J_aug) where the executor runs it
(:mod:`robosculpt.analysis.executor`): by default threads of this process running the numba
engine, which write the kept rows straight into the map's arrays; else a spawn pool or Dask,
whose workers on this host write into shared files. Nothing is pickled back or concatenated,
and memory is the map plus a block per worker.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import schema
from .._validate import bounded_int, positive_int
from ..errors import InvalidInput
from ..io import save_npz
from ..model.chain import KinematicChain
from ..model.measures import check_jacobian, task_rows
from ..model.provenance import RobotRecord
from ..model.robot import Robot
from ..npz_file import NpzWriter
from .executor import Executor, ProcessExecutor, SerialExecutor, ThreadExecutor
from .grid import Grid
from .map_chunk import BLOCK, ENGINES, sample_chunk, urdf_source
from .map_store import collect_chunks, map_specs
from .sampling import PRESETS, THESIS_FILTER, Filter, SamplingBox

__all__ = [
    "SamplingBox",
    "PRESETS",
    "Filter",
    "THESIS_FILTER",
    "ManipulabilityMap",
    "sample_workspace",
    "save_map",
    "BLOCK",
    "ENGINES",
    "pick_engine",
]


@dataclass(frozen=True)
class ManipulabilityMap:
    """Kept samples of a workspace sampling run.

    Attributes:
        q (K,7), position (K,3), rotation (K,3,3), mu1, mu2, mu3 (K,), sigma (K,6|7);
        jacobian: which Jacobian the measures are of; drawn: samples drawn;
        seconds: wall time; box: the sampling box; filter: the filter applied;
        index: index of each kept sample among all drawn (K,).
        space: the task rows of J the measures use; robot: the robot sampled (provenance);
        engine: what computed it (``kernel`` or ``pinocchio``, :data:`~robosculpt.analysis.map_chunk.ENGINES`).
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
    engine: str = "pinocchio"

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
            schema.ENGINE: np.array(self.engine),
        } | (self.robot.arrays() if self.robot is not None else {})


def default_box(robot: Robot) -> SamplingBox:
    """The sampling box of a robot: (6.4) for RoBoSculpt's layout, else its limits (revolute ranges at most +-pi)."""
    if robot.is_robosculpt:
        return PRESETS["wide"]
    half = 0.5 * (robot.limits.upper - robot.limits.lower)
    half = np.where(robot.is_prismatic, half, np.minimum(half, np.pi))
    return SamplingBox(robot.q_mid, half)


def _engine_and_chain(robot: Robot, engine: str | None) -> tuple[str, KinematicChain | None]:
    """The engine (see :func:`pick_engine`) and, for ``kernel``, the robot's chain it runs on."""
    if engine is not None and engine not in ENGINES:
        raise InvalidInput("unknown engine", field="engine", value=engine, expected="'kernel' or 'pinocchio'")
    chain = KinematicChain.of(robot) if engine != "pinocchio" else None
    if engine == "kernel" and chain is None:
        raise InvalidInput(
            "the kernel engine needs revolute and prismatic joints with fixed axes",
            field="engine",
            value=engine,
            expected="'pinocchio' for this robot",
        )
    return ("kernel" if chain is not None else "pinocchio"), chain


def pick_engine(robot: Robot, engine: str | None) -> str:
    """``engine`` checked against :data:`~robosculpt.analysis.map_chunk.ENGINES`; None: ``kernel``
    when the robot's joints form a :class:`~robosculpt.model.chain.KinematicChain`, else ``pinocchio``."""
    return _engine_and_chain(robot, engine)[0]


def _local_executor(engine: str, workers: int | None, items: int) -> Executor:
    """Threads for the kernel engine (it releases the GIL), a spawn pool for Pinocchio; one: this process."""
    n = (os.cpu_count() or 1) if workers is None else positive_int(workers, "workers")
    if n == 1 or items == 1:
        return SerialExecutor()
    return ThreadExecutor(n) if engine == "kernel" else ProcessExecutor(n)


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
    engine: str | None = None,
    into: NpzWriter | None = None,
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
        seed: Random seed; results do not depend on ``chunk``, ``workers`` or the executor.
        chunk: Samples per work item (rounded up to whole blocks of 4096).
        workers: Threads or worker processes (default: all cores; 1 runs in this process), without ``executor``.
        progress: Optional callable ``progress(done, total)``.
        executor: Where the chunks run (:mod:`robosculpt.analysis.executor`, e.g. a Dask cluster);
            default: threads (the kernel engine) or a spawn pool (Pinocchio) of ``workers``, closed at the end.
        engine: ``"kernel"`` (numba: the kinematic chain and Jacobi singular values) or
            ``"pinocchio"`` (Pinocchio's Jacobian and LAPACK's SVD, one sample at a time; the
            reference); None: the kernel where the robot's joints allow it. The two agree to
            about 1e-14 (the tests), not bit for bit.
        into: The output file (:func:`robosculpt.npz_file.npz_writer`): without a filter, the map's
            arrays are laid out in it and the workers of this host write into it, so that
            :func:`save_map` into the same writer copies nothing. With a filter it is not used here.
    """
    import time

    samples = positive_int(samples, "samples")
    chunk = positive_int(chunk, "chunk")
    seed = bounded_int(seed, "seed", 2**63 - 1, lower=0)
    robot = robot or Robot.default()
    jacobian = check_jacobian(jacobian or ("augmented" if robot.is_robosculpt else "geometric"))
    task_rows(np.zeros((6, robot.nq)), space)
    engine, chain = _engine_and_chain(robot, engine)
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
    source = chain if chain is not None else urdf_source(robot)
    blocks_per_chunk = max(1, -(-chunk // BLOCK))
    nblocks = -(-samples // BLOCK)
    items = [
        (source, box, seed, b, min(b + blocks_per_chunk, nblocks), samples, jacobian, space, filt)
        for b in range(0, nblocks, blocks_per_chunk)
    ]
    t0 = time.perf_counter()
    own = executor is None
    if executor is None:
        executor = _local_executor(engine, workers, len(items))
    try:
        specs = map_specs(robot, samples, jacobian, space)
        cat = collect_chunks(executor, sample_chunk, items, specs, BLOCK, progress, into, filt.active)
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
        engine,
    )


def save_map(path: str | Path | NpzWriter, result: ManipulabilityMap, grid: Grid | None = None) -> None:
    """Write a map (and its grid) as a ``map`` result file, atomically (:func:`numpy.savez` of its arrays in
    memory), or finish the writer it was sampled into.

    A map sampled into its file keeps the file's mapped arrays: once saved they are read-only
    (copy one to change it), since a write would no longer match the file's CRC.
    """
    arrays = result.arrays()
    if grid is not None:
        arrays.update(grid.arrays())
    schema.check_written(arrays, schema.MAP)
    if isinstance(path, NpzWriter):
        path.finish(arrays)
    else:
        save_npz(path, arrays)
