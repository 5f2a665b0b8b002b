"""Safety against manipulability on Tasks 1 and 2: the smallest clearance sphere that holds 5 mm against the constrained IK.

For Task 1 and Task 2 at 100 Hz with K = 20: the thesis formulation (RK4 'accurate' integrator) at the
default clearance margin c_cl = 5 mm; then the smallest c_cl (the one knob the thesis leaves) whose run keeps
the arm 5 mm from the head, found by bisection to ``TOLERANCE``; and the constrained formulation (rows axis,
clearance inequality, collision dampers) at the default c_cl. Prints, per run: the minimum arm-head distance
(collision report at every sample), the minimum mu1, the tracking errors and the step time; then the constrained
formulation's advantage in min mu1 over that smallest sphere.

The bisection takes the arm-head distance to grow with c_cl (the sphere pushes frame 6, and the arm with it,
away from the patient); each probe is printed, so a non-monotone stretch would show.

    python scripts/bench_safety.py
"""

from __future__ import annotations

import numpy as np

from robosculpt import ik
from robosculpt.analysis import collision_report
from robosculpt.model import Robot
from robosculpt.task import TaskSpec, load_spec

#: The safety margin to hold (m), the bisection's bracket for c_cl (m) and its tolerance (m).
MARGIN = 0.005
BRACKET = (0.005, 0.020)
TOLERANCE = 1e-5
RATE, GAIN = 100.0, 20.0


def head_distance(robot: Robot, run: ik.IKResult) -> float:
    """The run's minimum arm-head distance (m), the collision report at every sample; -inf for a run that stopped."""
    if run.failure is not None:
        return -np.inf
    return float(np.min(collision_report(robot, run, stride=1).min_distance["arm_head"]))


def line(label: str, robot: Robot, run: ik.IKResult, head: float) -> None:
    axis = float(run.extras["err_axis"].max()) if "err_axis" in run.extras else float("nan")
    stop = "" if run.failure is None else f"  STOPPED: {run.failure.message}"
    print(
        f"  {label:38s} arm-head {head * 1e3:7.3f} mm  min mu1 {run.manipulability.min():.4e}  "
        f"|e_p| {run.max_errors()[0]:.2e} m  axis {axis:.2e} rad  step {run.step_time * 1e6:6.1f} us{stop}"
    )


def thesis(robot: Robot, spec: TaskSpec, c_cl: float) -> tuple[ik.IKResult, float]:
    """The thesis run (RK4) with clearance margin ``c_cl`` (m) and its minimum arm-head distance (m)."""
    run = ik.run_spec(robot, spec.with_cone(clearance_margin=c_cl), integrator="accurate", gains=ik.Gains.uniform(GAIN)).result
    return run, head_distance(robot, run)


def smallest_sphere(robot: Robot, spec: TaskSpec) -> tuple[float, ik.IKResult, float]:
    """(c_cl, its run, its arm-head distance): the smallest c_cl in :data:`BRACKET` whose run holds :data:`MARGIN`,
    to :data:`TOLERANCE` (the upper end of the last bracket: that run holds, c_cl - TOLERANCE's does not)."""
    lo, hi = BRACKET
    best = thesis(robot, spec, hi)
    line(f"thesis (RK4), c_cl = {hi * 1e3:6.3f} mm", robot, *best)
    if best[1] < MARGIN:
        raise SystemExit(f"c_cl = {hi * 1e3:g} mm does not hold {MARGIN * 1e3:g} mm: widen BRACKET")
    while hi - lo > TOLERANCE:
        mid = 0.5 * (lo + hi)
        probe = thesis(robot, spec, mid)
        line(f"thesis (RK4), c_cl = {mid * 1e3:6.3f} mm", robot, *probe)
        if probe[1] >= MARGIN:
            hi, best = mid, probe
        else:
            lo = mid
    return hi, best[0], best[1]


def main() -> None:
    robot = Robot.default()
    for name in ("task1", "task2"):
        spec = load_spec(name).with_rate(RATE)
        assert isinstance(spec, TaskSpec)
        print(f"{name} at {RATE:g} Hz, K = {GAIN:g}")
        default = thesis(robot, spec, spec.cone.clearance_margin)
        line(f"thesis (RK4), c_cl = {spec.cone.clearance_margin * 1e3:g} mm (default)", robot, *default)
        print(f"  bisection on c_cl in [{BRACKET[0] * 1e3:g}, {BRACKET[1] * 1e3:g}] mm to {TOLERANCE * 1e3:g} mm:")
        c_cl, sphere, sphere_head = smallest_sphere(robot, spec)
        settings = ik.ConstrainedSettings(rows="axis", clearance="inequality")
        run = ik.run_spec(robot, spec, formulation="constrained", constrained=settings, gains=ik.Gains.uniform(GAIN)).result
        line("constrained, axis, inequality", robot, run, head_distance(robot, run))
        mu_sphere, mu_run = float(sphere.manipulability.min()), float(run.manipulability.min())
        print(
            f"  smallest sphere holding {MARGIN * 1e3:g} mm: c_cl = {c_cl * 1e3:.2f} mm (arm-head {sphere_head * 1e3:.3f} mm, "
            f"min mu1 {mu_sphere:.4e}); constrained min mu1 {mu_run:.4e}: {100 * (mu_run / mu_sphere - 1):+.1f} %"
        )


if __name__ == "__main__":
    main()
