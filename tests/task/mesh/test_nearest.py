"""The planner's closest points on fewer candidate faces (robosculpt/task/mesh/exact.py, which the oracles' queries
use too: tests/oracles/nearest_faces.py) against trimesh's own :func:`trimesh.proximity.closest_point` and signed
distance.

Bit for bit, but where trimesh's pick between two faces within ``tol.merge`` of each other's squared distance rests
on its sort's order among faces at the same distance (a shared vertex's): there each answer is the distance of one of
the point's faces within ``tol.merge`` of the nearest squared distance, counted over every face of the mesh.
"""

import numpy as np
import pytest
import trimesh
from trimesh.constants import tol

from robosculpt._resources import preset_path
from robosculpt.task.mesh.exact import NearestFaces


def meshes():
    box = trimesh.creation.box((0.02, 0.012, 0.008))
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.006)
    slivers = trimesh.creation.cylinder(radius=0.004, height=0.01, sections=96)  # long thin cap triangles
    mastoid = trimesh.load(str(preset_path("mastoid").parent / "mastoid" / "cavity.stl"))
    mastoid.apply_scale(1e-3)
    return {"box": box, "sphere": sphere, "slivers": slivers, "mastoid": mastoid}


@pytest.mark.parametrize("name", ["box", "sphere", "slivers", "mastoid"])
def test_closest_points_are_trimeshs(name):
    mesh = meshes()[name]
    rng = np.random.default_rng(26)
    lo, hi = mesh.bounds
    pad = 0.3 * (hi - lo).max()
    near_surface = mesh.sample(500, seed=3) + rng.normal(0, 2e-4, (500, 3))
    points = np.concatenate([rng.uniform(lo - pad, hi + pad, (1500, 3)), near_surface])
    near = NearestFaces(mesh)
    want = trimesh.proximity.closest_point(mesh, points)
    got = near.closest_point(points)
    moved = np.flatnonzero(got[1] != want[1])
    assert len(moved) <= 0.005 * len(points)
    for i in moved:  # both picks among the faces within tol.merge of the nearest squared distance, over all faces
        close = trimesh.triangles.closest_point(mesh.triangles, np.repeat(points[i : i + 1], len(mesh.faces), 0))
        d2 = ((close - points[i]) ** 2).sum(axis=1)
        assert d2.min() <= got[1][i] ** 2 <= d2.min() + tol.merge * (1 + 1e-9)
        assert d2.min() <= want[1][i] ** 2 <= d2.min() + tol.merge * (1 + 1e-9)
    same = np.setdiff1d(np.arange(len(points)), moved)
    np.testing.assert_array_equal(got[0][same], want[0][same])
    signed = near.signed_distance(points)
    expected = trimesh.proximity.signed_distance(mesh, points)
    np.testing.assert_array_equal(np.sign(signed), np.sign(expected))
    np.testing.assert_array_equal(np.abs(signed[same]), np.abs(expected[same]))
