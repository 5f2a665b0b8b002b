"""A segment's surface smoothed before marching cubes (the cavity's default): closer to the shape the voxels sample,
and a cap at an angle to the grid becomes a plane again. Oracles: the analytic sphere and plane the voxels sample."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosculpt.task.imaging import segment_surface
from robosculpt.task.imaging.segment import Segment
from robosculpt.task.imaging.surface import CAVITY_SMOOTHING


def _ball(radius_mm: float, voxel_mm: tuple[float, float, float]) -> Segment:
    """The voxels whose centres lie within ``radius_mm`` of the origin, on an anisotropic grid centred off-lattice."""
    n = [int(math.ceil(1.4 * radius_mm / v)) for v in voxel_mm]
    axes = [(np.arange(-k, k + 1) + 0.31) * v for k, v in zip(n, voxel_mm, strict=True)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    affine = np.diag([*voxel_mm, 1.0])
    affine[:3, 3] = [a[0] for a in axes]
    return Segment(x**2 + y**2 + z**2 < radius_mm**2, affine, "ball", 1, "", "test")


@pytest.mark.parametrize("voxel", [(0.3, 0.25, 0.4), (0.5, 0.5, 0.5)])
def test_smoothing_brings_a_balls_surface_closer_to_the_sphere(voxel):
    """A 5 mm ball: the staircase's vertices stray from the sphere by a fifth of a voxel (RMS); smoothed at the
    cavity's default, by about half that, the surface moved inwards by sigma^2 / R (sigma in mm: a voxel's)."""
    seg = _ball(5.0, voxel)
    stair = segment_surface(seg, "cavity.segment")
    smooth = segment_surface(seg, "cavity.segment", CAVITY_SMOOTHING)
    assert stair.is_watertight and smooth.is_watertight
    err = [np.linalg.norm(m.vertices * 1e3, axis=1) - 5.0 for m in (stair, smooth)]
    rms = [float(np.sqrt(np.mean(e**2))) for e in err]
    assert rms[1] < 0.6 * rms[0]
    shift = (CAVITY_SMOOTHING * float(np.mean(voxel))) ** 2 / 5.0  # mm, inwards
    assert -1.3 * shift < float(err[1].mean()) < -0.5 * shift


def test_smoothing_makes_a_cap_at_twenty_degrees_to_the_grid_a_plane():
    """A half-space z' < 0 with z' 20 degrees off the grid's z, cut to a slab: the staircase's cap facets point up
    25 degrees off its normal; smoothed, the cap's faces are within 8 degrees of it."""
    tilt = math.radians(20.0)
    normal = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    idx = np.stack(np.meshgrid(*(np.arange(40) - 19.5 for _ in range(3)), indexing="ij"), axis=-1) * 0.4
    inside = (idx @ normal < 0.0) & (np.abs(idx[..., 0]) < 6) & (np.abs(idx[..., 1]) < 6) & (idx[..., 2] > -6)
    affine = np.diag([0.4, 0.4, 0.4, 1.0])
    affine[:3, 3] = -19.5 * 0.4
    seg = Segment(inside, affine, "slab", 1, "", "test")
    for smoothing, limit in ((0.0, None), (CAVITY_SMOOTHING, 8.0)):
        mesh = segment_surface(seg, "cavity.segment", smoothing)
        c = mesh.triangles_center * 1e3
        cap = (np.abs(c @ normal) < 0.4) & (np.abs(c[:, 0]) < 4) & (np.abs(c[:, 1]) < 4)
        angle = np.degrees(np.arccos(np.clip(mesh.face_normals[cap] @ normal, -1, 1)))
        if limit is None:
            assert np.quantile(angle, 0.9) > 15.0  # the staircase
        else:
            assert np.quantile(angle, 0.9) < limit


def test_a_fine_segment_meshed_on_pooled_blocks_keeps_its_sphere_with_far_fewer_triangles():
    """A head from a fine CT is meshed on blocks of voxels up to 1 mm (``coarsest``): a 12 mm ball on a 0.25 x 0.25
    x 0.3 mm grid pooled 4 x 4 x 3. Its vertices stay on the sphere (the blur's sigma is a block: moved in by about
    sigma^2 / R = 0.08 mm), its centre where the voxels put it (a block's centre misplaced by (f - 1) / 2 voxels would
    move it by 0.4 mm), with at least 10 times fewer triangles."""
    seg = _ball(12.0, (0.25, 0.25, 0.3))
    fine = segment_surface(seg, "patient.segment", CAVITY_SMOOTHING)
    coarse = segment_surface(seg, "patient.segment", CAVITY_SMOOTHING, coarsest=1.0)
    assert coarse.is_watertight and len(coarse.faces) * 10 < len(fine.faces)
    r = np.linalg.norm(coarse.vertices * 1e3, axis=1)
    assert np.abs(r - 12.0).max() < 0.25 and abs(np.median(r) - 12.0) < 0.12
    np.testing.assert_allclose(coarse.vertices.mean(axis=0) * 1e3, 0.0, atol=0.05)
    same = segment_surface(seg, "patient.segment", CAVITY_SMOOTHING, coarsest=0.2)  # under a voxel: the grid itself
    assert len(same.faces) == len(fine.faces) and np.array_equal(same.vertices, fine.vertices)
