"""The constrained run's compiled loop (robosculpt.ik.qp.batch): one kernel call against a call a step, against
the run on Pinocchio's kinematics and with a constraint of Python's own, and its clock against perf_counter."""

import time
from dataclasses import replace

import numpy as np
import pytest

from robosculpt import ik
from robosculpt.errors import InvalidInput
from robosculpt.ik.loop import integrate
from robosculpt.ik.qp.batch import _now
from robosculpt.ik.qp.constraints import Constraint, StepContext
from robosculpt.ik.qp.step import ConstrainedStep
from robosculpt.ik.qp.stepper import QPStepper, desired_at
from robosculpt.model import Robot
from robosculpt.model.collision import GROUPS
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


class SlowDown(Constraint):
    """The tool's speed along world -z (Task 1's first seconds go down at up to 3.8 mm/s) at most 1.5 mm/s: a row of
    Python's own that binds and slows the path."""

    name = "joint_position"

    def rows(self, ctx: StepContext):
        r = ctx.robot
        joint = r.model.frames[r.tool_id].parentJoint
        u = np.array([0.0, 0.0, -1.0])
        return (u @ ctx.point_jacobian(joint, r.fk(ctx.q)[:3, 3]))[None], np.array([1.5e-3]), [self.name]


def _written_out(robot, task, patient, settings, q0, cap, constraints=()):
    """The run's rows by a loop written out here over ConstrainedStep.step (the bookkeeping the stepper had in Python
    before its loop was compiled): (Q, QD, E, J, extras, the last step, why it stopped)."""
    core = ConstrainedStep(robot, task.cone, patient, GAINS, settings, q0)
    core.constraints.extend(constraints)
    dt, end, n = task.dt, float(task.t[-1]), robot.nq
    Q, QD, E, J = np.zeros((cap, n)), np.zeros((cap, n)), np.zeros((cap, 7)), np.zeros((cap, 6, n))
    X = {name: np.zeros(cap) for name in ("alpha", "path_time", "err_axis", "task_residual")}
    X["active"] = np.zeros(cap, dtype=np.int64)
    X.update({f"min_distance_{g}": np.full(cap, np.inf) for g in GROUPS})
    Q[0], tau, count, slow = q0, 0.0, 0, None
    for k in range(cap):
        t_k = count * dt
        out = core.step(Q[k].copy(), dt, t_k, desired_at(task, tau))
        QD[k], J[k] = out.qdot, out.J
        E[k, :3], E[k, 3:6], E[k, 6] = out.rows.err_pos, out.rows.err_ori, out.err_prismatic
        X["alpha"][k], X["path_time"][k], X["err_axis"][k] = out.alpha, tau, out.rows.err_axis
        X["active"][k], X["task_residual"][k] = out.active, out.residual
        if core.collisions is not None:
            for g, v in core.collisions.group_minimum(t_k).items():
                X[f"min_distance_{g}"][k] = v
        if not out.ok:
            return Q, QD, E, J, X, k, "infeasible"
        slow = (slow if slow is not None else t_k) if out.alpha < 0.01 else None
        if slow is not None and t_k - slow >= settings.stuck_after:
            return Q, QD, E, J, X, k, "stuck"
        if tau >= end - 1e-12:
            return Q, QD, E, J, X, k, "ended"
        if k + 1 >= cap:
            return Q, QD, E, J, X, k, "full"
        Q[k + 1] = Q[k] + out.qdot * dt
        on_grid = abs(tau - count * dt) < 1e-12
        tau = (count + 1) * dt if (out.alpha == 1.0 and on_grid) else min(tau + out.alpha * dt, end)
        count += 1
    raise AssertionError("unreachable")


SLOWED = replace(SAFE, collisions=False, max_speed=1e-5, max_prismatic_speed=1e-5, stuck_after=0.05)


@pytest.mark.parametrize(
    "settings, constraints, why",
    [(SAFE, (), "full"), (SAFE, (SlowDown(),), "full"), (SLOWED, (), "stuck")],
    ids=["dampers", "python-row", "slowed-stuck"],
)
def test_the_compiled_loop_writes_the_written_out_loops_rows(robot, piece, settings, constraints, why):
    """Every row the compiled loop writes (q, rates, errors, Jacobians, alpha, tau, the residual, the active bits, the
    groups' bounds) and where it stops, against the loop written out here over the same step: equal, as both run the
    same step kernel on the same numbers (a slip in the bookkeeping shows as a difference, not as rounding)."""
    task, _ = piece
    q0 = ik.qp.constrained_initial(robot, task, settings, GAINS)
    patient = PatientModel.for_cone(task.cone, task.spec.patient) if settings.collisions else None
    Q, QD, E, J, X, last, stopped = _written_out(robot, task, patient, settings, q0, 300, constraints)
    stepper = QPStepper(robot, task.cone, patient, GAINS, settings, q0, task.dt, task, cap=300)
    stepper.core.constraints.extend(constraints)
    run = integrate(stepper, task, GAINS, robot)
    assert stopped == why and run.n == last + 1
    assert run.failure.message.startswith("stuck: " if why == "stuck" else "the path did not end")
    b, m = stepper.buf, last + 1
    for name, mine, theirs in (("Q", b.Q, Q), ("QD", b.QD, QD), ("E", b.E, E), ("J", b.J, J)):
        assert np.array_equal(mine[:m], theirs[:m]), name
    for name, theirs in X.items():
        assert np.array_equal(b.extras[name][:m], theirs[:m]), name
    if constraints:  # the Python row bound the path: the loop did come back for it
        assert np.any(X["active"][:m] & ik.qp.ACTIVE_BITS["joint_position"]) and X["alpha"][:m].min() < 1.0


def test_the_run_on_pinocchios_kinematics_is_the_same_run(robot, piece):
    """The run's returns to Python for Pinocchio's kinematics give the compiled run's q(t) to 1e-6 rad: H's condition
    number (~3e10, the posture weight) turns the kinematics' last bits into ~1e-8 rad along its weak direction."""
    task, q0 = piece
    plain = integrate(_stepper(robot, task, q0), task, GAINS, robot, time_steps=True)
    pin_run = integrate(_stepper(robot, task, q0, compiled_kinematics=False), task, GAINS, robot)
    assert plain.n == pin_run.n == 300
    np.testing.assert_allclose(pin_run.q, plain.q, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(pin_run.extras["active"], plain.extras["active"])
    assert plain.extras["active"].any()


def test_steps_outside_the_buffers_are_refused_not_written(robot, piece):
    task, q0 = piece
    online = QPStepper(robot, task.cone, None, GAINS, SAFE, q0, task.dt)
    d = desired_at(task, 0.0)
    online.load(d.p, d.R, d.v, d.w, d.q7, d.q7dot)
    for k, stop in ((0, 5), (1, 2), (-1, 0), (0, 0)):
        with pytest.raises(InvalidInput) as info:
            online.run(k, stop)
        assert info.value.field == "steps"
    batch = _stepper(robot, task, q0)
    with pytest.raises(InvalidInput) as info:
        batch.run(0, 10, np.zeros(5))
    assert info.value.field == "times"
    with pytest.raises(InvalidInput) as info:
        batch.load(d.p, d.R, d.v, d.w, d.q7, d.q7dot)
    assert info.value.field == "desired"
    assert online.run(0, 1)[1] == ik.Status.OK  # the buffers untouched by the refusals: the step runs


def test_a_reset_stepper_is_a_new_stepper(robot, piece):
    """After reset() (OnlineIK.reset), the pairs' distances are measured afresh: the steps are a fresh stepper's
    (a stale stamp would make every bound grow and skip near pairs)."""
    task, q0 = piece
    patient = PatientModel.for_cone(task.cone, task.spec.patient)
    used = QPStepper(robot, task.cone, patient, GAINS, SAFE, q0, task.dt)
    fresh = QPStepper(robot, task.cone, patient, GAINS, SAFE, q0, task.dt)
    for s, steps in ((used, 60), (fresh, 0)):
        for _ in range(steps):
            d = desired_at(task, s.tau)
            s.load(d.p, d.R, d.v, d.w, d.q7, d.q7dot)
            assert s.step(0) == ik.Status.OK
            s.buf.Q[0] = s.buf.Q[1]
    used.reset()
    used.buf.Q[0] = q0
    rows = []
    for s in (used, fresh):
        d = desired_at(task, 0.0)
        s.load(d.p, d.R, d.v, d.w, d.q7, d.q7dot)
        s.step(0)
        rows.append((s.buf.Q[1].copy(), s.buf.extras["min_distance_arm_head"][0]))
    np.testing.assert_allclose(rows[0][0], rows[1][0], rtol=0, atol=1e-12)
    assert rows[0][1] == pytest.approx(rows[1][1], abs=1e-12) and rows[1][1] < 0.02


def test_warm_start_off_leaves_no_active_set(robot, piece):
    task, q0 = piece
    for warm in (True, False):
        s = _stepper(robot, task, q0)
        s.core.warm_start = warm
        s.run(0, 100)
        assert bool(s.core.arena["warm"].any()) == warm


def test_every_step_is_timed_also_where_it_returns_to_python(robot, piece):
    task, q0 = piece
    for kw, extra in (({}, ()), ({"compiled_kinematics": False}, ()), ({}, (SlowDown(),))):
        s = _stepper(robot, task, q0, **kw)
        s.core.constraints.extend(extra)
        times = np.full(300, np.nan)
        k, _ = s.run(0, 200, times)
        assert k == 199 and np.all(times[:200] > 0.0) and np.all(np.isfinite(times[:200])) and np.isnan(times[200:]).all()
