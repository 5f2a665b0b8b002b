"""Task placement (section 6.1.1, figure 6.6, thesis 7.2): run one task at several cavity poses.

Each placement moves the task's cone, samples it, finds the initial configuration and
runs the IK; an infeasible placement is kept with its reason, never raised.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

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

__all__ = [
    "PlacementRun",
    "run_placement",
    "compare_placements",
    "search_placements",
    "thesis_placement_pair",
    "placement_arrays",
    "TEST2_OFFSET",
    "CollisionCheck",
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
    origin: Any,
    rotation: Any,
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
    robot: Robot, spec: AnyTaskSpec, placements: Iterable[tuple[str, Any, Any]], **kw: Any
) -> list[PlacementRun]:
    """Run the same task at each (label, origin, rotation) placement."""
    return [run_placement(robot, spec, o, R, label, **kw) for label, o, R in placements]


def search_placements(robot: Robot, spec: AnyTaskSpec, origins: Any, rotations: Any, **kw: Any) -> list[PlacementRun]:
    """Every combination of cone origins and rotations, feasible ones ranked by (min mu1, mean mu1), best first.

    Infeasible placements come last, each with its reason.
    """
    runs = []
    for i, o in enumerate(origins):
        for j, R in enumerate(rotations):
            runs.append(run_placement(robot, spec, o, R, f"origin {i}, rotation {j}", **kw))
    ok = sorted([r for r in runs if r.feasible], key=lambda r: (r.min_mu1, r.mean_mu1), reverse=True)
    return ok + [r for r in runs if not r.feasible]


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
