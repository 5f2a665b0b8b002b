"""The constrained formulation run: the presets kept off the head, limits, locks, any robot."""

from dataclasses import replace

import numpy as np
import pytest

from robosculpt import ik, schema
from robosculpt._resources import default_urdf_path
from robosculpt.model import CollisionScene, Robot, edit_urdf, rot_x
from robosculpt.task import PatientModel, load_spec

GAINS = ik.Gains.uniform(20.0)
SAFE = ik.ConstrainedSettings(rows="axis", clearance="inequality")


# ---------------------------------------------------------------- the presets, kept off the head
def _check_run(robot, run, margin=0.005):
    a = run.arrays()
    patient = PatientModel.from_arrays(a) or PatientModel.for_cone(run.task.cone, run.task.spec.patient)
    scene = CollisionScene(robot, patient)  # distances recomputed from the URDF's geometry and the patient
    d = np.array([scene.distances(q) for q in run.q[::4]])
    head = d[:, scene.groups["arm_head"]].min()
    own = d[:, scene.groups["self"]].min()
    cone = run.task.cone
    o6 = np.array([robot.frame_pose(q, "frame6")[:3, 3] for q in run.q[::4]])
    sphere = (np.linalg.norm(o6 - cone.origin, axis=1) - cone.sphere_radius).min()
    inside = np.all((run.q >= robot.limits.lower - 1e-12) & (run.q <= robot.limits.upper + 1e-12))
    return head, own, sphere, inside, a


@pytest.mark.parametrize("name, rate", [("task1", 100.0), ("task2", 200.0)])
def test_presets_keep_the_margin_with_the_spin_free(robot, name, rate):
    spec = load_spec(name).with_rate(rate)
    run = ik.run_spec(robot, spec, formulation="constrained", constrained=SAFE, gains=GAINS).result
    assert run.failure is None, run.failure
    head, own, sphere, inside, a = _check_run(robot, run)
    assert head >= 0.005 - 1e-6, f"arm-head distance {head * 1e3:.3f} mm"
    assert own >= 0.005 and inside
    assert sphere >= -1e-6, f"frame 6 {sphere:.2e} m inside the clearance sphere"
    assert a["path_time"][-1] == pytest.approx(spec.duration)  # the path completed
    assert np.all((a["alpha"] >= 0) & (a["alpha"] <= 1))
    assert run.max_errors()[0] <= 1e-5
    assert str(a[schema.INTEGRATOR]) == "constrained"


def test_joint_limits_hold_where_the_augmented_run_leaves_them(tmp_path, robot):
    spec = replace(load_spec("task1"), path=type(load_spec("task1").path)(0.02, 2, 4.0))
    task = spec.sample()
    q0 = ik.initial_configuration(robot, task).q
    free = ik.solve(robot, task, q0, GAINS, on_failure="return")
    j5 = free.q[:, 4]
    upper = float(j5[0] + 0.5 * (j5.max() - j5[0]))  # joint 5 must stop halfway to where it goes
    narrow = tmp_path / "narrow.urdf"
    edit_urdf(default_urdf_path(), narrow, joint="joint5", upper=upper)
    tight = Robot.from_urdf(narrow)
    assert ik.solve(tight, task, q0, GAINS, on_failure="return").failure.kind == "joint_limit"
    settings = replace(SAFE, collisions=False, clearance="off", rows="position")
    run = ik.solve_constrained(tight, task, q0, GAINS, settings, on_failure="return")
    assert run.q[:, 4].max() <= upper + 1e-12
    assert np.all(np.abs(run.qdot) <= settings.max_speed + 1e-9)
    assert run.failure is None and run.extras["path_time"][-1] == pytest.approx(4.0)  # the redundancy took over
    assert run.max_errors()[0] <= 2e-5


def _path_error(robot, run, stride):
    """Largest |FK(q_k) - p_d(tau_k)| over every stride-th step, p_d from the task's continuous path."""
    tau = run.extras["path_time"][::stride]
    fk = np.array([robot.fk(q)[:3, 3] for q in run.q[::stride]])
    return float(np.abs(fk - run.task.spec.evaluate(tau).p).max())


def test_planar_rrp_tracks_with_four_joints_locked(robot):
    spec = load_spec("planar_rrp")
    run = ik.run_spec(robot, spec).result
    assert run.failure is None
    assert run.max_errors()[0] <= 1e-6
    np.testing.assert_array_equal(run.q[:, :4], np.broadcast_to(run.q[0, :4], run.q[:, :4].shape))
    # the oracle: FK of the recorded joints against the continuous path at the recorded path times
    assert _path_error(robot, run, 200) <= 1e-6


@pytest.mark.parametrize(
    "name, q_ref",
    [
        ("ur5", [0.0, -1.2, 1.5, -1.9, -1.57, 0.3]),
        ("panda", [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02, 0.02]),
    ],
)
def test_other_robots_track_a_pose_path(name, q_ref):
    robot = Robot.from_example_robot_data(name)
    T = robot.fk(np.array(q_ref))
    spec = load_spec("task1")
    cone = replace(spec.cone, origin=T[:3, 3], rotation=T[:3, :3] @ rot_x(np.pi))
    spec = replace(spec, cone=cone, path=type(spec.path)(0.02, 2, 10.0))
    settings = ik.ConstrainedSettings(rows="full", clearance="off", collisions=False)
    task = spec.sample(check=False)
    q0 = ik.constrained_initial(robot, task, settings, ik.Gains.uniform(200.0), guess=q_ref)
    run = ik.solve_constrained(robot, task, q0, ik.Gains.uniform(200.0), settings, on_failure="return")
    assert run.failure is None
    assert _path_error(robot, run, 100) <= 1e-6
    assert run.max_errors()[1] <= 1e-5


def test_fewer_joints_than_rows_is_a_least_squares_fit_with_its_residual(robot):
    """planar_rrp's three free joints cannot follow the full pose: the residual is reported, the position kept close."""
    spec = load_spec("planar_rrp")
    spec = replace(spec, path=type(spec.path)(spec.path.radius, 2, 4.0))
    full = replace(ik.ConstrainedSettings.from_table(spec.ik), rows="full")
    run = ik.run_spec(robot, spec, constrained=full).result
    assert run.failure is None
    residual = run.extras["task_residual"]
    assert residual.max() > 1e-3  # three joints, six rows: the orientation rows cannot all be met
    # the oracle: the residual is |A qdot - fb| of the rows at the recorded q and qdot, alpha = 1
    k = run.n // 2
    from robosculpt.ik.qp.terms import task_rows

    J = robot.jacobian(run.q[k])
    T = robot.fk(run.q[k])
    d = run.task
    rows = task_rows("full", J, T[:3, :3], T[:3, 3], d.p[k], d.R[k], d.v[k], d.w[k], np.full(3, 60.0), np.full(3, 60.0))
    expected = np.abs(rows.A @ run.qdot[k] - run.extras["alpha"][k] * rows.ff - rows.fb).max()
    assert residual[k] == pytest.approx(expected, rel=1e-9, abs=1e-12)


# ---------------------------------------------------------------- the defaults at control rates
@pytest.mark.slow
@pytest.mark.parametrize("name, rate", [("task1", 100.0), ("task1", 200.0), ("task2", 100.0), ("task2", 200.0)])
def test_the_defaults_complete_the_presets_at_control_rates(robot, name, rate):
    """Every ``[ik]`` default (rows full, clearance equality, K = 1): the path completes at full speed, 5 mm off the head.

    The pose and the q7 set-point take all seven joints, and the thesis's own solution passes inside the head: where a
    damper binds the set-point (w_q = 1e-4) gives way, not the path."""
    spec = load_spec(name).with_rate(rate)
    run = ik.run_spec(robot, spec, formulation="constrained").result
    assert run.failure is None, run.failure.message
    head, own, _, inside, a = _check_run(robot, run)
    assert head >= 0.005 - 1e-6, f"arm-head distance {head * 1e3:.3f} mm"
    assert own >= 0.005 and inside
    assert np.all(a["alpha"] == 1.0) and run.n == run.task.n  # never slowed: one step a sample
    assert a["path_time"][-1] == pytest.approx(spec.duration)
    assert np.abs(run.err_prismatic).max() > 1e-3  # the set-point gave way (by mm) where the dampers bound
    assert run.max_errors()[0] <= 1.2e-2 / rate  # forward Euler at K = 1: first order in dt (README: K = 20 for 1e-5 m)


def test_a_set_point_as_strong_as_the_path_stops_it_and_says_what_to_change(robot):
    """w_q = 1, the old default: the binding arm-head damper splits its violation between the path and the set-point,
    the path slows to a stop (Task 2 at 2.15 s of path time, at 100 Hz as at 200 or 400), and the message says what
    to change."""
    spec = load_spec("task2").with_rate(100.0)
    strong = ik.ConstrainedSettings(prismatic_weight=1.0)
    run = ik.run_spec(robot, spec, formulation="constrained", constrained=strong).result
    assert run.failure is not None and run.failure.kind == "stuck"
    assert run.extras["path_time"][-1] == pytest.approx(2.15, abs=0.05)
    assert "arm_head" in run.failure.message
    assert "lower prismatic_weight" in run.failure.message and 'clearance = "inequality"' in run.failure.message
