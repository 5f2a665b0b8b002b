import numpy as np
import pinocchio as pin
import pytest
from conftest import random_q

from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt.errors import InvalidInput
from robosculpt.model import DHJoint, DHTable, Placement, Robot, dh_to_urdf, load_urdf, save_urdf

PI = np.pi


def test_committed_urdf_is_up_to_date():
    table = DHTable.load(default_table_path())
    assert default_urdf_path().read_text() == dh_to_urdf(table), (
        "urdf/robosculpt.urdf is stale: run robosculpt dh2urdf urdf/robosculpt_dh.toml -o urdf/robosculpt.urdf"
    )


def test_table_is_table_3_1():
    t = DHTable.load(default_table_path())
    assert t.convention == "standard"
    assert [j.d for j in t.joints[:6]] == [0.070, 0.070, 0.075, 0.070, 0.070, 0.065]
    assert np.allclose([j.alpha for j in t.joints], [PI / 2, -PI / 2, -PI / 2, -PI / 2, PI / 2, -PI / 2, 0])
    assert [j.type for j in t.joints] == ["revolute"] * 6 + ["prismatic"]


def test_pinocchio_fk_equals_dh_product_and_all_frames(robot):
    t = DHTable.load(default_table_path())
    rng = np.random.default_rng(1)
    for q in random_q(rng, 200):
        frames = t.frames(q)
        assert np.abs(robot.fk(q) - t.fk(q)).max() < 1e-12
        for i in (1, 3, 6):
            assert np.abs(robot.frame_pose(q, f"frame{i}") - frames[i]).max() < 1e-12


def test_save_load_round_trip(tmp_path):
    t = DHTable.load(default_table_path())
    p = tmp_path / "t.toml"
    t.save(p)
    assert DHTable.load(p) == t


def test_urdf_round_trip_through_yourdfpy(tmp_path, robot):
    u = load_urdf(default_urdf_path())
    out = save_urdf(u, tmp_path / "rt.urdf")
    r2 = Robot.from_urdf(out)
    rng = np.random.default_rng(2)
    for q in random_q(rng, 200):
        assert np.abs(r2.fk(q) - robot.fk(q)).max() < 1e-12


def _ur5_table():
    rows = [(0.089159, 0, PI / 2), (0, -0.425, 0), (0, -0.39225, 0), (0.10915, 0, PI / 2), (0.09465, 0, -PI / 2), (0.0823, 0, 0)]
    js = tuple(DHJoint(f"j{i + 1}", "revolute", 0.0, d, a, al, -2 * PI, 2 * PI) for i, (d, a, al) in enumerate(rows))
    # ur_description's base_link is the DH base frame turned by pi about z
    return DHTable(js, "standard", base=Placement(rpy=(0.0, 0.0, PI)), name="ur5_dh")


def _panda_table():
    # Franka's published modified-DH table; the flange is 0.107 m along z7
    rows = [
        (0.333, 0, 0),
        (0, 0, -PI / 2),
        (0.316, 0, PI / 2),
        (0, 0.0825, PI / 2),
        (0.384, -0.0825, -PI / 2),
        (0, 0, PI / 2),
        (0, 0.088, PI / 2),
    ]
    js = tuple(DHJoint(f"j{i + 1}", "revolute", 0.0, d, a, al, -2 * PI, 2 * PI) for i, (d, a, al) in enumerate(rows))
    return DHTable(js, "modified", tool=Placement(xyz=(0.0, 0.0, 0.107)), name="panda_dh")


# ur5_robot.urdf writes pi/2 as 1.57079632679 (5e-12 rad short), which caps the agreement near 1e-11;
# Panda's URDF writes full double precision.
@pytest.mark.parametrize(
    "name,table,frame,tol",
    [("ur5", _ur5_table(), "tool0", 1e-10), ("panda", _panda_table(), "panda_link8", 1e-12)],
)
def test_both_conventions_against_example_robot_data(name, table, frame, tol):
    import example_robot_data as erd

    ref = erd.load(name).model
    data = ref.createData()
    fid = ref.getFrameId(frame)
    ours = Robot.from_dh(table)
    rng = np.random.default_rng(4)
    for _ in range(200):
        q = rng.uniform(-PI, PI, table.n)
        qq = pin.neutral(ref)
        qq[: table.n] = q
        pin.framesForwardKinematics(ref, data, qq)
        assert np.abs(ours.fk(q) - data.oMf[fid].homogeneous).max() < tol
        assert np.abs(table.fk(q) - data.oMf[fid].homogeneous).max() < tol


def test_prismatic_first_and_modified_convention_generic():
    js = (
        DHJoint("slide", "prismatic", 0.1, 0.05, 0.02, 0.3, 0.0, 0.5),
        DHJoint("turn", "revolute", 0.2, 0.03, 0.04, -0.7, -1.0, 1.0),
    )
    for conv in ("standard", "modified"):
        t = DHTable(js, conv, base=Placement((0.1, 0.2, 0.3), (0.1, -0.2, 0.3)), tool=Placement((0, 0, 0.1), (0.5, 0, 0)))
        r = Robot.from_dh(t)
        for q in ([0.1, 0.2], [0.4, -0.9]):
            assert np.abs(r.fk(q) - t.fk(q)).max() < 1e-12
            assert np.abs(r.frame_pose(q, "frame1") - t.frames(q)[1]).max() < 1e-12


def _doc():
    return DHTable.load(default_table_path()).to_dict()


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d.update(convention="craig"), "convention"),
        (lambda d: d["joint"][2].update(type="helical"), r"joint\[2\] \('joint3'\)\.type"),
        (lambda d: d["joint"][1].pop("d"), r"joint\[1\] \('joint2'\)\.d: missing"),
        (lambda d: d["joint"][0].update(alpha=float("nan")), r"joint1'\)\.alpha: must be finite"),
        (lambda d: d["joint"][0].update(a="x"), r"joint1'\)\.a: must be a number"),
        (lambda d: d["joint"][6].update(lower=0.1, upper=0.0), r"joint7'\)\.lower: lower limit"),
        (lambda d: d.update(joint=[]), "no joints"),
        (lambda d: d["joint"][1].update(name="joint1"), "duplicate joint name"),
        (lambda d: d.update(colour="red"), "unknown key"),
        (lambda d: d["base"].update(xyz=[0, 0]), "base.xyz"),
    ],
)
def test_bad_tables_name_joint_and_field(mutate, match):
    d = _doc()
    mutate(d)
    with pytest.raises(InvalidInput, match=match):
        DHTable.from_dict(d)


def test_bad_table_files(tmp_path):
    with pytest.raises(InvalidInput, match="no such DH table"):
        DHTable.load(tmp_path / "none.toml")
    p = tmp_path / "broken.toml"
    p.write_text("convention = \n")
    with pytest.raises(InvalidInput, match="not valid TOML"):
        DHTable.load(p)


def test_urdf_has_geometry_and_named_links(robot):
    names = robot.frame_names
    for n in ["base_link", *[f"link{i}" for i in range(1, 8)], "tool", "frame6"]:
        assert n in names
    import pinocchio as pin

    geom = pin.buildGeomFromUrdf(robot.model, str(default_urdf_path()), pin.GeometryType.COLLISION)
    assert geom.ngeoms >= 7
