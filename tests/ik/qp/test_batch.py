"""The constrained run's compiled loop (robosculpt.ik.qp.batch): one kernel call against a call a step, against
the run on Pinocchio's kinematics and with a constraint of Python's own, and its clock against perf_counter."""

import time

import numpy as np
import pytest

from robosculpt import ik
from robosculpt.ik.loop import integrate
from robosculpt.ik.qp.batch import _now
from robosculpt.ik.qp.constraints import Constraint, StepContext
from robosculpt.ik.qp.stepper import QPStepper
from robosculpt.model import Robot
from robosculpt.task import PatientModel, load_spec

SAFE = ik.ConstrainedSettings(rows="axis", clearance="inequality")
GAINS = ik.Gains.uniform(20.0)


@pytest.fixture(scope="module")
def piece():
    """Task 1 at 200 Hz, the first 1.5 s (300 samples): the dampers and the sphere's row bind on it."""
    task = load_spec("task1").with_rate(200.0).sample()
    return task, ik.qp.constrained_initial(Robot.default(), task, SAFE, GAINS)


def _stepper(robot, task, q0, **kw):
    patient = PatientModel.for_cone(task.cone, task.spec.patient)
    return QPStepper(robot, task.cone, patient, GAINS, SAFE, q0, task.dt, task, cap=300, **kw)


def _arrays(stepper, k):
    b = stepper.buf
    return b.Q[: k + 1], b.QD[: k + 1], b.E[: k + 1], {n: v[: k + 1] for n, v in b.extras.items()}


def test_the_kernels_clock_is_perf_counters():
    ts = np.zeros(2, dtype=np.int64)
    for _ in range(100):
        t0 = time.perf_counter()
        t = _now(ts)
        t1 = time.perf_counter()
        assert t0 <= t <= t1


def test_one_call_is_a_call_a_step(robot, piece):
    """The loop's state carried from call to call: steps in one call, in calls of 7 and one by one are the same
    run (the same kernel on the same numbers: equal by construction, unless a call loses state)."""
    task, q0 = piece
    runs = []
    for chunk in (300, 7, 1):
        s = _stepper(robot, task, q0)
        k, status = 0, 0
        while k < 299 and not status:
            k, status = s.run(k, min(k + chunk, 299))
            k += 1
        runs.append(_arrays(s, 298))
    for other in runs[1:]:
        for a, b in zip(runs[0][:3], other[:3], strict=True):
            assert np.array_equal(a, b)
        for name, v in runs[0][3].items():
            assert np.array_equal(v, other[3][name]), name
    assert runs[0][3]["active"].any() and np.isfinite(runs[0][3]["min_distance_arm_head"]).all()


class FarWall(Constraint):
    """A plane the tool never comes near (1 m ahead along x): a row of Python's own that never binds."""

    name = "joint_position"

    def rows(self, ctx: StepContext):
        r = ctx.robot
        joint = r.model.frames[r.tool_id].parentJoint
        u = np.array([1.0, 0.0, 0.0])
        return (u @ ctx.point_jacobian(joint, r.fk(ctx.q)[:3, 3]))[None], np.array([1.0 / ctx.dt]), [self.name]


def test_the_run_with_pinocchio_or_python_parts_is_the_same_run(robot, piece):
    """The run's returns to Python (Pinocchio's kinematics; a constraint of Python's own, which never binds) give the
    compiled run's q(t): to 1e-6 rad on Pinocchio's kinematics (H's condition number ~3e10 turns their last bits into
    ~1e-8), to 1e-12 with the far wall (the same kinematics; one more row, never active)."""
    task, q0 = piece
    plain = integrate(_stepper(robot, task, q0), task, GAINS, robot, time_steps=True)
    pin_run = integrate(_stepper(robot, task, q0, compiled_kinematics=False), task, GAINS, robot)
    walled = _stepper(robot, task, q0)
    walled.core.constraints.append(FarWall())
    wall_run = integrate(walled, task, GAINS, robot)
    assert plain.failure is not None and plain.n == pin_run.n == wall_run.n  # the buffers' end (300 rows) stops it
    np.testing.assert_allclose(pin_run.q, plain.q, rtol=0, atol=1e-6)
    np.testing.assert_allclose(wall_run.q, plain.q, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(wall_run.extras["active"], plain.extras["active"])
    assert plain.step_time > 0.0 and np.isfinite(plain.step_time)
