"""Finishing rings and the floor's step (issue 23): what z-level layers leave on a wall, against closed forms.

Oracles: two balls of radius r tangent to a wall at a from the access plane, their layers d apart, touch it
d / sin a apart and leave sqrt(r^2 + (d / 2 sin a)^2) - r of bone at the wall midway (the residual thickness the
cut's map shows); passes s apart over a flat floor leave a ridge r - sqrt(r^2 - s^2 / 4) high. The residual is
measured by the cut simulation of the planned path (its columns), not by the planner.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from oracles.task_docs import layered_doc
from shapely.geometry import Polygon

from robosculpt import schema
from robosculpt.analysis.cut.columns import sweep_columns
from robosculpt.analysis.cut.scene import CutScene
from robosculpt.analysis.cut.simulate import simulate_cut
from robosculpt.errors import InvalidInput
from robosculpt.task import spec_from_dict
from robosculpt.task.mesh.finishing import FINISH_CUSP, floor_step

R = 1.5e-3  # the documents' burr radius (m)


def _revolved(tmp_path, outline_mm, name):
    ring = Polygon(outline_mm).exterior.segmentize(0.25)  # vertices down the wall, where the residual is read
    solid = trimesh.creation.revolve(np.asarray(ring.coords)[:-1], sections=128)
    if solid.volume < 0:
        solid.invert()
    path = tmp_path / f"{name}.stl"
    solid.export(path)
    return path


def _cone(tmp_path):
    """A frustum whose wall is 30 degrees from the access plane: radius 12 mm at the opening, 5 mm deep."""
    depth = 5.0
    bottom = 12.0 - depth / math.tan(math.radians(30.0))
    return _revolved(tmp_path, [(0.0, 0.0), (12.0, 0.0), (bottom, -depth), (0.0, -depth)], "cone")


def _planned(tmp_path, file, rings):
    return spec_from_dict(layered_doc(file, finish_rings=rings), f"finish{rings}")


def _wall_residual(spec, file):
    """The simulated residual (m) on the cone's wall between 2 and 3.3 mm deep (where the layers at 1, 2 and 3 mm
    touch it, away from the rim and the floor), along the planned centres with the tool upright."""
    tp = spec.layer_plan.toolpath
    mesh = trimesh.load(file)
    tool = np.array([R, 0.8e-3, 0.03, 0.5, 1e-3, 3e-3, 0.05])
    scene = CutScene(
        np.asarray(mesh.vertices) * 1e-3, np.asarray(mesh.faces), np.eye(3), np.zeros(3), np.zeros(3), (), tool, tp.heights
    )
    dense = [tp.points[0]]
    for a, b in zip(tp.points[:-1], tp.points[1:], strict=True):  # 0.05 mm apart, as a timed path samples them
        k = max(int(np.ceil(np.linalg.norm(b - a) / 5e-5)), 1)
        dense.extend(a + (b - a) * (np.arange(1, k + 1)[:, None] / k))
    centres = np.asarray(dense)
    n = len(centres)
    res = simulate_cut(scene, np.linspace(0.0, 1.0, n), centres, np.tile([0.0, 0.0, -1.0], (n, 1)), voxel=5e-5)
    z = np.asarray(mesh.vertices)[:, 2] * 1e-3
    return res.wall_thickness[(z < -2.0e-3) & (z > -3.3e-3)]


@pytest.mark.slow
def test_a_finishing_ring_cuts_the_cusps_of_a_shallow_wall_to_their_closed_form(tmp_path):
    """30 degree wall, 1 mm layers: the layers alone leave sqrt(r^2 + (d / 2 sin a)^2) - r = 0.30 mm midway between
    their contacts; one finishing ring between them halves d: 0.08 mm (each plus up to the planner's 0.05 mm
    tolerance off the wall, and the 0.125 mm spacing of the wall's vertices that read it)."""
    file = _cone(tmp_path)
    left = lambda d: math.sqrt(R**2 + (d / (2 * math.sin(math.radians(30.0)))) ** 2) - R  # noqa: E731
    bare = _wall_residual(_planned(tmp_path, file, 0), file)
    finished = _wall_residual(_planned(tmp_path, file, 1), file)
    assert left(1e-3) - 1e-5 <= bare.max() <= left(1e-3) + 5e-5
    assert left(5e-4) - 1e-5 <= finished.max() <= left(5e-4) + 5e-5
    assert finished.mean() < 0.6 * bare.mean()  # both over the same ~0.04 mm stand-off


def test_a_vertical_wall_gets_no_finishing_ring(tmp_path):
    """A cylinder: the layers 1 mm apart leave sqrt(r^2 + (d / 2)^2) - r = 0.08 mm on its wall, under the 0.1 mm
    a finishing ring is milled for: no ring between layers. Only the wall's top gets one: the first layer's ball,
    1 mm below the opening's plane, reaches sqrt(r^2 - d^2) = 1.12 mm of its 1.5 mm there (0.38 mm left); a ring
    midway leaves r - sqrt(r^2 - (d / 2)^2) = 0.09 mm. The 30 degree cone gets a ring in every gap."""
    cylinder = _revolved(tmp_path, [(0.0, 0.0), (8.0, 0.0), (8.0, -4.0), (0.0, -4.0)], "cylinder")
    assert math.sqrt(R**2 + 0.5e-3**2) - R < FINISH_CUSP
    assert R - math.sqrt(R**2 - 1e-3**2) > FINISH_CUSP > R - math.sqrt(R**2 - 0.5e-3**2)
    plain, finished = (_planned(tmp_path, cylinder, k).layer_plan.toolpath for k in (0, 1))
    np.testing.assert_allclose(plain.heights, [-1e-3, -2e-3, -2.438e-3], atol=1e-6)
    np.testing.assert_allclose(finished.heights, [-0.5e-3, *plain.heights], atol=1e-12)
    cone = _planned(tmp_path, _cone(tmp_path), 1).layer_plan.toolpath
    layers = _planned(tmp_path, _cone(tmp_path), 0).layer_plan.toolpath.heights
    np.testing.assert_allclose(layers, [-1e-3, -2e-3, -3e-3, -3.4375e-3], atol=1e-12)  # the bottom 0.44 mm lower
    # a ring midway in each whole gap; none in the bottom's (under half a layer: proportionally none)
    np.testing.assert_allclose(cone.heights, [-0.5e-3, -1e-3, -1.5e-3, -2e-3, -2.5e-3, -3e-3, -3.4375e-3], atol=1e-12)


def test_passes_at_the_floor_step_leave_the_finishing_cusp_on_a_flat_floor():
    """Straight passes floor_step(r) apart, their balls touching a flat floor: midway between two of them the
    simulation's columns keep the bone up to FINISH_CUSP above the floor and have removed it above (to a voxel)."""
    step = floor_step(R)
    box = trimesh.creation.box(extents=(12e-3, 12e-3, 4e-3))
    box.apply_translation((0.0, 0.0, -2e-3))
    tool = np.array([R, 0.8e-3, 0.03, 0.5, 1e-3, 3e-3, 0.05])
    scene = CutScene(
        np.asarray(box.vertices), np.asarray(box.faces), np.eye(3), np.zeros(3), np.zeros(3), (), tool, np.array([-2.5e-3])
    )
    y = np.linspace(-3e-3, 3e-3, 400)
    passes = [np.column_stack([np.full(len(y), x), y, np.full(len(y), -4e-3 + R)]) for x in (-step, 0.0, step)]
    centres = np.vstack([passes[0], passes[1][::-1], passes[2]])
    voxel = 2e-5
    cols = sweep_columns(scene, centres, np.ones(len(centres), dtype=bool), voxel)
    ridge = -4e-3 + FINISH_CUSP
    probe = np.array([[step / 2, 0.0, ridge - 2 * voxel], [step / 2, 0.0, ridge + 2 * voxel], [0.0, 0.0, -4e-3 + voxel]])
    np.testing.assert_array_equal(cols.removed(probe), [False, True, True])


@pytest.mark.parametrize("value", [-1, 1.5, True, 9])
def test_a_bad_number_of_finishing_rings_is_refused(tmp_path, value):
    file = _revolved(tmp_path, [(0.0, 0.0), (8.0, 0.0), (8.0, -4.0), (0.0, -4.0)], "cylinder")
    with pytest.raises(InvalidInput) as err:
        spec_from_dict(layered_doc(file, finish_rings=value), "bad")
    assert err.value.field == "tool.finish_rings"


def test_the_task_file_records_nothing_new():
    """The finishing layers are layers: the schema's arrays are unchanged (no new name)."""
    assert "finish_rings" not in schema.TOOL_DIM_NAMES
