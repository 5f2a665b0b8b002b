"""Study parameters, a tagged union: each kind's edit of a design against an independent oracle (the DH table
edited by the model's own API, the URDF read with ElementTree, the tool pose of the moved base, the cone's
rotation written out with cos and sin), and one error line for a name or a kind no class has."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import msgspec
import numpy as np
import pytest
from oracles.study import write_study

from robosculpt._resources import default_table_path
from robosculpt.analysis.study import KINDS, Study, build_design
from robosculpt.analysis.study.parameters import FORMS, from_builtins
from robosculpt.errors import InvalidInput
from robosculpt.model import DHTable, Robot
from robosculpt.model.urdf_gen import dh_to_urdf

VALUE = 0.0123  # m or rad: far from every default, exact in binary to 1e-16 of itself


def _study(tmp_path: Path, name: str, lower: float = -0.5, upper: float = 0.5, robot: str = "") -> Study:
    """The test study with its first parameter (joint3.d) replaced by ``name``."""
    path = write_study(tmp_path, method="random")
    text = path.read_text().replace(
        'name = "joint3.d"\nlower = 0.06\nupper = 0.10', f'name = "{name}"\nlower = {lower}\nupper = {upper}'
    )
    path.write_text(robot + text)
    return Study.load(path)


def _urdf_joint(urdf: str, name: str) -> ET.Element:
    joint = ET.fromstring(urdf).find(f"joint[@name='{name}']")
    assert joint is not None
    return joint


def _table() -> DHTable:
    return DHTable.load(default_table_path())


@pytest.mark.parametrize("field", ["d", "a", "alpha", "theta"])
def test_a_dh_field_sets_exactly_that_field(tmp_path: Path, field: str) -> None:
    study = _study(tmp_path, f"joint3.{field}")
    assert type(study.parameters[0]).__name__ == "DHField"
    design = build_design(study, (VALUE, 0.01))
    expected = _table().with_joint("joint3", **{field: VALUE})
    assert design.table == expected
    assert design.urdf == dh_to_urdf(expected)


def test_a_limit_sets_the_dh_table_or_the_urdf(tmp_path: Path) -> None:
    study = _study(tmp_path, "joint2.upper", 1.0, 2.0)
    assert type(study.parameters[0]).__name__ == "JointLimit"
    assert build_design(study, (1.5, 0.01)).table == _table().with_joint("joint2", upper=1.5)
    urdf = _study(tmp_path, "joint2.upper", 1.0, 2.0, robot=f'[robot]\nurdf = "{Robot.default().source}"\n')
    design = build_design(urdf, (1.5, 0.01))
    assert design.table is None
    before = {j.get("name"): j.find("limit") for j in ET.fromstring(urdf.robot.urdf or "").findall("joint")}
    for joint in ET.fromstring(design.urdf).findall("joint"):
        limit, old = joint.find("limit"), before[joint.get("name")]
        if limit is None or old is None:
            continue
        expected = 1.5 if joint.get("name") == "joint2" else float(old.get("upper", "nan"))
        assert float(limit.get("upper", "nan")) == pytest.approx(expected, rel=1e-15), joint.get("name")
        assert float(limit.get("lower", "nan")) == pytest.approx(float(old.get("lower", "nan")), rel=1e-15)


@pytest.mark.parametrize("robot", ["dh", "urdf"])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_a_base_offset_moves_the_tool_by_exactly_that_offset(tmp_path: Path, robot: str, axis: int) -> None:
    header = f'[robot]\nurdf = "{Robot.default().source}"\n' if robot == "urdf" else ""
    study = _study(tmp_path, f"base.xyz.{'xyz'[axis]}", robot=header)
    assert type(study.parameters[0]).__name__ == "BasePose"
    q = Robot.default().q_mid
    before = Robot.default().fk(q)
    after = build_design(study, (VALUE, 0.01)).robot().fk(q)
    shift = np.zeros(3)
    shift[axis] = VALUE  # the base was at the origin, unrotated: the whole arm translates
    np.testing.assert_allclose(after[:3, 3], before[:3, 3] + shift, rtol=0, atol=1e-12)
    np.testing.assert_allclose(after[:3, :3], before[:3, :3], rtol=0, atol=1e-12)


def test_a_base_yaw_turns_the_tool_about_world_z(tmp_path: Path) -> None:
    study = _study(tmp_path, "base.rpy.y")
    q = Robot.default().q_mid
    before, after = Robot.default().fk(q), build_design(study, (VALUE, 0.01)).robot().fk(q)
    c, s = math.cos(VALUE), math.sin(VALUE)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(after[:3, 3], Rz @ before[:3, 3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(after[:3, :3], Rz @ before[:3, :3], rtol=0, atol=1e-12)


def test_a_tool_offset_moves_the_tool_along_its_own_axis(tmp_path: Path) -> None:
    study = _study(tmp_path, "tool.xyz.z")
    assert type(study.parameters[0]).__name__ == "ToolPose"
    design = build_design(study, (VALUE, 0.01))
    assert design.table is not None and design.table.tool.xyz == (0.0, 0.0, VALUE)
    q = Robot.default().q_mid
    before, after = Robot.default().fk(q), design.robot().fk(q)
    np.testing.assert_allclose(after[:3, 3], before[:3, 3] + VALUE * before[:3, 2], rtol=0, atol=1e-12)
    with pytest.raises(InvalidInput, match="a URDF robot's tool cannot vary") as err:
        _study(tmp_path, "tool.xyz.z", robot=f'[robot]\nurdf = "{Robot.default().source}"\n')
    assert err.value.field == "parameter[0].name" and err.value.value == "tool.xyz.z"


def test_the_cavity_kinds_move_every_cone_by_exactly_their_value(tmp_path: Path) -> None:
    plain = _study(tmp_path, "cavity.origin.y")
    assert type(plain.parameters[0]).__name__ == "CavityOffset"
    cone = plain.tasks[0].spec().cone
    moved = build_design(plain, (VALUE, 0.01)).specs[0].cone
    np.testing.assert_allclose(moved.origin, cone.origin + np.array([0.0, VALUE, 0.0]), rtol=0, atol=1e-15)
    assert moved.clearance_margin == 0.01  # the second parameter: cavity.clearance_margin
    tilted = _study(tmp_path, "cavity.tilt.x")
    assert type(tilted.parameters[0]).__name__ == "CavityTilt"
    turned = build_design(tilted, (VALUE, 0.01)).specs[0].cone
    c, s = math.cos(VALUE), math.sin(VALUE)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # about the cone's own x_s: R_s Rx
    np.testing.assert_allclose(turned.rotation, cone.rotation @ Rx, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(turned.origin, cone.origin)
    assert type(tilted.parameters[1]).__name__ == "ClearanceMargin"


def test_an_unknown_name_is_one_line_naming_the_field_the_value_and_the_kinds(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput) as err:
        _study(tmp_path, "cavity.tilt.z")
    line = str(err.value)
    assert "\n" not in line and err.value.field == "parameter[0].name" and err.value.value == "cavity.tilt.z"
    for kind in KINDS:
        assert kind.forms and kind.forms in line, kind
    assert err.value.expected == FORMS


def test_a_kind_round_trips_and_an_unknown_kind_names_the_kinds(tmp_path: Path) -> None:
    study = _study(tmp_path, "base.rpy.p")
    for p in study.parameters:
        assert from_builtins(msgspec.to_builtins(p)) == p
    raw = {**msgspec.to_builtins(study.parameters[0]), "kind": "elbow"}
    with pytest.raises(InvalidInput) as err:
        from_builtins(raw)
    line = str(err.value)
    assert "\n" not in line and err.value.field == "parameter.kind" and err.value.value == "elbow"
    tags = [kind.__struct_config__.tag for kind in KINDS]
    assert len(set(tags)) == len(KINDS) and all(f'"{tag}"' in line for tag in tags), line
