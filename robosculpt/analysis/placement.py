"""Task placement (section 6.1.1, figure 6.6, thesis 7.2): run one task at several cavity poses.

Each placement moves the task's cone, samples it, finds the initial configuration and
runs the IK; an infeasible placement is kept with its reason, never raised. :func:`map_placements`
runs the same on an :class:`~robosculpt.analysis.executor.Executor` (``robosculpt placement
--scheduler``, a Dask cluster): each item carries the robot's URDF text and the task spec, and the
worker rebuilds the robot in memory.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .. import schema
from .._validate import finite_vector
from ..errors import RobosculptError
from ..ik.initial import initial_configuration
from ..ik.integrators import solve
from ..ik.result import IKResult
from ..ik.settings import gains_from_task
from ..model.robot import Robot
from ..model.rotations import check_rotation
from ..task.arrays import AnyTaskSpec

if TYPE_CHECKING:
    from .executor import Executor

__all__ = [
    "PlacementRun",
    "run_placement",
    "compare_placements",
    "search_placements",
    "thesis_placement_pair",
    "placement_arrays",
    "TEST2_OFFSET",
    "CollisionCheck",
    "map_placements",
    "rank_placements",
]

#: ``check(result)``: None for a safe run, else why it is rejected.
CollisionCheck = Callable[[IKResult], str | None]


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
        return float(np.mean(self.mu1)) if self.mu1 is not None else float("nan")

    @property
    def min_mu1(self) -> float:
        return float(np.min(self.mu1)) if self.mu1 is not None else float("nan")

    @property
    def mean_qdot(self) -> float:
        return float(np.mean(self.qdot_norm)) if self.qdot_norm is not None else float("nan")


def run_placement(
    robot: Robot,
    spec: AnyTaskSpec,
    origin: ArrayLike,
    rotation: ArrayLike,
    label: str = "",
    *,
    collision_check: CollisionCheck | None = None,
) -> PlacementRun:
    """Run ``spec`` with its cone moved to (origin, rotation); never raises for an infeasible placement.

    ``collision_check(result)`` returns None for a safe run, else the reason to reject it.
    """
    origin = finite_vector(origin, "origin", 3)
    rotation = check_rotation(rotation, "rotation")
    try:
        moved = spec.with_cone(origin=origin, rotation=rotation).for_robot(robot)
        task = moved.sample()
        q0 = initial_configuration(robot, task).q
        res = solve(robot, task, q0, gains_from_task(spec))
        if collision_check is not None:
            reason = collision_check(res)
            if reason:
                return PlacementRun(label, origin, rotation, None, None, None, reason)
    except RobosculptError as exc:
        return PlacementRun(label, origin, rotation, None, None, None, f"{type(exc).__name__}: {exc}")
    return PlacementRun(label, origin, rotation, res.t, res.manipulability, np.linalg.norm(res.qdot, axis=1))


#: Test 2 of section 6.1.1 / figure 6.6: Task 1's cone moved up and away from the robot by this offset (m).
TEST2_OFFSET = np.array([-0.03, 0.0, 0.05])


def thesis_placement_pair(spec: AnyTaskSpec) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Test 1 (Task 1's placement) and Test 2 (moved by :data:`TEST2_OFFSET`, up and away from the base)."""
    c = spec.cone
    return [("Test 1", c.origin, c.rotation), ("Test 2", c.origin + TEST2_OFFSET, c.rotation)]


def compare_placements(
    robot: Robot,
    spec: AnyTaskSpec,
    placements: Iterable[tuple[str, ArrayLike, ArrayLike]],
    *,
    collision_check: CollisionCheck | None = None,
) -> list[PlacementRun]:
    """Run the same task at each (label, origin, rotation) placement."""
    return [run_placement(robot, spec, o, R, label, collision_check=collision_check) for label, o, R in placements]


def search_placements(
    robot: Robot,
    spec: AnyTaskSpec,
    origins: Iterable[ArrayLike],
    rotations: Iterable[ArrayLike],
    *,
    collision_check: CollisionCheck | None = None,
) -> list[PlacementRun]:
    """Every combination of cone origins and rotations, feasible ones ranked by (min mu1, mean mu1), best first.

    Infeasible placements come last, each with its reason.
    """
    rotations = list(rotations)
    runs = []
    for i, o in enumerate(origins):
        for j, R in enumerate(rotations):
            runs.append(run_placement(robot, spec, o, R, f"origin {i}, rotation {j}", collision_check=collision_check))
    return rank_placements(runs)


def rank_placements(runs: list[PlacementRun]) -> list[PlacementRun]:
    """Feasible runs by (min mu1, mean mu1), best first, then the infeasible ones in their order."""
    ok = sorted([r for r in runs if r.feasible], key=lambda r: (r.min_mu1, r.mean_mu1), reverse=True)
    return ok + [r for r in runs if not r.feasible]


#: A placement work item: (URDF source, spec, label, origin (3,), rotation (3, 3), check collisions).
PlacementItem = tuple[tuple[str, str, tuple[str, ...]], AnyTaskSpec, str, np.ndarray, np.ndarray, bool]


def _one(item: PlacementItem) -> PlacementRun:
    from .map_chunk import worker_robot

    init, spec, label, origin, rotation, check = item
    robot = worker_robot(*init)
    collision_check = None
    if check:
        from .collisions import collision_violation

        def collision_check(result: IKResult) -> str | None:
            return collision_violation(robot, result)

    return run_placement(robot, spec, origin, rotation, label, collision_check=collision_check)


def map_placements(
    robot: Robot,
    spec: AnyTaskSpec,
    placements: Iterable[tuple[str, ArrayLike, ArrayLike]],
    executor: Executor,
    *,
    check_collisions: bool = False,
) -> list[PlacementRun]:
    """Run ``spec`` at each (label, origin, rotation) on ``executor``; the runs in the placements' order."""
    init = (robot.urdf_text or "", robot.tool_frame, robot.package_dirs)
    items = [(init, spec, label, np.asarray(o, float), np.asarray(R, float), check_collisions) for label, o, R in placements]
    runs: dict[int, PlacementRun] = dict(executor.map_unordered(_one, items))
    return [runs[i] for i in range(len(items))]


def placement_arrays(runs: list[PlacementRun]) -> dict[str, np.ndarray]:
    """The ``placement`` result file: per placement its origin, and t, mu1, |qdot| when feasible."""
    arrays: dict[str, np.ndarray] = {}
    for i, r in enumerate(runs):
        arrays[schema.placement_array("origin", i)] = r.origin
        if r.t is not None and r.mu1 is not None and r.qdot_norm is not None:
            arrays[schema.placement_array("t", i)] = r.t
            arrays[schema.placement_array("mu1", i)] = r.mu1
            arrays[schema.placement_array("qdot_norm", i)] = r.qdot_norm
    arrays[schema.LABELS] = np.array([r.label for r in runs])
    arrays[schema.KIND] = np.array(schema.PLACEMENT.kind)
    return arrays
