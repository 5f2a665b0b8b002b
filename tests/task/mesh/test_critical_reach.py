"""A critical structure beyond the cavity's distance-field margin is measured, never given a far-field sentinel."""

import numpy as np
import pytest
import trimesh
from oracles import nearest_faces

from robosculpt import schema
from robosculpt._resources import preset_path
from robosculpt.task import load_spec
from robosculpt.view.text import critical_text


def far_nerve_task(folder, shift_mm):
    """The shipped mastoid with its nerve moved by ``shift_mm`` (the file's mm) out of the cavity's 3 mm field margin."""
    preset = preset_path("mastoid")
    data = preset.parent / "mastoid"
    nerve = trimesh.load(data / "nerve.stl")
    nerve.apply_translation(shift_mm)
    nerve.export(folder / "nerve_far.stl")
    text = preset.read_text().replace('file = "mastoid/cavity.stl"', f'file = "{(data / "cavity.stl").as_posix()}"')
    (folder / "far.toml").write_text(text.replace('file = "mastoid/nerve.stl"', 'file = "nerve_far.stl"'))
    return folder / "far.toml"


@pytest.fixture(scope="module")
def far(tmp_path_factory):
    spec = load_spec(far_nerve_task(tmp_path_factory.mktemp("far"), [0.0, -6.5, 0.0]))
    return spec, spec.sample()


def test_a_nerve_beyond_the_field_margin_gets_its_true_clearance(far):
    spec, task = far
    crit = task.extras[schema.CRITICAL_CLEARANCE]
    nerve = spec.cavity.critical[0]
    mesh = nerve.trimesh()
    # the oracle: trimesh's exact signed distance of the burr's centre and the shaft's points to the nerve
    pick = np.arange(0, task.n, 97)
    burr = -nearest_faces.signed_distance(mesh, task.p[pick]) - spec.tool.burr_radius - nerve.margin
    lam = np.linspace(spec.tool.burr_radius, spec.tool.shaft_length, 7)
    pts = (task.p[pick, None, :] - lam[None, :, None] * task.R[pick, None, :, 2]).reshape(-1, 3)
    shaft = -nearest_faces.signed_distance(mesh, pts).reshape(len(pick), -1) - spec.tool.shaft_radius - nerve.margin
    exact = np.minimum(burr, shaft.min(axis=1))
    # moved 6.5 mm, the nerve lies wholly outside the cavity's 3 mm-margin grid (the old code gave 0.9976 m) and
    # wholly within CRITICAL_REACH of it: its field is measured everywhere
    assert 0.003 < exact.min() < 0.01
    near = exact < 0.01
    assert near.sum() > 10
    # the field's documented accuracy (half a 0.2 mm voxel's diagonal, and the shaft's 7 against 13 points)
    assert np.abs(crit[pick][near] - exact[near]).max() < 3.5e-4
    assert crit.max() < 0.1  # no sample carries the old 1 m far-field value
    assert critical_text(crit).startswith(f"{crit.min():.6g} m")


def test_no_structure_within_reach_is_said_not_measured():
    assert critical_text(np.full(5, np.inf)).startswith("none: no critical structure within 5 mm")
