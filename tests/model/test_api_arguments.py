"""Exported calls given None or the wrong type raise the package's InvalidInput naming the argument, its type and
what was expected (before: TypeError or AttributeError from deep inside, or garbage)."""

from __future__ import annotations

import numpy as np
import pytest

import robosculpt.analysis as analysis
import robosculpt.ik as ik
import robosculpt.model as model
import robosculpt.report as report
import robosculpt.task as task
import robosculpt.view as view
from robosculpt.errors import InvalidInput


@pytest.fixture(scope="module")
def robot():
    from robosculpt._resources import default_urdf_path

    return model.Robot.from_urdf(default_urdf_path())


@pytest.fixture(scope="module")
def sampled():
    return task.load_spec("task1").with_rate(20.0).sample()


def _urdf():
    from robosculpt._resources import default_urdf_path

    return model.load_urdf(default_urdf_path())


# (id, call, the argument the message must name); each call is given a wrong value and must not get past it.
CASES = [
    ("Robot(None)", lambda r, t: model.Robot(None), "model"),
    ("Robot('text')", lambda r, t: model.Robot("text"), "model"),
    ("Robot.from_urdf(None)", lambda r, t: model.Robot.from_urdf(None), "urdf"),
    ("CollisionScene(None)", lambda r, t: model.CollisionScene(None), "robot"),
    ("DHTable('text')", lambda r, t: model.DHTable("text"), "joints"),
    ("DHTable([None])", lambda r, t: model.DHTable([None]), "joints[0]"),
    ("dh_to_urdf(None)", lambda r, t: model.dh_to_urdf(None), "table"),
    ("write_urdf(3.5, 'x')", lambda r, t: model.write_urdf(3.5, "x.urdf"), "table"),
    ("load_urdf(None)", lambda r, t: model.load_urdf(None), "urdf"),
    ("edit_urdf(3.5)", lambda r, t: model.edit_urdf(3.5), "urdf"),
    ("urdf_to_string(None)", lambda r, t: model.urdf_to_string(None), "urdf"),
    ("save_urdf('text', 'x')", lambda r, t: model.save_urdf("text", "x.urdf"), "urdf"),
    ("save_urdf(urdf, None)", lambda r, t: model.save_urdf(_urdf(), None), "path"),
    ("is_generated(None)", lambda r, t: model.is_generated(None), "urdf"),
    ("joint_origin(None, 'joint1')", lambda r, t: model.joint_origin(None, "joint1"), "urdf"),
    ("joint_origin(urdf, 3)", lambda r, t: model.joint_origin(_urdf(), 3), "joint"),
    ("set_joint_origin(3.5, 'joint1')", lambda r, t: model.set_joint_origin(3.5, "joint1"), "urdf"),
    ("set_joint_limits(None, 'joint1')", lambda r, t: model.set_joint_limits(None, "joint1"), "urdf"),
    ("set_base_placement(None)", lambda r, t: model.set_base_placement(None), "urdf"),
    ("origin_xyz_rpy(None)", lambda r, t: model.origin_xyz_rpy(None), "T"),
    ("origin_xyz_rpy(eye(3))", lambda r, t: model.origin_xyz_rpy(np.eye(3)), "T"),
    ("rot_x(None)", lambda r, t: model.rot_x(None), "angle"),
    ("rot_y('text')", lambda r, t: model.rot_y("text"), "angle"),
    ("rot_z(None)", lambda r, t: model.rot_z(None), "angle"),
    ("rpy_to_matrix(None)", lambda r, t: model.rpy_to_matrix(None), "rpy"),
    ("rpy_to_matrix([1, 2])", lambda r, t: model.rpy_to_matrix([1.0, 2.0]), "rpy"),
    ("KinematicChain.kinematics(q with 5 columns)", lambda r, t: model.KinematicChain.of(r).kinematics(np.zeros((4, 5))), "q"),
    ("KinematicChain.kinematics(None)", lambda r, t: model.KinematicChain.of(r).kinematics(None), "q"),
    ("KinematicChain.kinematics(1-D q)", lambda r, t: model.KinematicChain.of(r).kinematics(np.zeros(7)), "q"),
    ("preset_path(None)", lambda r, t: task.preset_path(None), "FILE_OR_PRESET"),
    ("load_task(None)", lambda r, t: task.load_task(None), "FILE_OR_PRESET"),
    ("solve(None, task)", lambda r, t: ik.solve(None, t), "robot"),
    ("solve(robot, None)", lambda r, t: ik.solve(r, None), "task"),
    ("solve_thesis(robot, 'text')", lambda r, t: ik.solve_thesis(r, "text"), "task"),
    ("solve_accurate(None, task)", lambda r, t: ik.solve_accurate(None, t), "robot"),
    ("solve_constrained(None, task)", lambda r, t: ik.solve_constrained(None, t), "robot"),
    ("initial_configuration(None, task)", lambda r, t: ik.initial_configuration(None, t), "robot"),
    ("run_spec(robot, None)", lambda r, t: ik.run_spec(r, None), "task"),
    ("collision_report(None, None)", lambda r, t: analysis.collision_report(None, None), "robot"),
    ("collision_report(robot, 3.5)", lambda r, t: analysis.collision_report(r, 3.5), "result"),
    ("collision_violation(robot, None)", lambda r, t: analysis.collision_violation(r, None), "result"),
    ("write_report(None, spec, 'x')", lambda r, t: report.write_report(None, t.spec, "x"), "robot"),
    ("write_report(robot, spec, None)", lambda r, t: report.write_report(r, t.spec, None), "folder"),
    ("format_vector(None)", lambda r, t: view.format_vector(None), "a"),
    ("table(None)", lambda r, t: view.table(None), "rows"),
    ("table([('a', 1)])", lambda r, t: view.table([("a", 1)]), "rows[0]"),
]


@pytest.mark.parametrize(("name", "call", "field"), CASES, ids=[c[0] for c in CASES])
def test_a_wrong_argument_is_named(robot, sampled, tmp_path, monkeypatch, name, call, field):
    monkeypatch.chdir(tmp_path)  # the calls that would write, write nothing here
    with pytest.raises(InvalidInput) as raised:
        call(robot, sampled)
    assert raised.value.field == field, str(raised.value)
    assert list(tmp_path.iterdir()) == []


def test_the_chain_still_agrees_with_pinocchio_on_good_input(robot):
    """The shape check moves no number: the batched kernel against the robot's own FK (Pinocchio), seeded."""
    rng = np.random.default_rng(21)
    q = rng.uniform(robot.limits.lower, robot.limits.upper, size=(5, robot.nq))
    position, rotation, _ = model.KinematicChain.of(robot).kinematics(q.tolist())  # a nested list is numbers too
    for k in range(5):
        T = robot.fk(q[k])
        assert np.allclose(position[k], T[:3, 3], atol=1e-12) and np.allclose(rotation[k], T[:3, :3], atol=1e-12)
