"""Manipulability analysis (chapter 6): measures, workspace sampling, filters, grids, placement.

Measures (6.1)-(6.2) and section 2.3.2, of the 6x7 geometric Jacobian J or of
the 7x7 augmented J_aug (5.32) (section 6.1.1 uses J_aug); the choice is the
explicit ``jacobian`` argument everywhere:

* mu1 = sqrt(det(J J^T)) = prod(sigma) (Yoshikawa; |det J_aug| for J_aug),
* mu2 = sigma_min / sigma_max (inverse condition number),
* mu3 = sigma_min.

Sampling draws q uniformly in q_mid +- dq ((6.3) "narrow", (6.4) "wide"). The
random numbers of block b (``BLOCK`` samples) come from
``default_rng([seed, b])``, so the samples and their order do not depend on
the chunk size or the number of worker processes. Each chunk is sampled,
measured and filtered in a worker; only kept samples come back, so memory is
one chunk per worker plus what is kept.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._validate import finite_number, finite_vector, positive_int
from .errors import InvalidInput, RobosculptError
from .model import Q_MID, Robot
from .rotations import check_rotation, rot_x, rot_y, rot_z

__all__ = [
    "JACOBIANS",
    "Measures",
    "measures",
    "measures_batch",
    "SamplingBox",
    "PRESETS",
    "Filter",
    "THESIS_FILTER",
    "ManipulabilityMap",
    "sample_workspace",
    "Grid",
    "grid_measure",
    "PlacementRun",
    "compare_placements",
    "search_placements",
    "thesis_placement_pair",
]

JACOBIANS = ("geometric", "augmented")
BLOCK = 4096


# ------------------------------------------------------------------------ measures
@dataclass(frozen=True)
class Measures:
    """mu1, mu2, mu3 and the singular values (descending) of J or J_aug, batched along axis 0."""

    mu1: np.ndarray
    mu2: np.ndarray
    mu3: np.ndarray
    sigma: np.ndarray
    jacobian: str


def _check_jacobian(jacobian: str) -> str:
    if jacobian not in JACOBIANS:
        raise InvalidInput("unknown Jacobian", field="jacobian", value=jacobian, expected="'geometric' or 'augmented'")
    return jacobian


def _augment(J: np.ndarray) -> np.ndarray:
    Ja = np.zeros(J.shape[:-2] + (7, 7))
    Ja[..., :6, :] = J
    Ja[..., 6, 6] = 1.0
    return Ja


def measures_batch(J: np.ndarray, jacobian: str) -> Measures:
    """Measures of a stack of 6x7 geometric Jacobians (N, 6, 7), of J itself or of J_aug."""
    _check_jacobian(jacobian)
    J = np.asarray(J, dtype=float)
    M = _augment(J) if jacobian == "augmented" else J
    sigma = np.linalg.svd(M, compute_uv=False)
    mu1 = np.prod(sigma, axis=-1)
    smax, smin = sigma[..., 0], sigma[..., -1]
    mu2 = np.divide(smin, smax, out=np.zeros_like(smin), where=smax > 0)
    return Measures(mu1, mu2, smin, sigma, jacobian)


def measures(robot: Robot, q, jacobian: str = "augmented") -> Measures:
    """Measures at one configuration (scalars, sigma of shape (6,) or (7,))."""
    m = measures_batch(robot.jacobian(q)[None], jacobian)
    return Measures(float(m.mu1[0]), float(m.mu2[0]), float(m.mu3[0]), m.sigma[0], jacobian)


# ------------------------------------------------------------------------ sampling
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

    @property
    def kept(self) -> int:
        return self.q.shape[0]

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "q": self.q,
            "position": self.position,
            "z_axis": self.rotation[:, :, 2],
            "rotation": self.rotation,
            "mu1": self.mu1,
            "mu2": self.mu2,
            "mu3": self.mu3,
            "sigma": self.sigma,
            "index": self.index,
            "jacobian": np.array(self.jacobian),
            "drawn": np.array(self.drawn),
            "seconds": np.array(self.seconds),
            "q_mid": self.box.q_mid,
            "dq": self.box.dq,
        }


def _block_samples(box: SamplingBox, seed: int, block: int) -> np.ndarray:
    rng = np.random.default_rng([seed, block])
    u = rng.random((BLOCK, box.q_mid.shape[0]))
    return box.q_mid + (2.0 * u - 1.0) * box.dq


_WORKER: dict = {}


def _worker_init(urdf: str) -> None:
    _WORKER["robot"] = Robot.from_urdf(urdf)


def _chunk(args) -> dict[str, np.ndarray]:
    """Sample blocks [b0, b1), measure and filter; return kept arrays (runs in a worker)."""
    import pinocchio as pin

    box, seed, b0, b1, total, jacobian, filt = args
    robot: Robot = _WORKER["robot"]
    q = np.concatenate([_block_samples(box, seed, b) for b in range(b0, b1)])
    first = b0 * BLOCK
    n = min(q.shape[0], total - first)
    q = q[:n]
    m, d, fid = robot.model, robot.data, robot.tool_id
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    cfj, oMf = pin.computeFrameJacobian, d.oMf
    J = np.empty((n, 6, robot.nq))
    pos = np.empty((n, 3))
    rot = np.empty((n, 3, 3))
    for i in range(n):
        J[i] = cfj(m, d, q[i], fid, rf)
        M = oMf[fid]
        pos[i] = M.translation
        rot[i] = M.rotation
    keep = filt.mask(pos, rot) if filt.active else np.ones(n, dtype=bool)
    meas = measures_batch(J[keep], jacobian)
    return {
        "q": q[keep],
        "position": pos[keep],
        "rotation": rot[keep],
        "mu1": meas.mu1,
        "mu2": meas.mu2,
        "mu3": meas.mu3,
        "sigma": meas.sigma,
        "index": np.flatnonzero(keep) + first,
    }


def sample_workspace(
    samples: int,
    box: SamplingBox | str = "wide",
    *,
    jacobian: str = "augmented",
    filter: Filter | None = None,
    seed: int = 0,
    chunk: int = 65536,
    workers: int | None = None,
    urdf: str | os.PathLike | None = None,
    progress=None,
) -> ManipulabilityMap:
    """Sample the workspace uniformly in q_mid +- dq and keep what passes the filter.

    Args:
        samples: Number of configurations drawn (> 0).
        box: A :class:`SamplingBox` or a preset name (``"wide"`` (6.4), ``"narrow"`` (6.3)).
        jacobian: ``"geometric"`` (6x7 J) or ``"augmented"`` (J_aug) for the measures.
        filter: Applied while sampling; None keeps everything.
        seed: Random seed; results do not depend on ``chunk`` or ``workers``.
        chunk: Samples per work item (rounded up to whole blocks of 4096).
        workers: Worker processes (default: all cores; 1 runs in this process).
        urdf: Robot URDF (default: the committed one).
        progress: Optional callable ``progress(done, total)``.
    """
    import time

    from .model import default_urdf_path

    samples = positive_int(samples, "samples")
    chunk = positive_int(chunk, "chunk")
    _check_jacobian(jacobian)
    if isinstance(box, str):
        if box not in PRESETS:
            raise InvalidInput("unknown sampling preset", field="preset", value=box, expected="wide or narrow")
        box = PRESETS[box]
    filt = filter or Filter()
    urdf = str(urdf or default_urdf_path())
    blocks_per_chunk = max(1, -(-chunk // BLOCK))
    nblocks = -(-samples // BLOCK)
    items = [
        (box, seed, b, min(b + blocks_per_chunk, nblocks), samples, jacobian, filt) for b in range(0, nblocks, blocks_per_chunk)
    ]
    workers = (os.cpu_count() or 1) if workers is None else positive_int(workers, "workers")
    t0 = time.perf_counter()
    parts: list[dict] = []
    done = 0
    if workers == 1 or len(items) == 1:
        _worker_init(urdf)
        it = map(_chunk, items)
        for part in it:
            parts.append(part)
            done = min(samples, done + blocks_per_chunk * BLOCK)
            if progress:
                progress(done, samples)
    else:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_worker_init, initargs=(urdf,)) as pool:
            for part in pool.imap(_chunk, items):
                parts.append(part)
                done = min(samples, done + blocks_per_chunk * BLOCK)
                if progress:
                    progress(done, samples)
    seconds = time.perf_counter() - t0
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return ManipulabilityMap(
        cat["q"],
        cat["position"],
        cat["rotation"],
        cat["mu1"],
        cat["mu2"],
        cat["mu3"],
        cat["sigma"],
        cat["index"],
        jacobian,
        samples,
        seconds,
        box,
        filt,
    )


# ------------------------------------------------------------------------ grids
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
        return {
            "grid_mean": self.mean,
            "grid_min": self.minimum,
            "grid_count": self.count,
            "grid_origin": self.origin,
            "grid_resolution": np.array(self.resolution),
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
    if np.prod(shape) > 5e8:
        raise InvalidInput(
            "grid too fine for the sampled volume",
            field="resolution",
            value=res,
            expected=f"fewer than 5e8 cells (got {np.prod(shape):.3g})",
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


# ------------------------------------------------------------------------ placement
@dataclass(frozen=True)
class PlacementRun:
    """One task placement: cone origin and rotation, and mu1 and |qdot| along the run (or why it failed)."""

    label: str
    origin: np.ndarray
    rotation: np.ndarray
    t: np.ndarray | None
    mu1: np.ndarray | None
    qdot_norm: np.ndarray | None
    reason: str | None = None

    @property
    def feasible(self) -> bool:
        return self.reason is None

    @property
    def mean_mu1(self) -> float:
        return float(np.mean(self.mu1)) if self.feasible else float("nan")

    @property
    def min_mu1(self) -> float:
        return float(np.min(self.mu1)) if self.feasible else float("nan")

    @property
    def mean_qdot(self) -> float:
        return float(np.mean(self.qdot_norm)) if self.feasible else float("nan")


def run_placement(robot: Robot, spec, origin, rotation, label: str = "", *, collision_check=None) -> PlacementRun:
    """Run ``spec`` with its cone moved to (origin, rotation); never raises for an infeasible placement."""
    from . import ik

    origin = finite_vector(origin, "origin", 3)
    rotation = check_rotation(rotation, "rotation")
    try:
        moved = spec.with_cone(origin=origin, rotation=rotation)
        task = moved.sample()
        q0 = ik.initial_configuration(robot, task).q
        res = ik.solve(robot, task, q0, ik.gains_from_task(spec))
        if collision_check is not None:
            reason = collision_check(res)
            if reason:
                return PlacementRun(label, origin, rotation, None, None, None, reason)
    except RobosculptError as exc:
        return PlacementRun(label, origin, rotation, None, None, None, f"{type(exc).__name__}: {exc}")
    return PlacementRun(label, origin, rotation, res.t, res.manipulability, np.linalg.norm(res.qdot, axis=1))


#: Test 2 of section 6.1.1 / figure 6.6: Task 1's cone moved up and away from the robot by this offset (m).
TEST2_OFFSET = np.array([-0.03, 0.0, 0.05])


def thesis_placement_pair(spec) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Test 1 (Task 1's placement) and Test 2 (moved by :data:`TEST2_OFFSET`, up and away from the base)."""
    c = spec.cone
    return [("Test 1", c.origin, c.rotation), ("Test 2", c.origin + TEST2_OFFSET, c.rotation)]


def compare_placements(robot: Robot, spec, placements, **kw) -> list[PlacementRun]:
    """Run the same task at each (label, origin, rotation) placement."""
    return [run_placement(robot, spec, o, R, label, **kw) for label, o, R in placements]


def search_placements(robot: Robot, spec, origins, rotations, **kw) -> list[PlacementRun]:
    """Every combination of cone origins and rotations, feasible ones ranked by (min mu1, mean mu1), best first.

    Infeasible placements come last, each with its reason.
    """
    runs = []
    for i, o in enumerate(origins):
        for j, R in enumerate(rotations):
            runs.append(run_placement(robot, spec, o, R, f"origin {i}, rotation {j}", **kw))
    ok = sorted([r for r in runs if r.feasible], key=lambda r: (r.min_mu1, r.mean_mu1), reverse=True)
    return ok + [r for r in runs if not r.feasible]


def save_map(path: str | Path, result: ManipulabilityMap, grid: Grid | None = None) -> None:
    from .io import save_npz

    arrays = result.arrays()
    if grid is not None:
        arrays.update(grid.arrays())
    save_npz(path, arrays)
