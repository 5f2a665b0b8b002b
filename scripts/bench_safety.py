"""Safety against manipulability on Tasks 1 and 2: the bigger clearance sphere against the constrained IK.

For Task 1 and Task 2 at 100 Hz: the thesis formulation (RK4 'accurate' integrator) with the clearance
margin c_cl raised until the arm keeps 5 mm from the head (the one knob the thesis leaves), and the
constrained formulation (rows axis, clearance inequality, collision dampers) with the default c_cl,
with K = 20. Prints, per run: the minimum arm-head distance (collision report at every sample), the
minimum mu1, the tracking errors, and the step time.

    python scripts/bench_safety.py
"""

from __future__ import annotations

import numpy as np

from robosculpt import ik
from robosculpt.analysis import collision_report
from robosculpt.model import Robot
from robosculpt.task import load_spec

MARGINS = (0.005, 0.008, 0.010, 0.012, 0.014, 0.015)


def line(label: str, robot: Robot, run: ik.IKResult) -> float:
    rep = collision_report(robot, run, stride=1)
    head = float(np.min(rep.min_distance["arm_head"]))
    axis = float(run.extras["err_axis"].max()) if run.extras else float("nan")
    print(
        f"  {label:34s} arm-head {head * 1e3:7.2f} mm  min mu1 {run.manipulability.min():.3e}  "
        f"|e_p| {run.max_errors()[0]:.2e} m  axis {axis:.2e} rad  step {run.step_time * 1e6:6.1f} us"
    )
    return head


def main() -> None:
    robot = Robot.default()
    gains = ik.Gains.uniform(20.0)
    for name in ("task1", "task2"):
        spec = load_spec(name).with_rate(100.0)
        print(f"{name} at 100 Hz, K = 20")
        for c_cl in MARGINS:
            moved = spec.with_cone(clearance_margin=c_cl)
            run = ik.run_spec(robot, moved, integrator="accurate", gains=gains).result
            if line(f"thesis (RK4), c_cl = {c_cl * 1e3:4.1f} mm", robot, run) >= 0.005:
                break
        settings = ik.ConstrainedSettings(rows="axis", clearance="inequality")
        run = ik.run_spec(robot, spec, formulation="constrained", constrained=settings, gains=gains).result
        line("constrained, axis, inequality", robot, run)


if __name__ == "__main__":
    main()
