"""Placements on an executor (``robosculpt placement --scheduler``): one task at many cavity poses, one per worker item.

The same runs as :func:`robosculpt.analysis.run_placement`, mapped over an
:class:`~robosculpt.analysis.executor.Executor` (a Dask cluster): each item carries the
robot's URDF text and the task spec, and the worker rebuilds the robot in memory.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec
from .executor import Executor
from .map_chunk import worker_robot
from .placement import PlacementRun, run_placement

__all__ = ["map_placements", "rank_placements"]


def _one(item: tuple[Any, ...]) -> PlacementRun:
    init, spec, label, origin, rotation, check = item
    robot = worker_robot(*init)
    collision_check = None
    if check:
        from .collisions import collision_violation

        def collision_check(result: Any) -> str | None:
            return collision_violation(robot, result)

    return run_placement(robot, spec, origin, rotation, label, collision_check=collision_check)


def map_placements(
    robot: Robot,
    spec: AnyTaskSpec,
    placements: Iterable[tuple[str, Any, Any]],
    executor: Executor,
    *,
    check_collisions: bool = False,
) -> list[PlacementRun]:
    """Run ``spec`` at each (label, origin, rotation) on ``executor``; the runs in the placements' order."""
    init = (robot.urdf_text or "", robot.tool_frame, robot.package_dirs)
    items = [(init, spec, label, np.asarray(o, float), np.asarray(R, float), check_collisions) for label, o, R in placements]
    runs: dict[int, PlacementRun] = dict(executor.map_unordered(_one, items))
    return [runs[i] for i in range(len(items))]


def rank_placements(runs: list[PlacementRun]) -> list[PlacementRun]:
    """Feasible runs by (min mu1, mean mu1), best first, then the infeasible ones (as ``search_placements``)."""
    ok = sorted([r for r in runs if r.feasible], key=lambda r: (r.min_mu1, r.mean_mu1), reverse=True)
    return ok + [r for r in runs if not r.feasible]
