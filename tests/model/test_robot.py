import numpy as np
import pytest
from conftest import random_q
from oracles.closed_form import fk_closed_form, jacobian_angular_closed_form

from robosculpt._resources import default_urdf_path
from robosculpt.errors import InvalidInput, JointLimitViolation, ModelError
from robosculpt.model import Q_MID, Robot


def test_fk_equals_appendix_d_closed_form(robot):
    rng = np.random.default_rng(20261212)
    worst = 0.0
    for q in random_q(rng, 1000):
        worst = max(worst, np.abs(robot.fk(q) - fk_closed_form(q)).max())
    assert worst < 1e-12


def test_rotations_stay_orthonormal(robot):
    rng = np.random.default_rng(3)
    for q in random_q(rng, 200):
        R = robot.fk(q)[:3, :3]
        assert np.abs(R.T @ R - np.eye(3)).max() < 1e-13
        assert abs(np.linalg.det(R) - 1) < 1e-13


def test_jacobian_angular_part_equals_d28(robot):
    rng = np.random.default_rng(7)
    for q in random_q(rng, 300):
        J = robot.jacobian(q)
        assert J.shape == (6, 7)
        assert np.abs(J[3:] - jacobian_angular_closed_form(q)).max() < 1e-12


def test_jacobian_matches_central_difference_of_fk(robot):
    rng = np.random.default_rng(11)
    h = 1e-6
    for q in random_q(rng, 50):
        J = robot.jacobian(q)
        T0 = robot.fk(q)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = fk_closed_form(q + dq), fk_closed_form(q - dq)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
            W = dR @ T0[:3, :3].T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.abs(J[:3, i] - v).max() < 1e-7
            assert np.abs(J[3:, i] - w).max() < 1e-7


def test_seventh_column_is_prismatic_axis_z6(robot):
    rng = np.random.default_rng(5)
    for q in random_q(rng, 100):
        J = robot.jacobian(q)
        z6 = robot.frame_pose(q, "frame6")[:3, 2]
        assert np.abs(J[:3, 6] - z6).max() < 1e-14
        assert np.abs(J[3:, 6]).max() == 0.0


def test_augmented_jacobian_last_row(robot):
    Ja = robot.jacobian_augmented(Q_MID)
    assert Ja.shape == (7, 7)
    assert np.array_equal(Ja[6], [0, 0, 0, 0, 0, 0, 1.0])


def test_frame6_is_tool_minus_q7_along_axis(robot):
    q = Q_MID.copy()
    T7, T6 = robot.fk(q), robot.frame_pose(q, "frame6")
    assert np.allclose(T6[:3, 3], T7[:3, 3] - q[6] * T7[:3, 2], atol=1e-15)


def test_q_validation(robot):
    with pytest.raises(InvalidInput, match="wrong length"):
        robot.fk(np.zeros(6))
    with pytest.raises(InvalidInput, match="finite"):
        robot.fk([0, 0, 0, 0, 0, np.nan, 0])
    with pytest.raises(JointLimitViolation, match="joint7"):
        robot.check_q([0, 0, 0, 0, 0, 0, 0.2], within_limits=True)
    with pytest.raises(InvalidInput, match="no such frame"):
        robot.frame_pose(Q_MID, "nope")


def test_limits_and_names(robot):
    assert robot.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert np.allclose(robot.limits.lower, [-np.pi] * 6 + [0.0])
    assert np.allclose(robot.limits.upper, [np.pi] * 6 + [0.08])
    assert list(robot.is_prismatic) == [False] * 6 + [True]


def test_bad_urdf_paths(tmp_path):
    with pytest.raises(InvalidInput, match="no such URDF"):
        Robot.from_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'></robot>")
    with pytest.raises(ModelError):
        Robot.from_urdf(bad)
    nojoint = tmp_path / "nojoint.urdf"
    nojoint.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(ModelError, match="no moving joint"):
        Robot.from_urdf(nojoint)
    with pytest.raises(ModelError, match="no such end-effector frame"):
        Robot.from_urdf(default_urdf_path(), tool_frame="flange")


def test_wrap_into_limits(robot):
    q = np.array([3 * np.pi / 2, -3 * np.pi / 2, 0.1, 7.0, 0, 0, 0.04])
    w = robot.wrap(q)
    assert np.all(np.abs(w[:6]) <= np.pi)
    assert np.allclose(robot.fk(w), robot.fk(q), atol=1e-12)
