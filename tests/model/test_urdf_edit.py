import numpy as np
import pytest
from conftest import random_q

from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt.errors import InvalidInput
from robosculpt.model import DHTable, Robot, edit_urdf, rpy_to_matrix


def test_joint_origin_edit_equals_new_d3(tmp_path):
    out = tmp_path / "d3.urdf"
    edit_urdf(default_urdf_path(), out, joint="joint3", xyz=[0.0, 0.09, 0.0])
    edited = Robot.from_urdf(out)
    table = DHTable.load(default_table_path()).with_joint("joint3", d=0.09)
    rng = np.random.default_rng(8)
    for q in random_q(rng, 200):
        assert np.abs(edited.fk(q) - table.fk(q)).max() < 1e-12


def test_base_edit_premultiplies_fk(tmp_path, robot):
    out = tmp_path / "base.urdf"
    xyz, rpy = [0.1, -0.2, 0.05], [0.0, 0.2, 0.5]
    edit_urdf(default_urdf_path(), out, base_xyz=xyz, base_rpy=rpy)
    moved = Robot.from_urdf(out)
    B = np.eye(4)
    B[:3, :3] = rpy_to_matrix(rpy)
    B[:3, 3] = xyz
    rng = np.random.default_rng(9)
    for q in random_q(rng, 100):
        assert np.abs(moved.fk(q) - B @ robot.fk(q)).max() < 1e-12


def test_limit_edit(tmp_path):
    out = tmp_path / "lim.urdf"
    edit_urdf(default_urdf_path(), out, joint="joint7", lower=0.01, upper=0.06)
    r = Robot.from_urdf(out)
    assert r.limits.lower[6] == 0.01 and r.limits.upper[6] == 0.06


def test_edit_errors(tmp_path):
    with pytest.raises(InvalidInput, match="no such joint"):
        edit_urdf(default_urdf_path(), None, joint="joint9", xyz=[0, 0, 0])
    with pytest.raises(InvalidInput, match="lower limit"):
        edit_urdf(default_urdf_path(), None, joint="joint1", lower=1.0, upper=0.0)
    with pytest.raises(InvalidInput, match="no such URDF"):
        edit_urdf(tmp_path / "x.urdf", None, joint="joint1", lower=0.0)
    with pytest.raises(InvalidInput, match="needs a joint"):
        edit_urdf(default_urdf_path(), None, xyz=[0, 0, 0])
