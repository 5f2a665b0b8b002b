"""The shaft's clearance (issue 23): the planner's figure against exact geometry, where the shaft passes a rim edge.

Oracles: a closed form (a segment's distance to a ball), and trimesh's exact distances to the bone of the
cavity (tests/oracles/exact_plan.py: the wall's faces and the skull's plane outside the opening, minimised
over the shaft's axis by branch and bound), never the planner's distance fields.
"""

import numpy as np
import pytest
import trimesh
from oracles.exact_plan import judge
from oracles.task_docs import layered_doc
from shapely.geometry import Polygon

from robosculpt import schema
from robosculpt.task import spec_from_dict

#: The fields' documented accuracy at their 0.2 mm pitch: half a voxel's diagonal.
FIELD_ACCURACY = 0.2e-3 * np.sqrt(3) / 2


def l_pocket(folder, depth=8.0):
    """An L-shaped pocket with vertical walls, 8 mm deep: with the fields' 3 mm margin a voxel layer lies on its cap."""
    mesh = trimesh.creation.extrude_polygon(Polygon([(0, 0), (16, 0), (16, 6), (6, 6), (6, 16), (0, 16)]), depth)
    mesh.apply_translation([-8.0, -8.0, -depth])
    assert mesh.is_watertight
    mesh.export(folder / "l_pocket.stl")
    return folder / "l_pocket.stl"


def tilted_ellipsoid(folder):
    """A smooth ellipsoid tilted 25 degrees, its top cut off: the shaft leans over its rim."""
    e = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    e.apply_scale([9.0, 6.0, 7.0])
    e.apply_transform(trimesh.transformations.rotation_matrix(np.radians(25.0), [0, 1, 0]))
    e = trimesh.intersections.slice_mesh_plane(e, [0, 0, -1], [0, 0, 2.0], cap=True)
    e.apply_translation([0, 0, -e.bounds[1][2]])
    assert e.is_watertight
    e.export(folder / "ellipsoid.stl")
    return folder / "ellipsoid.stl"


def test_the_minimum_along_an_axis_is_found_between_the_samples():
    """Closed form: the distance to a ball of radius rho at q, min over a segment = |q - segment| - rho."""
    from robosculpt.task.mesh.axis_search import axis_minimum

    rng = np.random.default_rng(23)
    m = 400
    dirs = rng.normal(size=(m, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    q, rho = np.array([0.0, 0.0, 0.0]), 0.0  # a point: the sharpest minimum, as at a rim edge
    lo, hi = 0.001, 0.03
    side = np.cross(dirs, rng.normal(size=(m, 3)))
    side *= rng.uniform(0.0, 0.001, (m, 1)) / np.linalg.norm(side, axis=1, keepdims=True)
    starts = q + side + rng.uniform(lo, hi, (m, 1)) * dirs  # segments passing within 1 mm of q
    exact_lam = np.clip(np.einsum("ij,ij->i", starts - q, dirs), lo, hi)  # p(lam) = s - lam d nearest to q
    exact = np.linalg.norm(starts - exact_lam[:, None] * dirs - q, axis=1) - rho
    res = 5e-5
    got = axis_minimum(lambda p: np.linalg.norm(p - q, axis=1) - rho, starts, dirs, lo, hi, 13, res)
    assert np.all(got >= exact - 1e-15)  # a sampled minimum is never below the true one
    assert np.abs(got - exact).max() <= res / 2
    coarse = axis_minimum(lambda p: np.linalg.norm(p - q, axis=1) - rho, starts, dirs, lo, hi, 13, np.inf)
    assert np.abs(coarse - exact).max() > 5e-4  # 13 samples alone miss it by up to 1.2 mm


@pytest.mark.parametrize("shape", [l_pocket, tilted_ellipsoid])
def test_the_reported_shaft_clearance_is_the_exact_one(shape, tmp_path):
    """Before: the L-pocket's shaft reported -0.87 mm where it is 0.67 mm clear (a bone lid on the opening's voxel
    layer), the ellipsoid's 0.32 mm where it is 0.03 mm (13 samples over 30 mm missing the rim)."""
    spec = spec_from_dict(layered_doc(shape(tmp_path)), shape.__name__)
    task = spec.sample(check=False)
    reported = task.extras[schema.SHAFT_CLEARANCE]
    rng = np.random.default_rng(7)
    pick = np.unique(np.concatenate([np.argsort(reported)[:40], rng.choice(task.n, 160, replace=False)]))
    exact = judge(spec, task, pick)["shaft_all"]
    assert np.abs(reported[pick] - exact).max() <= FIELD_ACCURACY
    assert abs(reported.min() - exact.min()) <= FIELD_ACCURACY
