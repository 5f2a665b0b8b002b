"""The dexterous-workspace volume over a cavity: the positions reachable with every tool axis of a cone (issue 26).

A position counts when the tool can be there with **every** axis within the inclination bound phi_max of the
cavity's access direction (-z_s, into the cavity; the tool axis is the tool frame's z, as the task's R_d makes it).

* **Region**: the bounding box, in the cone's section frame (x_s, y_s, z_s), of the task's desired burr
  centres (the tool positions p_d of every sample), grown by ``margin`` on every side (:data:`MARGIN`, 10 mm).
* **Grid**: the box cut into ``ceil(edge / step)`` equal cells along each axis (:data:`STEP`, 5 mm: the cells
  are at most 5 mm a side), one position at each cell's centre; a dexterous position counts its cell's
  volume, so a box that is dexterous throughout gives exactly the box's volume (m^3). Task 1 and Task 2 of the
  thesis: 12 x 12 x 4 = 576 positions.
* **Axes**: -z_s itself and ``rings`` rings of ``per_ring`` axes at inclinations phi_max i / rings
  (:func:`~robosculpt.task.mesh.axis_search.candidate_axes`, odd rings turned by half a step): 2 rings of 8,
  17 axes, the outer ring on the bound itself.
* **Reachability**: a numerical IK on position and axis (5 equations, the roll about the axis and the
  prismatic joint free; every joint within its limits) by damped least squares on the 6xN geometric
  Jacobian, its angular rows projected off the tool axis (I - z z^T), a joint at a limit that the step would
  push out of it taken out of the step (its column zeroed, the step solved again). It starts from the run's
  configuration at the sample nearest to the position (the run samples the cavity) and stops when
  |p - p*| <= :data:`TOL_POSITION` and angle(z, a*) <= :data:`TOL_AXIS`; a pair not there after
  :data:`ITERATIONS` steps counts as unreachable. Every (position, axis) pair is solved at once on the
  batched numba kinematics (:class:`~robosculpt.model.chain.KinematicChain`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InvalidInput
from ...model.chain import KinematicChain
from ...model.robot import Robot

__all__ = ["DexterityGrid", "dexterous_volume", "grid_over", "cone_axes", "solve_position_axis", "STEP", "MARGIN"]

#: Largest edge (m) of a grid cell.
STEP = 0.005
#: How far (m) the region grows beyond the burr centres' bounding box on every side.
MARGIN = 0.010
#: Rings of axes beyond the access direction, and axes on each ring.
RINGS, PER_RING = 2, 8
#: Reached: the tool within TOL_POSITION (m) of the position and its axis within TOL_AXIS (rad) of the axis.
TOL_POSITION, TOL_AXIS = 1e-5, 1e-4
#: Largest number of IK steps of a pair; the damping (m or rad) of the least squares; the largest joint step (rad or m).
ITERATIONS, DAMPING, MAX_STEP = 40, 1e-3, 0.3


@dataclass(frozen=True)
class DexterityGrid:
    """The grid of a region: positions (P, 3) in the world (m), each cell's volume (m^3), cells per axis."""

    points: np.ndarray
    cell_volume: float
    shape: tuple[int, int, int]

    @property
    def box_volume(self) -> float:
        return float(self.cell_volume * np.prod(self.shape))


def grid_over(
    centres: np.ndarray, origin: np.ndarray, rotation: np.ndarray, step: float = STEP, margin: float = MARGIN
) -> DexterityGrid:
    """The cell-centred grid over the bounding box, in the frame (origin, rotation), of ``centres`` (N, 3), grown by ``margin``.

    Raises:
        InvalidInput: no centre, a step that is not positive, or a negative margin.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    if not centres.shape[0] or not np.isfinite(centres).all():
        raise InvalidInput("no finite burr centre to grid", field="task.p", value=centres.shape, expected="(N, 3) finite, N >= 1")
    if not (np.isfinite(step) and step > 0) or not (np.isfinite(margin) and margin >= 0):
        raise InvalidInput("bad grid", field="dexterous_volume", value=(step, margin), expected="step > 0 and margin >= 0 (m)")
    local = (centres - origin) @ rotation
    lo, hi = local.min(axis=0) - margin, local.max(axis=0) + margin
    edge = np.maximum(hi - lo, 1e-12)
    n = np.maximum(1, np.ceil(edge / step - 1e-9)).astype(int)
    h = edge / n
    axes = [lo[k] + h[k] * (np.arange(n[k]) + 0.5) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return DexterityGrid(origin + grid @ rotation.T, float(np.prod(h)), (int(n[0]), int(n[1]), int(n[2])))


def cone_axes(rotation: np.ndarray, max_inclination: float, rings: int = RINGS, per_ring: int = PER_RING) -> np.ndarray:
    """The sampled tool axes (1 + rings * per_ring, 3), world, unit: -z_s and the rings up to ``max_inclination`` (rad)."""
    from ...task.mesh.axis_search import AxisSearch, candidate_axes

    if not (np.isfinite(max_inclination) and 0 <= max_inclination < np.pi / 2):
        raise InvalidInput("bad inclination bound", field="max_inclination", value=max_inclination, expected="in [0, pi/2) rad")
    local, _ = candidate_axes(AxisSearch(max_inclination=float(max_inclination), rings=rings, per_ring=per_ring))
    return np.asarray(local @ np.asarray(rotation).T)


def solve_position_axis(
    chain: KinematicChain,
    lower: np.ndarray,
    upper: np.ndarray,
    q0: np.ndarray,
    positions: np.ndarray,
    axes: np.ndarray,
    iterations: int = ITERATIONS,
) -> tuple[np.ndarray, np.ndarray]:
    """Position-and-axis IK of M pairs at once (module docstring): (reached (M,) bool, q (M, nq)).

    Args:
        chain: The robot's kinematics.
        lower, upper: Joint limits (nq,), rad or m.
        q0: Starting configurations (M, nq), clipped into the limits.
        positions: Tool positions wanted (M, 3), m; axes: tool axes wanted (M, 3), unit.
        iterations: Largest number of steps.
    """
    q = np.clip(np.array(q0, dtype=float), lower, upper)
    reached = np.zeros(q.shape[0], dtype=bool)
    active = np.arange(q.shape[0])
    eye6 = DAMPING**2 * np.eye(6)
    for _ in range(iterations + 1):
        p, R, J = chain.kinematics(q[active])
        z = R[:, :, 2]
        ep = positions[active] - p
        cross = np.cross(z, axes[active])
        sin = np.linalg.norm(cross, axis=1)
        angle = np.arctan2(sin, np.einsum("ij,ij->i", z, axes[active]))
        done = (np.linalg.norm(ep, axis=1) <= TOL_POSITION) & (angle <= TOL_AXIS)
        reached[active[done]] = True
        keep = ~done
        active, q_a = active[keep], q[active[keep]]
        if not active.size:
            break
        z, J = z[keep], J[keep]
        ea = (cross * (angle / np.where(sin > 1e-300, sin, 1.0))[:, None])[keep]
        e = np.concatenate([ep[keep], ea], axis=1)[:, :, None]
        off_axis = np.eye(3)[None] - z[:, :, None] * z[:, None, :]
        Jf = np.concatenate([J[:, :3, :], off_axis @ J[:, 3:, :]], axis=1)
        at_lower, at_upper = q_a <= lower + 1e-12, q_a >= upper - 1e-12
        blocked = np.zeros(q_a.shape, dtype=bool)
        for _ in range(q_a.shape[1]):  # take out the joints the step would push out of their limits, then solve again
            Jt = np.transpose(Jf, (0, 2, 1))
            dq = (Jt @ np.linalg.solve(Jf @ Jt + eye6, e))[:, :, 0]
            out = ((at_lower & (dq < 0)) | (at_upper & (dq > 0))) & ~blocked
            if not out.any():
                break
            blocked |= out
            Jf = Jf * ~blocked[:, None, :]
        dq = np.where(blocked, 0.0, dq)
        dq *= np.minimum(1.0, MAX_STEP / np.maximum(np.abs(dq).max(axis=1, keepdims=True), 1e-300))
        q[active] = np.clip(q_a + dq, lower, upper)
    return reached, q


def dexterous_volume(
    robot: Robot,
    grid: DexterityGrid,
    axes: np.ndarray,
    seed_q: np.ndarray,
    seed_positions: np.ndarray,
    iterations: int = ITERATIONS,
) -> tuple[float, np.ndarray]:
    """The dexterous volume (m^3) of ``grid`` and which of its positions are dexterous (P,) bool.

    Args:
        robot: The robot (its kinematics and joint limits).
        grid: The positions (:func:`grid_over`).
        axes: The tool axes every position needs (K, 3), world (:func:`cone_axes`).
        seed_q: Configurations to start from (S, nq), e.g. the run's; seed_positions: their tool positions (S, 3), m.
        iterations: Largest number of IK steps.

    Raises:
        InvalidInput: the robot's joints are not all revolute or prismatic on one axis, or no seed.
    """
    chain = KinematicChain.of(robot)
    if chain is None:
        raise InvalidInput("the dexterous volume needs one-axis joints", field="robot", value=robot.source)
    seed_q, seed_positions = np.atleast_2d(seed_q), np.atleast_2d(seed_positions)
    if not seed_q.shape[0] or seed_q.shape[0] != seed_positions.shape[0]:
        raise InvalidInput("no seed", field="seed_q", value=seed_q.shape, expected="one configuration per seed position")
    from scipy.spatial import cKDTree

    nearest = cKDTree(seed_positions).query(grid.points)[1]
    k = axes.shape[0]
    q0 = np.repeat(seed_q[nearest], k, axis=0)
    targets = np.repeat(grid.points, k, axis=0)
    wanted = np.tile(axes, (grid.points.shape[0], 1))
    reached, _ = solve_position_axis(chain, robot.limits.lower, robot.limits.upper, q0, targets, wanted, iterations)
    dexterous: np.ndarray = np.asarray(reached.reshape(-1, k).all(axis=1))
    return float(dexterous.sum() * grid.cell_volume), dexterous
