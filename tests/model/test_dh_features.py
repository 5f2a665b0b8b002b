"""DH table options: flipped axes, continuous joints, reserved names; rpy round trips at the gimbal lock."""

import math
import sys

import numpy as np
import pytest
from conftest import random_q

from robosculpt._resources import default_table_path
from robosculpt.errors import InvalidInput
from robosculpt.model import CONTINUOUS_LIMIT, DHJoint, DHTable, Placement, Robot, dh_to_urdf, matrix_to_rpy, rpy_to_matrix

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PI = math.pi


def _committed():
    return DHTable.load(default_table_path())


# ------------------------------------------------------------------ flip
def test_flip_negates_q_in_the_row_the_table_and_the_urdf():
    for kind in ("revolute", "prismatic"):
        j = DHJoint("j", kind, 0.3, 0.1, 0.2, 0.7, -1.0, 1.0)
        f = DHJoint("j", kind, 0.3, 0.1, 0.2, 0.7, -1.0, 1.0, flip=True)
        for convention in ("standard", "modified"):
            assert np.array_equal(f.transform(0.4, convention), j.transform(-0.4, convention))
    table = _committed().with_joint("joint2", flip=True).with_joint("joint7", flip=True, lower=-0.08, upper=0.0)
    urdf = dh_to_urdf(table)
    assert urdf.count('<axis xyz="0 0 -1" />') == 2
    robot = Robot.from_urdf_string(urdf)
    plain = _committed()
    rng = np.random.default_rng(3)
    for q in random_q(rng, 100):
        q[6] = -q[6]
        assert np.abs(robot.fk(q) - table.fk(q)).max() < 1e-12
        back = q.copy()
        back[[1, 6]] *= -1
        assert np.abs(table.fk(q) - plain.fk(back)).max() < 1e-15


def test_flip_must_be_a_boolean():
    doc = _committed().to_dict()
    doc["joint"][0]["flip"] = "yes"
    with pytest.raises(InvalidInput, match=r"joint\[0\] \('joint1'\)\.flip: must be true or false"):
        DHTable.from_dict(doc)


# ------------------------------------------------------------ continuous
_CONTINUOUS = """
name = "spinner"
[[joint]]
name = "spin"
type = "revolute"
d = 0.1
a = 0.2
alpha = 0.5
continuous = true
[[joint]]
name = "lift"
type = "prismatic"
theta = 0.0
d = 0.0
a = 0.0
alpha = 0.0
lower = 0.0
upper = 0.3
flip = true
"""


def test_continuous_joint_is_a_revolute_urdf_joint_with_large_limits(tmp_path):
    table = DHTable.from_dict(tomllib.loads(_CONTINUOUS))
    spin = table.joints[0]
    assert spin.continuous and (spin.lower, spin.upper) == (-CONTINUOUS_LIMIT, CONTINUOUS_LIMIT) == (-1000.0, 1000.0)
    urdf = dh_to_urdf(table)
    assert '<joint name="spin" type="revolute">' in urdf and 'lower="-1000.0" upper="1000.0"' in urdf
    robot = Robot.from_dh(table)
    assert robot.model.nq == robot.model.nv == 2
    assert robot.limits.lower.tolist() == [-1000.0, 0.0] and robot.limits.upper.tolist() == [1000.0, 0.3]
    for q in ([0.3, 0.1], [12 * PI + 0.3, 0.1], [-999.0, 0.2]):
        assert np.abs(robot.fk(q) - table.fk(q)).max() < 1e-12
    assert np.allclose(robot.fk([12 * PI + 0.3, 0.1]), robot.fk([0.3, 0.1]), atol=1e-13)
    path = tmp_path / "spinner.toml"
    table.save(path)
    text = path.read_text()
    assert "continuous = true" in text and "flip = true" in text and text.count("lower") == 1
    assert DHTable.load(path) == table
    saved = _committed()
    saved.save(path)
    assert "flip" not in path.read_text() and "continuous" not in path.read_text()


def test_continuous_errors():
    doc = tomllib.loads(_CONTINUOUS)
    doc["joint"][0]["lower"] = -3.0
    with pytest.raises(InvalidInput, match=r"joint\[0\] \('spin'\)\.lower: a continuous joint has no limits"):
        DHTable.from_dict(doc)
    doc = tomllib.loads(_CONTINUOUS)
    doc["joint"][1]["continuous"] = True
    del doc["joint"][1]["lower"], doc["joint"][1]["upper"]
    with pytest.raises(InvalidInput, match=r"joint\[1\] \('lift'\)\.continuous: only a revolute joint can be continuous"):
        DHTable.from_dict(doc)
    table = DHTable.from_dict(tomllib.loads(_CONTINUOUS))
    with pytest.raises(InvalidInput, match="a continuous joint has no limits"):
        table.with_joint("spin", lower=-1.0)
    with pytest.raises(InvalidInput, match="needs limits"):
        table.with_joint("spin", continuous=False)
    fixed = table.with_joint("spin", continuous=False, lower=-1.0, upper=1.0)
    assert (fixed.joints[0].lower, fixed.joints[0].upper) == (-1.0, 1.0)
    again = fixed.with_joint("spin", continuous=True)
    assert again == table
    with pytest.raises(InvalidInput, match="no limits"):
        DHTable((DHJoint("s", "revolute", 0, 0, 0, 0, -1.0, 1.0, continuous=True),))


# ---------------------------------------------------------------- names
@pytest.mark.parametrize(
    "name",
    ["tool", "tool_fixed", "base_fixed", "base_link", "world", "universe", "frame0", "frame3", "frame3_fixed", "link1", "link12"],
)
def test_generated_names_are_rejected(name):
    doc = _committed().to_dict()
    doc["joint"][2]["name"] = name
    with pytest.raises(InvalidInput) as err:
        DHTable.from_dict(doc)
    assert err.value.field == "joint[2].name" and err.value.value == name
    assert "clashes with a link or joint name of the generated URDF" in str(err.value)
    assert "not world, universe, base_link, base_fixed, tool, tool_fixed, link<N>, frame<N> or frame<N>_fixed" in str(err.value)


@pytest.mark.parametrize("name", ["joint3", "tool_changer", "my_link1", "linkage", "frame", "shoulder_pan_joint"])
def test_other_names_are_fine(name):
    doc = _committed().to_dict()
    doc["joint"][2]["name"] = name
    assert DHTable.from_dict(doc).joints[2].name == name


# ---------------------------------------------------- rpy at the gimbal lock
def _old_matrix_to_rpy(R):
    """The formula matrix_to_rpy keeps away from the lock (every URDF written before kept its digits)."""
    pitch = np.arcsin(min(1.0, max(-1.0, -R[2, 0])))
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


@pytest.mark.parametrize("delta", [0.0, 1e-17, 1e-16, 5e-16, 1e-15, 1e-13, 1e-12, 1e-10, 1e-8, 1e-7, 1e-6, 1e-5, 1e-3, 0.1])
def test_rpy_round_trip_near_the_gimbal_lock(delta):
    rng = np.random.default_rng(11)
    for _ in range(300):
        roll, yaw = rng.uniform(-PI, PI, 2)
        pitch = rng.choice([-1.0, 1.0]) * (PI / 2 - delta * rng.uniform(0.0, 1.0))
        R = rpy_to_matrix([roll, pitch, yaw])
        rpy = matrix_to_rpy(R)
        assert np.abs(rpy_to_matrix(rpy) - R).max() < 1e-15
        if delta <= 1e-3:  # atan2: pitch itself to an ulp
            assert abs(rpy[1] - pitch) < 5e-16


def test_rpy_at_the_lock_keeps_roll_zero():
    for sign in (1.0, -1.0):
        for yaw in (0.0, 0.3, -2.0):
            for roll in (0.0, 0.7):
                R = rpy_to_matrix([roll, sign * PI / 2, yaw])
                rpy = matrix_to_rpy(R)
                assert rpy[0] == 0.0 and rpy[1] == sign * PI / 2
                assert np.abs(rpy_to_matrix(rpy) - R).max() < 1e-15


def test_rpy_away_from_the_lock_is_the_former_formula_bit_for_bit():
    rng = np.random.default_rng(12)
    for _ in range(2000):
        R = rpy_to_matrix([rng.uniform(-PI, PI), rng.uniform(-1.4, 1.4), rng.uniform(-PI, PI)])
        assert np.array_equal(matrix_to_rpy(R), _old_matrix_to_rpy(R))


def test_urdf_of_a_base_near_the_lock_is_exact():
    """The base rotation goes through matrix_to_rpy into the URDF: 1e-7 rad from the lock it is still exact."""
    for pitch in (PI / 2 - 1.4e-6, PI / 2 - 1e-7, -PI / 2 + 1e-9, PI / 2):
        table = DHTable(_committed().joints, base=Placement((0.1, 0.0, 0.2), (0.3, pitch, -0.4)))
        robot = Robot.from_dh(table)
        for q in random_q(np.random.default_rng(13), 20):
            assert np.abs(robot.fk(q) - table.fk(q)).max() < 1e-12
