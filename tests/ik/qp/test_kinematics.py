"""The compiled step's joint kinematics (robosculpt.ik.qp.kinematics) against Pinocchio's computeJointJacobians,
and the step on Pinocchio's kinematics (compiled_kinematics=False) against the step on its own."""

import numpy as np
import pinocchio as pin
import pytest

from robosculpt import ik
from robosculpt.ik.qp.kinematics import chain_tables, joint_kinematics
from robosculpt.ik.qp.step import ConstrainedStep
from robosculpt.ik.qp.stepper import desired_at
from robosculpt.model import Robot
from robosculpt.task import PatientModel, load_spec


def _pinocchio(robot, q):
    """(P, Jw) in the kernel's layout from Pinocchio: oMi as column-major rotation then translation, data.J (WORLD)."""
    pin.computeJointJacobians(robot.model, robot.data, q)
    P = np.array([np.concatenate([M.rotation.ravel(order="F"), M.translation]) for M in robot.data.oMi])
    return P, np.array(robot.data.J)


@pytest.mark.parametrize("name", ["robosculpt", "panda", "ur5"])
def test_joint_kinematics_is_pinocchios(name):
    robot = Robot.default() if name == "robosculpt" else Robot.from_example_robot_data(name)
    tables = chain_tables(robot)
    assert tables is not None
    table, kinds = tables
    rng = np.random.default_rng(7)
    P, Jw = np.full((robot.model.njoints, 12), np.nan), np.full((6, robot.nq), np.nan)
    for _ in range(100):
        q = rng.uniform(np.maximum(robot.limits.lower, -3.0), np.minimum(robot.limits.upper, 3.0))
        joint_kinematics(q, table, kinds, P, Jw)
        P_ref, J_ref = _pinocchio(robot, q)
        np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Jw, J_ref, rtol=0, atol=1e-14)


def test_the_step_on_pinocchios_kinematics_is_the_same_step(robot):
    """The step on Pinocchio's kinematics (its placements copied in, the runs' NEED_FK path) gives the same rates and the
    same active sets as the kernel's kinematics, step by step at the same q, over the first second of Task 1."""
    task = load_spec("task1").with_rate(200.0).sample()
    settings, gains = ik.ConstrainedSettings(rows="axis", clearance="inequality"), ik.Gains.uniform(20.0)
    q = ik.qp.constrained_initial(robot, task, settings, gains)
    patient = PatientModel.for_cone(task.cone, task.spec.patient)
    own = ConstrainedStep(robot, task.cone, patient, gains, settings, q)
    pinocchio = ConstrainedStep(robot, task.cone, patient, gains, settings, q, compiled_kinematics=False)
    assert own.compiled_kinematics and not pinocchio.compiled_kinematics
    worst, bound = 0.0, 0
    for k in range(200):
        d = desired_at(task, k * task.dt)
        a, b = own.step(q, task.dt, k * task.dt, d), pinocchio.step(q, task.dt, k * task.dt, d)
        assert a.active_names == b.active_names
        np.testing.assert_allclose(a.J, b.J, rtol=0, atol=1e-14)
        worst = max(worst, float(np.abs(a.qdot - b.qdot).max()))
        bound += bool(a.active)
        q = q + a.qdot * task.dt
    # H's condition number is ~3e10 (the posture weight): rounding of 1e-16 in the kinematics moves the rates by
    # up to ~1e-8 rad/s along its weak direction (measured 2e-8 for a 1e-15 change of q)
    assert worst <= 1e-6 and bound > 0
