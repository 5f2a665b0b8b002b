"""A cavity file without ``access``: the normal of its opening (task/mesh/access.py); and ``x_axis``, the access
frame's roll. Oracles: the shipped files' stated access, the mastoid preset's frame, a box's two alike faces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from oracles.task_docs import layered_doc

from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec, preset_path, spec_from_dict
from robosculpt.task.mesh.access import opening_normal
from robosculpt.task.mesh.io import load_volume


@pytest.mark.parametrize("name, smoothing", [("cavity.stl", 0.0), ("cavity.nii.gz", 1.0), ("cavity.nii.gz", 0.0)])
def test_the_shipped_cavity_opens_along_its_stated_access(name, smoothing):
    """The mastoid preset states access = +z; the file's flattest cap says so too, within a degree."""
    mesh = load_volume(preset_path("mastoid").parent / "mastoid" / name, "cavity.file", smoothing=smoothing)
    n = opening_normal(mesh)
    assert float(n @ [0.0, 0.0, 1.0]) > np.cos(np.radians(1.0))


def test_a_tilted_copy_opens_along_the_tilted_access():
    """The shipped mesh turned 35 degrees about (1, 2, 0): its opening's normal turns with it."""
    mesh = load_volume(preset_path("mastoid").parent / "mastoid" / "cavity.stl", "cavity.file")
    turn = trimesh.transformations.rotation_matrix(np.radians(35.0), [1.0, 2.0, 0.0])
    mesh.apply_transform(turn)
    n = opening_normal(mesh)
    assert float(n @ (turn[:3, :3] @ [0.0, 0.0, 1.0])) > np.cos(np.radians(1.0))


def test_a_box_has_two_alike_openings_and_is_refused():
    box = trimesh.creation.box(extents=(10e-3, 8e-3, 6e-3))
    with pytest.raises(InvalidInput, match="two flat faces") as err:
        opening_normal(box)
    assert err.value.field == "cavity.access"


def test_no_access_plans_the_task_the_stated_access_plans(tmp_path):
    """The mastoid's STL without its access line: the same access frame as the preset, to the 2e-5 rad its cap
    is flat to (its tiny facets' float32 vertices tilt them up to 0.03 rad; their area-weighted mean is what counts)."""
    base = preset_path("mastoid").parent
    text = preset_path("mastoid").read_text().replace('file = "mastoid/', f'file = "{base}/mastoid/')
    (tmp_path / "t.toml").write_text(text.replace("access = [0.0, 0.0, 1.0]\n", ""))
    stated, found = load_spec("mastoid").cavity, load_spec(tmp_path / "t.toml").cavity
    np.testing.assert_allclose(found.rotation, stated.rotation, atol=2e-5)
    np.testing.assert_allclose(found.opening_centre, stated.opening_centre, atol=2e-7)


def test_x_axis_turns_the_access_frame_about_the_access(tmp_path):
    """x_axis = the preset's x_s: the same frame; x_axis = -x_s: the frame turned half a turn about z_s (x and y
    negated, z the same); an x_axis along the access is refused."""
    stated = load_spec("mastoid").cavity.rotation
    cone = trimesh.creation.cone(radius=6.0, height=5.0)
    cone.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))  # its apex down, base at z = 0
    cone.export(tmp_path / "c.stl")
    doc = layered_doc(tmp_path / "c.stl")
    plain = spec_from_dict(doc, "c").cavity.rotation
    doc["cavity"]["x_axis"] = (-plain[:, 0]).tolist()
    turned = spec_from_dict(doc, "c").cavity.rotation
    np.testing.assert_allclose(turned, plain @ np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(plain, stated, atol=1e-12)  # the test's placement is the mastoid's
    doc["cavity"]["x_axis"] = (plain[:, 2] * 2.0).tolist()
    with pytest.raises(InvalidInput) as err:
        spec_from_dict(doc, "c")
    assert err.value.field == "cavity.x_axis"
