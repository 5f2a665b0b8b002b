"""Distance evaluation cost: all pair groups (arm-head, arm-table, self) per configuration, along Task 1.

Usage: python scripts/bench_collisions.py
"""

from __future__ import annotations

from _bench import median_time

from robosculpt import ik
from robosculpt.analysis import CollisionScene, PatientModel, collision_report
from robosculpt.model import Robot
from robosculpt.task import load_spec
from robosculpt.view import collision_text


def main() -> None:
    robot = Robot.default()
    spec = load_spec("task1")
    res = ik.solve(robot, spec.sample())
    patient = PatientModel.for_cone(spec.cone, {"table": True})
    scene = CollisionScene(robot, patient)
    qs = res.q[::50]
    it = iter(range(10**9))

    def one():
        scene.distances_unchecked(qs[next(it) % len(qs)])

    t = median_time(one, 2000)
    print(
        f"{len(scene.pairs)} pairs (arm-head {scene.groups['arm_head'].size}, arm-table "
        f"{scene.groups['arm_table'].size}, self {scene.groups['self'].size}): median {t * 1e6:.1f} us per "
        f"configuration (pin.computeDistances and the read-back)"
    )
    rep = collision_report(robot, res, stride=1)
    print(
        f"Task 1 at every sample ({rep.t.size} configurations, report included): "
        f"{rep.seconds_per_config * 1e6:.1f} us per configuration"
    )
    print(collision_text(rep))


if __name__ == "__main__":
    main()
