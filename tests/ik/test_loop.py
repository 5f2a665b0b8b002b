"""The one IK loop over steppers (robosculpt/ik/loop.py): its stopping rule, OnlineIK over any stepper.

Oracles, independent of the loop's own bookkeeping:

* the thesis's Euler run against a loop written out here, step by step on the kernel (the loop the
  package had before the steppers): the same arrays bit for bit, on a run that completes and on one
  that leaves a narrowed joint limit;
* a constrained run stopped as stuck against the rule recomputed from its own recorded alpha: the
  first sample where alpha stayed below 1 % for ``stuck_after`` s; and a longer ``stuck_after`` run is
  the same run, row for row, up to where the shorter one stopped;
* a constrained run cut by full buffers is the first rows of the full run;
* :class:`OnlineIK` over the QP stepper, fed one desired sample a step at its path time, gives the
  batch run's q(t) on the first 0.5 s of Task 1 at the preset's 800 Hz, with the collision dampers.
"""

import dataclasses
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from robosculpt import ik
from robosculpt._resources import default_urdf_path
from robosculpt.errors import ConstraintError, InvalidInput
from robosculpt.ik import _kernels as K
from robosculpt.ik import _layout as L
from robosculpt.ik.loop import integrate
from robosculpt.ik.qp.stepper import QPStepper, desired_at
from robosculpt.model import Robot, edit_urdf
from robosculpt.task import PatientModel, load_spec

SAFE = ik.ConstrainedSettings(rows="axis", clearance="inequality")
ARRAYS = ("t", "q", "qdot", "err_pos", "err_ori", "err_prismatic", "sigma", "dls_active")


def head(task, m):
    """The first m samples of a sampled task (every per-sample array cut)."""
    cut = {f.name: getattr(task, f.name)[:m] for f in dataclasses.fields(task) if isinstance(getattr(task, f.name), np.ndarray)}
    return replace(task, **cut, extras={})


def euler_by_hand(robot, task, q0, gains):
    """(5.39) written out on the kernel, as the package's loop was before the steppers: (Q, kept, status)."""
    params = ik.KernelParams.for_robot(robot, gains)
    P = params.pack()
    D = K.pack_desired(task.p, task.R, task.v, task.w, task.q7, task.q7dot)
    n = task.n
    Q, QD, E, SIG, work = np.zeros((n, 7)), np.zeros((n, 7)), np.zeros((n, 7)), np.zeros(n), np.zeros(L.WORK_SIZE)
    Q[0] = q0
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for k in range(n):
        J = pin.computeFrameJacobian(robot.model, robot.data, Q[k], robot.tool_id, rf)
        M = robot.data.oMf[robot.tool_id]
        status = K.euler_step(J, M.rotation, M.translation, k, task.dt, D, P, Q, QD, E, SIG, work)
        if status and status != L.STATUS_DLS:
            kept = k + 1 if status in (L.STATUS_JOINT_LIMIT, L.STATUS_NONFINITE_NEXT) else max(k, 1)
            return Q[:kept], QD[:kept], E[:kept], kept, status
    return Q, QD, E, n, L.STATUS_OK


@pytest.fixture(scope="module")
def short_task1(task1_spec):
    return head(task1_spec.sample(), 801)  # the first second at 800 Hz


def test_thesis_loop_is_the_kernel_loop_bit_for_bit(robot, short_task1, tmp_path):
    gains = ik.Gains.uniform(1.0)
    q0 = ik.initial_configuration(robot, short_task1).q
    Q, QD, E, kept, status = euler_by_hand(robot, short_task1, q0, gains)
    assert status == L.STATUS_OK and kept == short_task1.n
    run = ik.solve_thesis(robot, short_task1, q0, gains)
    np.testing.assert_array_equal(run.q, Q)
    np.testing.assert_array_equal(run.qdot, QD)
    np.testing.assert_array_equal(run.err_pos, E[:, :3])
    # joint 1 narrowed to just past q0: the run leaves it, and both stop at the same sample
    j1 = float(q0[0])
    narrow = tmp_path / "narrow.urdf"
    swing = float(np.ptp(run.q[:, 0]))
    edit_urdf(default_urdf_path(), narrow, joint="joint1", lower=j1 - 0.2 * swing, upper=j1 + 0.2 * swing)
    tight = Robot.from_urdf(narrow)
    Q, QD, E, kept, status = euler_by_hand(tight, short_task1, q0, gains)
    assert status == L.STATUS_JOINT_LIMIT and 1 < kept < short_task1.n
    stopped = ik.solve_thesis(tight, short_task1, q0, gains, on_failure="return")
    assert stopped.failure.status is ik.Status.JOINT_LIMIT
    assert (stopped.n, stopped.failure.index) == (kept, kept)
    np.testing.assert_array_equal(stopped.q, Q)
    np.testing.assert_array_equal(stopped.qdot, QD)


def first_stuck(alpha, dt, stuck_after, slack):
    """The sample where the run must stop: alpha < 1 % without a break for stuck_after s (the rule, from alpha;
    ``slack`` (s) widens or narrows the window, for the rounding of the times)."""
    since = None
    for k, a in enumerate(alpha):
        since = (since if since is not None else k) if a < 0.01 else None
        if since is not None and (k - since) * dt >= stuck_after + slack:
            return k
    return None


@pytest.fixture(scope="module")
def slow_runs(robot):
    """Task 1 at 100 Hz with the joints held to 1e-4 rad/s (m/s): the path slows to a halt."""
    spec = load_spec("task1").with_rate(100.0).for_robot(robot)
    task = spec.sample()
    q0 = ik.initial_configuration(robot, task).q
    slow = replace(SAFE, collisions=False, max_speed=1e-4, max_prismatic_speed=1e-4)
    runs = {
        s: ik.solve_constrained(robot, task, q0, ik.gains_from_task(spec), replace(slow, stuck_after=s), on_failure="return")
        for s in (0.05, 0.2)
    }
    return task, runs


@pytest.mark.parametrize("stuck_after", [0.05, 0.2])
def test_a_stuck_run_stops_where_its_alpha_says(slow_runs, stuck_after):
    task, runs = slow_runs
    run = runs[stuck_after]
    alpha = run.extras["alpha"]
    early, late = first_stuck(alpha, task.dt, stuck_after, -1e-9), first_stuck(alpha, task.dt, stuck_after, 1e-9)
    k = run.n - 1
    # the stop lies where the window of stuck_after s first closes (one sample either way of rounding the times);
    # the run keeps no sample past it, so the later bound only exists when rounding made it stop one sample late
    assert early is not None and 0 <= k - early <= 1 and (late is None or k <= late), (early, k, late)
    f = run.failure
    assert (f.status, f.kind, f.index) == (ik.Status.STUCK, "stuck", k)
    assert f.time == pytest.approx(k * task.dt, abs=1e-12)
    assert "joint_velocity" in f.message
    assert isinstance(ik.failure_error(f), ConstraintError)


def test_a_longer_stuck_time_is_the_same_run_further(slow_runs):
    _, runs = slow_runs
    short, long = runs[0.05], runs[0.2]
    assert long.n > short.n
    for name in ("q", "qdot", "err_pos", "err_ori"):
        np.testing.assert_array_equal(getattr(long, name)[: short.n], getattr(short, name), err_msg=name)
    np.testing.assert_array_equal(long.extras["path_time"][: short.n], short.extras["path_time"])


def test_full_buffers_stop_the_run_as_stuck_keeping_every_row(robot, short_task1):
    settings = replace(SAFE, collisions=False)
    gains = ik.Gains.uniform(20.0)
    q0 = ik.initial_configuration(robot, short_task1).q
    full = ik.solve_constrained(robot, short_task1, q0, gains, settings)
    assert full.ok and full.n == short_task1.n
    stepper = QPStepper(robot, short_task1.cone, None, gains, settings, q0, short_task1.dt, short_task1, cap=50)
    cut = integrate(stepper, short_task1, gains, robot)
    assert (cut.failure.status, cut.failure.index, cut.n) == (ik.Status.STUCK, 49, 50)
    assert "did not end" in cut.failure.message
    for name in ("q", "qdot", "err_pos"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(full, name)[:50], err_msg=name)


@pytest.mark.parametrize("settings", [SAFE, None], ids=["axis-inequality", "preset"])
def test_online_constrained_is_the_batch_run(robot, task1_spec, settings):
    spec = task1_spec.for_robot(robot)
    settings = settings or ik.ConstrainedSettings.from_table(spec.ik)
    gains = ik.gains_from_task(spec)
    piece = head(spec.sample(), int(0.5 * spec.rate) + 1)
    start = ik.qp.constrained_start(robot, piece, settings, gains)
    batch = ik.solve_constrained(robot, piece, start.q, gains, settings)
    assert batch.ok and batch.n == piece.n
    patient = PatientModel.for_cone(piece.cone, piece.spec.patient)
    online = ik.OnlineIK.constrained(robot, start.q, piece.dt, gains, settings, cone=piece.cone, patient=patient)
    q, alpha = [online.q], []
    for _ in range(batch.n - 1):
        d = desired_at(piece, online.path_time)
        res = online.step(d.p, d.R, d.v, d.w, d.q7, d.q7dot)
        q.append(res.q)
        alpha.append(res.alpha)
    np.testing.assert_allclose(np.array(q), batch.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(alpha, batch.extras["alpha"][:-1], rtol=0, atol=1e-12)
    assert online.path_time == pytest.approx(batch.extras["path_time"][-1], abs=1e-12)
    if settings.clearance == "inequality":  # the sphere's damper bound the step somewhere: not a free run
        assert batch.extras["active"].any()


class StepOnly:
    """A stepper of step() alone (no run): the thesis's Euler stepper's methods but run."""

    def __init__(self, inner):
        self.inner = inner
        self.integrator, self.jacobian, self.buf = inner.integrator, inner.jacobian, inner.buf
        for name in ("step", "finished", "failed_sample", "describe", "position"):
            setattr(self, name, getattr(inner, name))


def test_a_stepper_of_step_alone_runs_by_step_each(robot, short_task1):
    gains = ik.Gains.uniform(1.0)
    q0 = ik.initial_configuration(robot, short_task1).q
    buf = ik.Buffers.allocate(short_task1.n, 7)
    buf.Q[0] = q0
    params = ik.KernelParams.for_robot(robot, gains)
    t = short_task1
    D = K.pack_desired(t.p, t.R, t.v, t.w, t.q7, t.q7dot)
    stepper = StepOnly(ik.EulerStepper(robot, params, D, buf, t.dt, t.t))
    assert not hasattr(stepper, "run")
    run = integrate(stepper, short_task1, gains, robot, progress=lambda k, n: None)
    np.testing.assert_array_equal(run.q, ik.solve_thesis(robot, short_task1, q0, gains).q)


def test_online_constrained_is_the_batch_run_where_the_path_slows(robot):
    """Joints held to 0.01 rad/s slow Task 1's path (alpha 0.42-1): the desired samples fall between the task's, and
    the online stepper, fed desired_at(path time), gives the batch run's q(t) and path time (the same kernel and the
    same interpolation's arithmetic)."""
    spec = load_spec("task1").with_rate(100.0).for_robot(robot)
    task, gains = spec.sample(), ik.gains_from_task(spec)
    settings = replace(SAFE, collisions=False, max_speed=0.01, max_prismatic_speed=0.01)
    q0 = ik.initial_configuration(robot, task).q
    batch = ik.solve_constrained(robot, task, q0, gains, settings)
    online = ik.OnlineIK.constrained(robot, q0, task.dt, gains, settings, cone=task.cone)
    q = [online.q]
    for _ in range(300):
        d = desired_at(task, online.path_time)
        q.append(online.step(d.p, d.R, d.v, d.w, d.q7, d.q7dot).q)
    alpha = batch.extras["alpha"][:300]
    assert alpha.min() < 0.5 and (alpha < 1.0).sum() > 100  # off the samples most of the time
    np.testing.assert_allclose(np.array(q), batch.q[:301], rtol=0, atol=1e-12)
    assert online.path_time == pytest.approx(batch.extras["path_time"][300], abs=1e-12)


def test_online_refuses_a_stepper_of_another_shape(robot, short_task1):
    q0 = ik.initial_configuration(robot, short_task1).q
    batch_stepper = QPStepper(robot, short_task1.cone, None, ik.Gains(), SAFE, q0, short_task1.dt, short_task1)
    with pytest.raises(InvalidInput) as info:
        ik.OnlineIK(robot, q0, short_task1.dt, stepper=batch_stepper)
    assert info.value.field == "stepper"
