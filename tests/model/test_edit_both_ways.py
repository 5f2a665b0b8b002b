"""A design edit made in the URDF (``urdf edit``) equals the same edit made in the DH table (``dh edit``
+ ``dh2urdf``): same kinematics, same link geometry (visual and collision), same collision distances."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import random_q

from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt.analysis import CollisionScene, PatientModel
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.model import (
    DHTable,
    GeometryNotMovedWarning,
    Robot,
    edit_urdf,
    is_generated,
    joint_origin,
    load_urdf,
    save_urdf,
    set_joint_origin,
)


def _xyz_for_d(joint: str, d_new: float) -> np.ndarray:
    """The joint origin translation of the committed URDF for d = d_new, read from the file.

    dh2urdf writes joint i's origin as Tx(a_{i-1}) Rx(alpha_{i-1}) Rz(theta_i) Tz(d_i): moving d_i moves the
    origin along the origin's own z axis.
    """
    T = joint_origin(load_urdf(default_urdf_path()), joint)
    d_old = DHTable.load(default_table_path()).joints[int(joint[-1]) - 1].d
    xyz = T[:3, 3] + T[:3, :3] @ np.array([0.0, 0.0, d_new - d_old])
    return np.where(np.abs(xyz) < 1e-15, 0.0, xyz)  # cos(pi/2) residues, as dh2urdf writes them


def _both_ways(tmp_path, joint: str, d: float) -> tuple:
    """(edited URDF path, regenerated URDF path), both made through the CLI."""
    xyz = _xyz_for_d(joint, d)
    edited, table, regenerated = tmp_path / "edited.urdf", tmp_path / "edited.toml", tmp_path / "regenerated.urdf"
    argv = [
        "urdf",
        "edit",
        str(default_urdf_path()),
        "--joint",
        joint,
        "--xyz",
        *(repr(float(v)) for v in xyz),
        "-o",
        str(edited),
    ]
    assert main(argv) == 0
    assert main(["dh", "edit", str(default_table_path()), "--joint", joint, "--d", repr(d), "-o", str(table)]) == 0
    assert main(["dh2urdf", str(table), "-o", str(regenerated)]) == 0
    assert DHTable.load(table) == DHTable.load(default_table_path()).with_joint(joint, d=d)
    return edited, regenerated


def test_joint3_origin_sign_matches_the_file():
    # alpha2 = -pi/2: Rx(-pi/2) takes z to +y, so d3 moves joint3's origin along +y of link2
    assert np.allclose(_xyz_for_d("joint3", 0.13), [0.0, 0.13, 0.0], atol=1e-15)


def _geometry_rows(robot: Robot, kind: str) -> list:
    gm = robot.geometry(kind)
    return [
        (
            o.name,
            o.parentJoint,
            o.parentFrame,
            o.placement.homogeneous,
            type(o.geometry).__name__,
            o.geometry.radius,
            o.geometry.halfLength,
        )
        for o in gm.geometryObjects
    ]


def _same_file_up_to_formatting(a, b, tol=1e-12):
    """Two URDFs hold the same links, geometry (origins, shapes, materials), joints, axes and limits."""
    ua, ub = load_urdf(a), load_urdf(b)
    assert ua == ub  # yourdfpy's structural equality (1e-8)
    assert [link.name for link in ua.robot.links] == [link.name for link in ub.robot.links]
    for la, lb in zip(ua.robot.links, ub.robot.links, strict=True):
        for ga, gb in zip((*la.visuals, *la.collisions), (*lb.visuals, *lb.collisions), strict=True):
            assert ga.name == gb.name
            assert np.abs(ga.origin - gb.origin).max() < tol, ga.name
            assert ga.geometry == gb.geometry, ga.name
        assert len(la.visuals) == len(lb.visuals) and len(la.collisions) == len(lb.collisions)
    for ja, jb in zip(ua.robot.joints, ub.robot.joints, strict=True):
        assert (ja.name, ja.type, ja.parent, ja.child) == (jb.name, jb.type, jb.parent, jb.child)
        assert np.abs(ja.origin - jb.origin).max() < tol, ja.name


@pytest.mark.parametrize(
    "joint,d",
    [
        ("joint3", 0.13),  # longer link2 segment
        ("joint1", 0.10),  # the base segment
        ("joint3", 0.0),  # link2's segment disappears
        ("joint7", 0.02),  # link6 gains a segment (d7 = 0 in the committed table)
    ],
)
def test_urdf_edit_equals_dh_edit(tmp_path, joint, d, task1_spec):
    edited, regenerated = _both_ways(tmp_path, joint, d)
    assert is_generated(load_urdf(edited), edited.read_text())
    _same_file_up_to_formatting(edited, regenerated)
    a, b = Robot.from_urdf(edited), Robot.from_urdf(regenerated)
    rng = np.random.default_rng(31)
    for q in random_q(rng, 100):
        assert np.abs(a.fk(q) - b.fk(q)).max() < 1e-12
        assert np.abs(a.jacobian(q) - b.jacobian(q)).max() < 1e-12
    for kind in ("collision", "visual"):
        rows_a, rows_b = _geometry_rows(a, kind), _geometry_rows(b, kind)
        assert len(rows_a) == len(rows_b)
        for ra, rb in zip(rows_a, rows_b, strict=True):
            assert ra[:3] == rb[:3] and ra[4] == rb[4]
            assert np.abs(ra[3] - rb[3]).max() < 1e-12, ra[0]
            assert abs(ra[5] - rb[5]) < 1e-15 and abs(ra[6] - rb[6]) < 1e-15, ra[0]
    cone = task1_spec.cone
    sa, sb = CollisionScene(a, PatientModel.for_cone(cone, {})), CollisionScene(b, PatientModel.for_cone(cone, {}))
    assert [sa.pair_names(k) for k in range(len(sa.pairs))] == [sb.pair_names(k) for k in range(len(sb.pairs))]
    for q in random_q(np.random.default_rng(32), 100):
        assert np.abs(sa.distances(q) - sb.distances(q)).max() < 1e-9


def test_edit_moves_the_segment_and_back(tmp_path):
    """An edited generated URDF is recognised again (by its header, and without it by its geometry names)."""
    once, twice = tmp_path / "once.urdf", tmp_path / "twice.urdf"
    edit_urdf(default_urdf_path(), once, joint="joint3", xyz=[0.0, 0.13, 0.0])
    segment = next(v for v in load_urdf(once).link_map["link2"].collisions if v.name == "link2_segment")
    assert segment.geometry.cylinder.length == pytest.approx(0.13, abs=1e-15)
    assert np.allclose(segment.origin[:3, 3], [0.0, 0.065, 0.0], atol=1e-15)
    bare = save_urdf(load_urdf(once), tmp_path / "bare.urdf")  # yourdfpy drops the header comment
    assert "Generated by robosculpt" not in bare.read_text() and is_generated(load_urdf(bare))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        edit_urdf(bare, twice, joint="joint3", xyz=[0.0, 0.075, 0.0])
    _same_file_up_to_formatting(twice, default_urdf_path())


def test_rotation_edit_keeps_the_segment(tmp_path):
    """Only the translation of a joint origin moves its parent's segment; the child's geometry turns with it."""
    out = tmp_path / "rot.urdf"
    edit_urdf(default_urdf_path(), out, joint="joint3", rpy=[-1.2, 0.0, 0.0])
    assert load_urdf(out).link_map["link2"] == load_urdf(default_urdf_path()).link_map["link2"]


_HAND_WRITTEN = """<?xml version="1.0"?>
<robot name="two_links">
  <link name="base"><visual name="post"><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></visual>
    <collision name="post"><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision></link>
  <link name="arm"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="shoulder" type="revolute"><origin xyz="0 0 0.1"/><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def _links(path):
    return {link.name: link for link in load_urdf(path).robot.links}


@pytest.mark.parametrize("which", ["hand_written", "ur5"])
def test_foreign_urdf_keeps_its_geometry_and_warns(tmp_path, which):
    if which == "ur5":
        source, joint = _ur5_path(), "elbow_joint"
    else:
        source, joint = tmp_path / "two.urdf", "shoulder"
        source.write_text(_HAND_WRITTEN)
    out = tmp_path / "out.urdf"
    assert not is_generated(load_urdf(source), open(source).read())
    with pytest.warns(GeometryNotMovedWarning, match="not generated by robosculpt: only the origin of joint"):
        edit_urdf(source, out, joint=joint, xyz=[0.0, 0.0, 0.2])
    assert "Generated by robosculpt" not in out.read_text()
    assert np.allclose(joint_origin(load_urdf(out), joint)[:3, 3], [0.0, 0.0, 0.2])
    before, after = _links(source), _links(out)
    assert before.keys() == after.keys()
    for name in before:
        for a, b in zip(
            (*before[name].visuals, *before[name].collisions), (*after[name].visuals, *after[name].collisions), strict=True
        ):
            assert a.name == b.name and np.array_equal(a.origin, b.origin), name
            if a.geometry.mesh is not None:  # written back as the file yourdfpy found
                assert Path(b.geometry.mesh.filename).samefile(_resolve(source, a.geometry.mesh.filename)), name
                b.geometry.mesh.filename = a.geometry.mesh.filename
            assert a.geometry == b.geometry, name
        assert before[name] == after[name], name
    if which == "ur5":
        moved = Robot.from_urdf(out)
        assert [o.name for o in moved.geometry("collision").geometryObjects] == [
            o.name for o in Robot.from_example_robot_data("ur5").geometry("collision").geometryObjects
        ]
    with pytest.warns(GeometryNotMovedWarning):
        set_joint_origin(load_urdf(source), joint, xyz=[0.0, 0.0, 0.3])


def _resolve(urdf, filename):
    """The mesh file a ``package://`` or relative name of ``urdf`` points to."""
    if filename.startswith("package://"):
        return next(p for d in Robot.from_example_robot_data("ur5").package_dirs if (p := Path(d) / filename[10:]).is_file())
    return Path(urdf).parent / filename


def _ur5_path():
    """example-robot-data's UR5 URDF (Robot.from_example_robot_data puts its folder last in package_dirs)."""
    from example_robot_data.robots_loader import ROBOTS

    path = Path(Robot.from_example_robot_data("ur5").package_dirs[-1]) / ROBOTS["ur5"].urdf_filename
    assert path.is_file()
    return path


def test_cli_warns_in_one_line(tmp_path, capsys):
    source = tmp_path / "two.urdf"
    source.write_text(_HAND_WRITTEN)
    assert (
        main(["urdf", "edit", str(source), "--joint", "shoulder", "--xyz", "0", "0", "0.2", "-o", str(tmp_path / "o.urdf")]) == 0
    )
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: warning: ") and "only the origin of joint 'shoulder'" in err[0]
    assert (
        main(
            [
                "urdf",
                "edit",
                str(default_urdf_path()),
                "--joint",
                "joint3",
                "--xyz",
                "0",
                "0.1",
                "0",
                "-o",
                str(tmp_path / "g.urdf"),
            ]
        )
        == 0
    )
    assert capsys.readouterr().err == ""


def test_dh_edit_errors(tmp_path, capsys):
    out = tmp_path / "t.toml"
    table = str(default_table_path())
    for argv, message in [
        (["--joint", "joint9", "--d", "0.1"], "no such joint"),
        (["--joint", "joint3", "--d", "nan"], "joint[2] ('joint3').d: must be finite"),
        (["--joint", "joint3", "--lower", "4"], "lower limit must be below upper limit"),
        (["--joint", "joint3"], "nothing to change"),
        (["--joint", "joint3", "--d", "x"], "invalid float value"),
    ]:
        assert _status(["dh", "edit", table, *argv, "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("robosculpt: error: ") and message in err and err.count("\n") == 1
    assert not out.exists()
    with pytest.raises(InvalidInput, match="no such DH field"):
        DHTable.load(default_table_path()).with_joint("joint3", length=0.1)


def _status(argv):
    """main's exit status, argparse's own errors (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_negative_numbers_in_scientific_notation(tmp_path):
    out = tmp_path / "n.urdf"
    assert main(["urdf", "edit", str(default_urdf_path()), "--joint", "joint3", "--xyz", "0", "-1e-3", "0", "-o", str(out)]) == 0
    assert np.allclose(joint_origin(load_urdf(out), "joint3")[:3, 3], [0.0, -1e-3, 0.0])
    toml = tmp_path / "n.toml"
    assert main(["dh", "edit", str(default_table_path()), "--joint", "joint3", "--d", "-1e-2", "-o", str(toml)]) == 0
    assert DHTable.load(toml).joints[2].d == -0.01


_STL = """solid bracket
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.01 0 0
vertex 0 0.01 0
endloop
endfacet
endsolid bracket
"""


def test_user_mesh_stays_attached_to_its_link(tmp_path):
    """A mesh a user added to a generated link keeps its place in that link's frame; the segment alone moves."""
    (tmp_path / "bracket.stl").write_text(_STL)
    text = default_urdf_path().read_text()
    mesh = (
        '<visual name="bracket"><origin xyz="0.01 0 0.02" rpy="0 0 0.3"/>'
        '<geometry><mesh filename="bracket.stl"/></geometry></visual>'
    )
    at = text.index('<link name="link3">') + len('<link name="link3">')
    source = tmp_path / "with_bracket.urdf"
    source.write_text(text[:at] + mesh + text[at:])
    out = tmp_path / "out.urdf"
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeometryNotMovedWarning)
        edit_urdf(source, out, joint="joint4", xyz=[0.0, 0.1, 0.0])
    before, after = load_urdf(source).link_map["link3"], load_urdf(out).link_map["link3"]
    bracket = [v for v in after.visuals if v.name == "bracket"]
    assert len(bracket) == 1 and np.array_equal(bracket[0].origin, before.visuals[0].origin)
    assert Path(bracket[0].geometry.mesh.filename).samefile(tmp_path / "bracket.stl")
    segment = next(v for v in after.visuals if v.name == "link3_segment")
    assert segment.geometry.cylinder.length == pytest.approx(0.1, abs=1e-15)
    assert [v.name for v in after.visuals] == [v.name for v in before.visuals]
