"""The distance fields' transform (issue 23, item 5): exact, against brute force, scipy and trimesh's exact distances.

Oracles: the brute-force minimum over every voxel of the set (small grids), scipy's ``distance_transform_edt``
(another implementation of the same exact transform: the integers are the same, so the metres are equal bit for
bit), and trimesh's exact signed distance to the cavity's wall and to the nerve (the fields' documented accuracy,
half a voxel's diagonal, everywhere in the grid and with the sign right deep inside the bone too).
"""

import numpy as np
import pytest
import trimesh
from oracles import nearest_faces
from scipy.ndimage import distance_transform_edt

from robosculpt.task import load_spec
from robosculpt.task.mesh.distance_field import cavity_fields, occupancy, signed_distance
from robosculpt.task.mesh.spec import FIELD_MARGIN, FIELD_PITCH

RNG = np.random.default_rng(23)


def brute_force(mask, pitch):
    """min over the voxels of the other kind of the centre-to-centre distance, less half a voxel, signed."""
    idx = np.argwhere(np.ones(mask.shape, bool))
    inside, outside = np.argwhere(mask), np.argwhere(~mask)
    out = np.empty(len(idx))
    for n, p in enumerate(idx):
        other = outside if mask[tuple(p)] else inside
        d = np.sqrt(((other - p) ** 2).sum(axis=1).min())
        out[n] = -(d - 0.5) if mask[tuple(p)] else d - 0.5
    return out.reshape(mask.shape) * pitch


def scipy_field(mask, pitch):
    return np.where(mask, -(distance_transform_edt(mask) - 0.5), distance_transform_edt(~mask) - 0.5) * pitch


@pytest.mark.parametrize("shape", [(6, 5, 7), (1, 9, 4), (11, 1, 1), (4, 4, 13)])
@pytest.mark.parametrize("density", [0.03, 0.5, 0.95])
def test_the_transform_is_the_brute_force_distance(shape, density):
    mask = RNG.random(shape) < density
    mask.flat[0], mask.flat[-1] = True, False  # both kinds present
    got = signed_distance(mask, 2e-4)
    # the same integers under the same sqrt: equal up to the last bit of the brute force's float sum
    np.testing.assert_allclose(got, brute_force(mask, 2e-4), rtol=0, atol=1e-18)
    assert np.array_equal(got, scipy_field(mask, 2e-4))


def test_a_2d_mask_and_the_empty_and_full_sets():
    mask = RNG.random((17, 23)) < 0.2
    assert np.array_equal(signed_distance(mask, 1e-3), scipy_field(mask, 1e-3))
    assert np.array_equal(signed_distance(np.zeros((3, 4, 5), bool), 1e-3, empty=np.inf), np.full((3, 4, 5), np.inf))
    assert (signed_distance(np.ones((3, 4, 5), bool), 1e-3) < 0).all()


def test_large_sparse_and_dense_sets_equal_scipy_bit_for_bit():
    # lines with no set voxel at all (the envelope's empty case) and lines wholly in the set (skipped)
    mask = np.zeros((60, 45, 50), bool)
    mask[RNG.integers(0, 60, 7), RNG.integers(0, 45, 7), RNG.integers(0, 50, 7)] = True
    assert np.array_equal(signed_distance(mask, 2e-4), scipy_field(mask, 2e-4))
    assert np.array_equal(signed_distance(~mask, 2e-4), scipy_field(~mask, 2e-4))
    slab = np.zeros((40, 30, 20), bool)
    slab[:, :, :12] = True
    slab[5:30, 4:25, 3:15] = False  # a box cavity in a slab of bone
    assert np.array_equal(signed_distance(slab, 2e-4), scipy_field(slab, 2e-4))


@pytest.fixture(scope="module")
def mastoid_fields():
    spec = load_spec("mastoid")
    return spec, cavity_fields(spec.cavity, pitch=FIELD_PITCH, margin=FIELD_MARGIN)


def test_mastoid_fields_are_those_of_scipys_transform(mastoid_fields):
    """The shipped plan is unchanged: its fields are scipy's transform's bit for bit (so are its layers, path and axes)."""
    spec, fields = mastoid_fields
    g = fields.grid
    X, Y = np.meshgrid(g.axis(0), g.axis(1), indexing="ij")
    bone = ~fields.inside & (g.axis(2)[None, None, :] <= spec.cavity.skull_height(X, Y)[:, :, None])
    assert np.array_equal(fields.bone, scipy_field(bone, g.pitch))
    top = int(np.flatnonzero(g.axis(2) <= 0.0)[-1])
    assert np.array_equal(fields.opening, -scipy_field(fields.inside[:, :, top], g.pitch))
    (values, _, cgrid), nerve = fields.critical[0], spec.cavity.critical[0]
    mask = occupancy(trimesh.Trimesh(spec.cavity.to_local(nerve.vertices), nerve.faces, process=False), cgrid)
    assert np.array_equal(values, scipy_field(mask, g.pitch))


def test_mastoid_fields_against_trimesh_everywhere_in_the_grid(mastoid_fields):
    spec, fields = mastoid_fields
    g, cav = fields.grid, spec.cavity
    top = g.origin + g.pitch * (np.array(g.shape) - 1)
    local = g.origin + RNG.random((3000, 3)) * (top - g.origin)
    local = local[local[:, 2] < -4 * g.pitch]  # below the opening (above it the distance is closed-form)
    world = cav.to_world(local)
    # the bone's exact signed distance: + in the cavity (to the wall's faces, the cap excluded), - in the bone (to
    # the nearer of the cavity and the air above the skull's plane z = a x + b y + c)
    cap = cav.local_vertices[cav.faces][:, :, 2].min(axis=1) > -2e-5
    wall = trimesh.Trimesh(cav.vertices, cav.faces[~cap], process=False)
    _, dist, _ = nearest_faces.closest_point(wall, world)
    a, b, _ = cav.skull
    to_skull = (cav.skull_height(local[:, 0], local[:, 1]) - local[:, 2]) / np.sqrt(1 + a * a + b * b)
    exact = np.where(cav.trimesh().contains(world), dist, -np.minimum(dist, to_skull))
    got = fields.bone_distance(local)
    assert (np.sign(got) == np.sign(exact))[np.abs(exact) > g.pitch].all()  # the sign, deep inside the bone too
    assert np.abs(got - exact).max() < g.pitch * np.sqrt(3) / 2 + 1e-5
    assert exact.min() < -2e-3 and exact.max() > 2e-3  # deep in the bone and deep in the cavity: no band
    nerve = cav.critical[0]
    exact_n = -nearest_faces.signed_distance(nerve.trimesh(), world)  # trimesh: + inside; here + outside
    got_n = fields.critical_clearance(local) + nerve.margin
    assert np.abs(got_n - exact_n).max() < g.pitch * np.sqrt(3) / 2 + 1e-5
