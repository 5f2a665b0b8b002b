"""One work item of a workspace map: draw blocks of samples, compute pose and Jacobian, filter, measure.

Two engines compute the same map (:data:`ENGINES`):

* ``kernel``: the robot's :class:`~robosculpt.model.chain.KinematicChain` in a numba kernel,
  and the batched one-sided Jacobi singular values (``measures_batch(method="jacobi")``);
  both release the GIL, so the default executor is threads of this process, writing straight
  into the map's arrays (nothing pickled, no worker to start);
* ``pinocchio``: Pinocchio's ``computeFrameJacobian`` one sample at a time and LAPACK's SVD:
  the reference, and the engine of a robot whose joints the chain does not describe. Its workers
  build the robot from its URDF text.

The random numbers of block b (``BLOCK`` samples) come from ``default_rng([seed, b])``, so the
samples and their order depend neither on the engine, the chunk size nor the number of workers.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..model.chain import KinematicChain
from ..model.measures import measures_batch
from ..model.robot import Robot

if TYPE_CHECKING:
    from .sampling import Filter, SamplingBox

__all__ = ["BLOCK", "ENGINES", "block_samples", "sample_chunk", "urdf_source", "worker_robot"]

#: Samples per block of random numbers.
BLOCK = 4096

#: The engines of a map (see the module's docstring).
ENGINES = ("kernel", "pinocchio")

#: (URDF text, tool frame, package folders): what a Pinocchio worker builds its robot from.
UrdfSource = tuple[str, str, tuple[str, ...]]
#: One work item: (source, box, seed, first block, end block, samples in the map, jacobian, space, filter, where
#: to write: the map's arrays or a handle to them, or None to send the kept rows back).
ChunkItem = tuple["KinematicChain | UrdfSource", "SamplingBox", int, int, int, int, str, str, "Filter", Any]


def block_samples(box: SamplingBox, seed: int, block: int) -> np.ndarray:
    """The ``BLOCK`` configurations of block ``block``: uniform in q_mid +- dq ((6.3), (6.4))."""
    rng = np.random.default_rng([seed, block])
    u = rng.random((BLOCK, box.q_mid.shape[0]))
    return box.q_mid + (2.0 * u - 1.0) * box.dq


def urdf_source(robot: Robot) -> UrdfSource:
    """What a ``pinocchio`` work item carries to rebuild ``robot`` in its worker."""
    return (robot.urdf_text or "", robot.tool_frame, robot.package_dirs)


_WORKER = threading.local()  # each thread its own robot: a Pinocchio Data is not shared


def worker_robot(urdf: str, tool_frame: str, package_dirs: tuple[str, ...]) -> Robot:
    """The robot of a worker process or thread (built once per URDF and tool frame: it keeps the last one)."""
    key = f"{tool_frame}\n{urdf}"
    if getattr(_WORKER, "key", None) != key:
        _WORKER.robot = Robot.from_urdf_string(urdf, tool_frame, source="<worker>", package_dirs=package_dirs)
        _WORKER.key = key
    robot: Robot = _WORKER.robot
    return robot


class _Pinocchio:
    """Pose and Jacobian of each sample by Pinocchio, one call each (the thread's own robot and Data)."""

    def __init__(self, source: UrdfSource) -> None:
        import pinocchio as pin

        self.robot = worker_robot(*source)
        self.frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self.jacobian = pin.computeFrameJacobian

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        robot = self.robot
        m, d, fid, n = robot.model, robot.data, robot.tool_id, q.shape[0]
        J = np.empty((n, 6, robot.nq))
        T = np.empty((n, 4, 4))
        rows = J.reshape(n, 6) if robot.nq == 1 else J  # a 1-joint Jacobian comes back as (6,)
        cfj, oMf, frame = self.jacobian, d.oMf, self.frame
        for i, qi in enumerate(q):  # the hot loop: one call and one copy each
            rows[i] = cfj(m, d, qi, fid, frame)
            T[i] = oMf[fid].homogeneous
        return T[:, :3, 3], T[:, :3, :3], J


def sample_chunk(args: ChunkItem) -> dict[str, np.ndarray] | int:
    """Sample blocks [b0, b1), compute, filter and measure them (runs in a worker or a thread).

    ``args`` = (source, box, seed, b0, b1, total, jacobian, space, filter, shared): ``source`` a
    :class:`KinematicChain` (the ``kernel`` engine) or a URDF source (``pinocchio``). With a
    ``shared`` handle (``.open(name)`` gives the map's array) the kept rows go to rows
    [b0 * BLOCK, + kept) and only their count comes back; without one, the kept arrays come back.
    """
    source, box, seed, b0, b1, total, jacobian, space, filt, shared = args
    first = b0 * BLOCK
    size = min((b1 - b0) * BLOCK, total - first)
    kernel = isinstance(source, KinematicChain)
    compute = source.kinematics if isinstance(source, KinematicChain) else _Pinocchio(source)
    method = "jacobi" if kernel else "lapack"
    names = (schema.Q, schema.POSITION, schema.ROTATION, schema.MU1, schema.MU2, schema.MU3, schema.SIGMA, schema.INDEX)
    if shared is None:
        out: dict[str, np.ndarray] = {}
    else:
        out = {name: shared.open(name)[first : first + size] for name in names}
    kept = 0
    parts: list[dict[str, np.ndarray]] = []
    for b in range(b0, b1):
        start = (b - b0) * BLOCK
        q = block_samples(box, seed, b)[: size - start]
        position, rotation, J = compute(q)
        keep = filt.mask(position, rotation) if filt.active else None
        if keep is not None:
            q, position, rotation, J = q[keep], position[keep], rotation[keep], J[keep]
        meas = measures_batch(J, jacobian, space, method)
        index = first + start + (np.flatnonzero(keep) if keep is not None else np.arange(q.shape[0]))
        rows = dict(zip(names, (q, position, rotation, meas.mu1, meas.mu2, meas.mu3, meas.sigma, index), strict=True))
        if shared is None:
            parts.append(rows)
        else:
            for name, value in rows.items():
                out[name][kept : kept + value.shape[0]] = value
        kept += q.shape[0]
    if shared is None:
        return {name: np.concatenate([p[name] for p in parts]) for name in names}
    return kept
