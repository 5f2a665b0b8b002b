"""Time per IK step on Task 1, against Pink in the same run: the thesis's step, and the constrained one.

robosculpt: median over the 48,000 steps of the whole task (each step timed),
and the whole loop divided by the steps. Pink (pin-pink): the same loop written
with a FrameTask on ``tool`` plus a task holding q7 at q7_d, one ``solve_ik``
(daqp) per step, over the first PINK_STEPS steps of the task (Pink is too slow
to run all 48,000 steps in a short benchmark; its per-step time does not
depend on the sample).

The constrained step (issue 25): the run's step (robosculpt.ik.solve_constrained: the compiled loop of
robosculpt.ik.qp.batch, each step timed in the kernel) over every sample of Task 1 at 800 Hz (rows axis,
clearance inequality, K = 20), with and without the collision dampers, with the run's safety figures; then one
step called from Python (robosculpt.ik.qp.step.ConstrainedStep) against the Python step kept as the reference
(robosculpt.ik.qp.reference.PythonStep), medians of every step timed; and mink's collision-avoiding step in
the same run (scripts/_bench_peers.py: FrameTask, limits and CollisionAvoidanceLimit against the head, daqp);
``--constrained-only`` runs just that part.

Usage: pip install -e '.[bench]'; python scripts/bench_ik.py [--constrained-only]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from robosculpt import ik
from robosculpt.model import Robot
from robosculpt.task import load_spec

PINK_STEPS = 3000
sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/_bench_peers.py


def pink_loop(robot: Robot, task, q0: np.ndarray, steps: int) -> tuple[float, float]:
    """Median step time (s) and max position error of the Pink loop."""
    import pink
    from pink.tasks import FrameTask, Task

    class PrismaticTask(Task):
        """q7 - q7_d = 0 with Jacobian e_7^T."""

        def __init__(self) -> None:
            super().__init__(cost=1.0)
            self.target = 0.0

        def compute_error(self, configuration):
            return np.array([configuration.q[6] - self.target])

        def compute_jacobian(self, configuration):
            J = np.zeros((1, 7))
            J[0, 6] = 1.0
            return J

        def __repr__(self) -> str:
            return "PrismaticTask()"

    configuration = pink.Configuration(robot.model, robot.data, q0.copy())
    frame = FrameTask("tool", position_cost=1.0, orientation_cost=1.0)
    prism = PrismaticTask()
    dt = task.dt
    times = np.empty(steps)
    err = 0.0
    for k in range(steps):
        t0 = time.perf_counter()
        frame.set_target(pin.SE3(task.R[k + 1], task.p[k + 1]))
        prism.target = task.q7[k + 1]
        v = pink.solve_ik(configuration, [frame, prism], dt, solver="daqp", safety_break=False)
        configuration.integrate_inplace(v, dt)
        times[k] = time.perf_counter() - t0
        T = configuration.get_transform_frame_to_world("tool")
        err = max(err, float(np.linalg.norm(T.translation - task.p[k + 1])))
    return float(np.median(times)), err


def pink_axis_loop(robot: Robot, task, q0: np.ndarray, steps: int) -> float:
    """Median step time (s) of Pink with the constrained run's rows: position and tool axis (the spin free),
    with Pink's configuration and velocity limits (its defaults), no collision barrier."""
    import pink
    from pink.tasks import FrameTask

    configuration = pink.Configuration(robot.model, robot.data, q0.copy())
    frame = FrameTask("tool", position_cost=1.0, orientation_cost=[1.0, 1.0, 0.0])
    times = np.empty(steps)
    for k in range(steps):
        t0 = time.perf_counter()
        frame.set_target(pin.SE3(task.R[k + 1], task.p[k + 1]))
        v = pink.solve_ik(configuration, [frame], task.dt, solver="daqp", safety_break=False)
        configuration.integrate_inplace(v, task.dt)
        times[k] = time.perf_counter() - t0
    return float(np.median(times))


def constrained(robot: Robot) -> tuple[float, float, object]:
    """Median constrained step (s) on Task 1 (rows axis, clearance inequality, collision dampers), and without dampers."""
    task = load_spec("task1").sample()
    full = ik.ConstrainedSettings(rows="axis", clearance="inequality")
    run = ik.solve_constrained(robot, task, None, ik.Gains.uniform(20.0), full, on_failure="return")
    bare = ik.ConstrainedSettings(rows="axis", clearance="inequality", collisions=False)
    no_dampers = ik.solve_constrained(robot, task, run.q[0], ik.Gains.uniform(20.0), bare, on_failure="return")
    return run.step_time, no_dampers.step_time, run


def step_medians(robot: Robot) -> dict[tuple[str, bool], float]:
    """Median step (s) of the compiled and the Python step over every sample of Task 1, with and without dampers."""
    from robosculpt.ik.qp.reference import PythonStep
    from robosculpt.ik.qp.step import ConstrainedStep
    from robosculpt.ik.qp.stepper import desired_at
    from robosculpt.task import PatientModel

    task = load_spec("task1").sample()
    gains = ik.Gains.uniform(20.0)
    out = {}
    for dampers in (True, False):
        settings = ik.ConstrainedSettings(rows="axis", clearance="inequality", collisions=dampers)
        q0 = ik.qp.constrained_initial(robot, task, settings, gains)
        patient = PatientModel.for_cone(task.cone, task.spec.patient) if dampers else None
        desired = [desired_at(task, k * task.dt) for k in range(task.n)]
        for name, cls in (("compiled", ConstrainedStep), ("python", PythonStep)):
            step = cls(robot, task.cone, patient, gains, settings, q0)
            step.step(q0, task.dt, 0.0, desired[0])  # warm-up (JIT cache)
            step = cls(robot, task.cone, patient, gains, settings, q0)
            q, times = q0.copy(), np.empty(task.n)
            for k in range(task.n):
                t0 = time.perf_counter()
                o = step.step(q, task.dt, k * task.dt, desired[k])
                times[k] = time.perf_counter() - t0
                q = q + o.qdot * task.dt
            out[name, dampers] = float(np.median(times))
    return out


def run_medians(robot: Robot) -> dict[bool, tuple[float, ik.IKResult]]:
    """Per dampers on/off: the median step (s) of the whole run (the compiled loop, each step timed in the kernel),
    median of three runs, and the last run."""
    task = load_spec("task1").sample()
    gains = ik.Gains.uniform(20.0)
    out = {}
    for dampers in (True, False):
        settings = ik.ConstrainedSettings(rows="axis", clearance="inequality", collisions=dampers)
        q0 = ik.qp.constrained_initial(robot, task, settings, gains)
        runs = [ik.solve_constrained(robot, task, q0, gains, settings, on_failure="return") for _ in range(4)][1:]
        out[dampers] = (float(np.median([r.step_time for r in runs])), runs[-1])
    return out


def report_steps(robot: Robot) -> None:
    runs = run_medians(robot)
    print("Task 1, constrained run (rows axis, clearance inequality, joint limits, K = 20), 48,001 steps at 800 Hz:")
    print("  the run's step (the compiled loop; every step timed in the kernel, median; median of 3 runs)")
    for dampers, goal in ((True, 30.0), (False, 15.0)):
        step, r = runs[dampers]
        label = "with collision dampers" if dampers else "no dampers           "
        arm_head = r.extras["min_distance_arm_head"].min() * 1e3
        print(
            f"  {label}: {step * 1e6:8.2f} us (goal <= {goal:g} us)   tip <= {r.err_pos_norm.max():.2e} m, "
            f"axis <= {r.extras['err_axis'].max():.2e} rad, min mu1 {r.manipulability.min():.4e}"
            + (f", min arm-head {arm_head:.3f} mm" if dampers else "")
        )
    m = step_medians(robot)
    print("  one step called from Python (ConstrainedStep.step, each timed by perf_counter, median)")
    for dampers in (True, False):
        label = "with collision dampers" if dampers else "no dampers           "
        c, p = m["compiled", dampers], m["python", dampers]
        print(f"  {label}: compiled {c * 1e6:8.2f} us   python (reference) {p * 1e6:8.2f} us   speed-up {p / c:.2f}x")
    try:
        from _bench_peers import mink_collision_step
    except ImportError:
        print("  mink not installed (pip install -e '.[bench]'): no ratio")
        return
    task = load_spec("task1").sample()
    mink_step, mink_min, pairs = mink_collision_step(robot, task, 3000)
    print(
        f"  mink, collision avoidance ({pairs} pairs), first 3000 steps: {mink_step * 1e6:8.2f} us "
        f"(min arm-head {mink_min * 1e3:.2f} mm); mink / the run's step with dampers {mink_step / runs[True][0]:.2f}x, "
        f"/ one step from Python {mink_step / m['compiled', True]:.2f}x"
    )


def main() -> None:
    robot = Robot.default()
    if "--constrained-only" in sys.argv:
        report_steps(robot)
        return
    report_steps(robot)
    task = load_spec("task1").sample()
    q0 = ik.initial_configuration(robot, task).q
    ik.solve(robot, task, q0)  # warm-up (JIT cache, page faults)
    runs = [ik.solve(robot, task, q0, time_steps=True) for _ in range(3)]
    step = float(np.median([r.step_time for r in runs]))
    loops = [ik.solve(robot, task, q0) for _ in range(3)]
    loop = float(np.median([r.total_time / (task.n) for r in loops]))
    print(f"Task 1: {task.n - 1} steps at {task.spec.rate:g} Hz, K = 1")
    print(f"  robosculpt thesis step, median of every step timed   {step * 1e6:8.2f} us")
    print(
        f"  robosculpt thesis step, whole loop / steps (median)   {loop * 1e6:8.2f} us "
        f"({np.median([r.total_time for r in loops]):.3f} s for the task)"
    )
    print(f"  max position error {runs[0].max_errors()[0]:.2e} m")
    try:
        import pink  # noqa: F401
    except ImportError:
        print("  Pink not installed (pip install -e '.[bench]'): no ratio; mink: not measured here")
        return
    pink_step, pink_err = pink_loop(robot, task, q0, PINK_STEPS)
    print(
        f"  Pink (FrameTask + q7 task, daqp), median over {PINK_STEPS} steps {pink_step * 1e6:8.2f} us "
        f"(max position error {pink_err:.2e} m)"
    )
    print(f"  ratio Pink / robosculpt: {pink_step / step:.1f}x (per-step medians, same run)")
    c_step, c_bare, c_run = constrained(robot)
    axis_step = pink_axis_loop(robot, task, q0, PINK_STEPS)
    print("Task 1, constrained (rows axis, clearance inequality, joint limits), 48,001 steps at 800 Hz, K = 20")
    print(f"  robosculpt constrained step with collision dampers, median   {c_step * 1e6:8.2f} us")
    print(f"  robosculpt constrained step without collision dampers        {c_bare * 1e6:8.2f} us")
    print(f"  Pink, same rows, configuration + velocity limits, no barrier {axis_step * 1e6:8.2f} us")
    print(f"  ratio Pink (no barrier) / robosculpt (with dampers): {axis_step / c_step:.2f}x")
    print(f"  min arm-head distance {c_run.extras['min_distance_arm_head'].min() * 1e3:.2f} mm (lower bound)")


if __name__ == "__main__":
    main()
