"""KinematicChain's batched pose and Jacobian against Pinocchio's, on RoBoSculpt, published robots and odd trees."""

import numpy as np
import pinocchio as pin
import pytest

from robosculpt.model import Robot
from robosculpt.model.chain import KinematicChain

#: A tree with unaligned revolute and prismatic axes, a negative axis, a fixed joint, a branch
#: that does not carry the tool, and the tool on a link before the last joint.
ODD_TREE = """<robot name="odd">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <link name="branch"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 0.02 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.1 0.05" rpy="0 0.4 0"/><axis xyz="0.48 0.6 0.64"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="fixed" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.03 0 0.2" rpy="1.0 0 0.3"/></joint>
  <joint name="j3" type="revolute"><parent link="c"/><child link="d"/>
    <origin xyz="0.2 0 0" rpy="0 0 0.7"/><axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="b"/><child link="branch"/>
    <origin xyz="0 0.3 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tool_mount" type="fixed"><parent link="d"/><child link="tip"/>
    <origin xyz="0.05 0.01 0.12" rpy="0.2 0.1 -0.4"/></joint>
  <joint name="j5" type="prismatic"><parent link="tip"/><child link="e"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.1" effort="1" velocity="1"/></joint>
</robot>"""


def _pinocchio(robot: Robot, q: np.ndarray):
    """Pose and LOCAL_WORLD_ALIGNED Jacobian of the tool frame, one Pinocchio call per row."""
    pos, rot, jac = [], [], []
    for qi in q:
        J = pin.computeFrameJacobian(robot.model, robot.data, qi, robot.tool_id, pin.LOCAL_WORLD_ALIGNED)
        T = robot.data.oMf[robot.tool_id]
        pos.append(T.translation.copy())
        rot.append(T.rotation.copy())
        jac.append(np.reshape(J, (6, robot.nq)))
    return np.array(pos), np.array(rot), np.array(jac)


def _random_q(robot: Robot, n: int, seed: int) -> np.ndarray:
    lo = np.maximum(robot.limits.lower, -np.pi)
    hi = np.minimum(robot.limits.upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (n, robot.nq))


ROBOTS = {
    "robosculpt": Robot.default,
    "ur5": lambda: Robot.from_example_robot_data("ur5"),
    "panda": lambda: Robot.from_example_robot_data("panda"),  # the fingers are a branch the tool is not on
    "odd tree, tool on tip": lambda: Robot.from_urdf_string(ODD_TREE, "tip"),
    "odd tree, tool on e": lambda: Robot.from_urdf_string(ODD_TREE, "e"),
}


@pytest.mark.parametrize("name", list(ROBOTS))
def test_pose_and_jacobian_equal_pinocchios(name: str) -> None:
    robot = ROBOTS[name]()
    chain = KinematicChain.of(robot)
    assert chain is not None and chain.nq == robot.nq
    q = _random_q(robot, 300, seed=11)
    position, rotation, jacobian = chain.kinematics(q)
    p_ref, r_ref, j_ref = _pinocchio(robot, q)
    assert np.abs(position - p_ref).max() < 1e-14
    assert np.abs(rotation - r_ref).max() < 1e-14
    assert np.abs(jacobian - j_ref).max() < 1e-14


def test_the_odd_tree_exercises_every_joint_kind() -> None:
    robot = Robot.from_urdf_string(ODD_TREE, "tip")
    kinds = {robot.model.joints[i].shortname() for i in range(1, robot.model.njoints)}
    assert {"JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned", "JointModelRX", "JointModelPY"} <= kinds
    chain = KinematicChain.of(robot)
    assert chain is not None
    # j4 (the branch) and j5 (after the tool) do not move the tool: their columns are 0
    names = robot.joint_names
    idle = [names.index("j4"), names.index("j5")]
    _, _, jacobian = chain.kinematics(_random_q(robot, 20, seed=3))
    assert np.all(jacobian[:, :, idle] == 0.0) and np.all(np.abs(jacobian).sum(axis=1)[:, [0, 1, 2]] > 0)


def test_jacobian_is_the_derivative_of_the_pose() -> None:
    """Finite differences of the chain's own pose: position rows and the angular velocity of R."""
    robot = Robot.from_urdf_string(ODD_TREE, "tip")
    chain = KinematicChain.of(robot)
    assert chain is not None
    q = _random_q(robot, 5, seed=8)
    _, rotation, jacobian = chain.kinematics(q)
    h = 1e-6
    for j in range(robot.nq):
        dq = np.zeros(robot.nq)
        dq[j] = h
        p_plus, r_plus, _ = chain.kinematics(q + dq)
        p_minus, r_minus, _ = chain.kinematics(q - dq)
        assert np.abs((p_plus - p_minus) / (2 * h) - jacobian[:, :3, j]).max() < 1e-8
        skew = np.einsum("nij,nkj->nik", (r_plus - r_minus) / (2 * h), rotation)  # dR/dq R^T = [w]x
        omega = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
        assert np.abs(omega - jacobian[:, 3:, j]).max() < 1e-8


def test_a_joint_the_chain_does_not_describe_gives_none() -> None:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "slide")
    model.addFrame(pin.Frame("tool", joint, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    robot = Robot(model, "tool")
    assert KinematicChain.of(robot) is None


def test_one_joint_robot() -> None:
    urdf = """<robot name="one"><link name="base"/><link name="arm"/>
      <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/>
      <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    robot = Robot.from_urdf_string(urdf, "arm")
    chain = KinematicChain.of(robot)
    assert chain is not None
    q = np.array([[0.3], [-0.7]])
    position, rotation, jacobian = chain.kinematics(q)
    assert jacobian.shape == (2, 6, 1)
    assert np.allclose(jacobian[:, 3:, 0], [0, 0, 1]) and np.allclose(jacobian[:, :3, 0], 0, atol=1e-17)
    assert np.allclose(rotation[0], pin.rpy.rpyToMatrix(0, 0, 0.3), atol=1e-15)
