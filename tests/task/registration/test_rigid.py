"""The closed-form rigid registration against a known transform, scipy's Kabsch, and the mirrored case."""

import numpy as np
import pytest
from oracles.fiducials import ROTATION, TRANSLATION, noisy_robot, octahedron, scattered, to_robot
from scipy.spatial.transform import Rotation

from robosculpt.errors import InvalidInput
from robosculpt.task.registration import batched_rotations, register


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_free_fiducials_are_registered_exactly(seed):
    image = scattered(seed, n=3 + seed)
    R = Rotation.random(random_state=seed).as_matrix()
    t = np.array([0.3, -0.2, 0.5]) * seed
    fit = register(image, to_robot(image, R, t))
    np.testing.assert_allclose(fit.rotation, R, atol=1e-12)
    np.testing.assert_allclose(fit.translation, t, atol=1e-12)
    assert fit.fre < 1e-12 and np.all(fit.residuals < 1e-12)
    target = np.array([[10.0, -80.0, 5.0]])
    np.testing.assert_allclose(fit.apply(target), to_robot(target, R, t), atol=1e-12)
    np.testing.assert_allclose(fit.inverse(fit.apply(target)), target, atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_a_noisy_fit_is_scipys_kabsch_rotation(seed):
    """scipy's align_vectors (an independent Kabsch) of the centred points: the same rotation."""
    image = scattered(seed)
    robot = noisy_robot(image, 0.0005, seed)
    fit = register(image, robot)
    a, b = image * 1e-3, robot
    kabsch, _ = Rotation.align_vectors(b - b.mean(0), a - a.mean(0))
    np.testing.assert_allclose(fit.rotation, kabsch.as_matrix(), atol=1e-10)
    # the residuals are those of the fit, and their RMS is the FRE
    np.testing.assert_allclose(fit.residuals, np.linalg.norm(a @ fit.rotation.T + fit.translation - b, axis=1), atol=1e-15)
    assert fit.fre == pytest.approx(np.sqrt(np.mean(fit.residuals**2)), rel=1e-12)


def test_noise_is_recovered_within_its_expected_error():
    """At the fiducials' centroid the fit's error is the noise's mean, exactly: its mean square over many
    seeded trials is FLE^2 / N (chi-square of 3 N_trials degrees of freedom: 4 % at 3 sigma for 1000)."""
    image, fle = scattered(7, n=6), 0.0003
    centroid = image.mean(0, keepdims=True)
    sq, angle = [], []
    for seed in range(1000):
        fit = register(image, noisy_robot(image, fle, 100 + seed))
        sq.append(np.sum((fit.apply(centroid) - to_robot(centroid)) ** 2))
        angle.append(Rotation.from_matrix(fit.rotation @ ROTATION.T).magnitude())
    assert np.mean(sq) == pytest.approx(fle**2 / 6, rel=0.06)
    # the rotation error: FLE / spread scale (here 0.3 mm over ~50 mm: ~ 6 mrad), never a wrong solution
    spread = np.sqrt(np.mean(np.sum((image - centroid) ** 2, axis=1))) * 1e-3
    assert np.max(angle) < 10 * fle / spread


def test_the_map_goes_from_image_mm_to_robot_m():
    fit = register(octahedron(), to_robot(octahedron()))
    np.testing.assert_allclose(fit.apply([0.0, 0.0, 0.0]), TRANSLATION, atol=1e-12)
    np.testing.assert_allclose(fit.apply([1000.0, 0.0, 0.0]), TRANSLATION + ROTATION[:, 0], atol=1e-12)


def test_mirrored_fiducials_are_refused():
    image = scattered(4)
    mirrored = image * np.array([1.0, -1.0, 1.0])  # the image flipped along A-P
    with pytest.raises(InvalidInput) as err:
        register(mirrored, to_robot(image), fle=0.0002)
    assert "mirrored" in err.value.message and "reflection" in err.value.message


@pytest.mark.parametrize("seed", range(4))
def test_the_reflected_fre_is_the_best_reflections(seed):
    """The best reflection's RMS residual from the singular values (total - 2 (s1 + s2 - s3)) against brute force:
    scipy's Kabsch rotation of the image flipped along x, the flip composed back (any reflection is one)."""
    image = scattered(seed)
    robot = noisy_robot(image, 0.001, seed)
    fit = register(image, robot)
    flipped = image * 1e-3 * np.array([-1.0, 1.0, 1.0])
    rot, _ = Rotation.align_vectors(robot - robot.mean(0), flipped - flipped.mean(0))
    moved = (flipped - flipped.mean(0)) @ rot.as_matrix().T + robot.mean(0)
    brute = np.sqrt(np.mean(np.sum((moved - robot) ** 2, axis=1)))
    assert fit.reflected_fre == pytest.approx(brute, rel=1e-9)
    assert fit.reflected_fre > 10 * fit.fre  # a 3-D layout: its mirror does not fit


@pytest.mark.parametrize("seed", range(12))
def test_noisy_coplanar_fiducials_are_a_rotation(seed):
    """Four fiducials in one plane: noise makes the best orthogonal fit a reflection about half the time; the sign
    correction takes the best rotation (scipy's Kabsch, a proper rotation by construction), never refused."""
    rng = np.random.default_rng(seed)
    image = np.column_stack([rng.uniform(-50, 50, (4, 2)), np.zeros(4)])
    robot = noisy_robot(image, 0.0005, seed)
    fit = register(image, robot, fle=0.0005)
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0, abs=1e-12)
    a = image * 1e-3
    kabsch, _ = Rotation.align_vectors(robot - robot.mean(0), a - a.mean(0))
    np.testing.assert_allclose(fit.rotation, kabsch.as_matrix(), atol=1e-9)


@pytest.mark.parametrize("n", [3, 4])
def test_noise_free_coplanar_fiducials_are_a_rotation_not_a_reflection(n):
    """Coplanar fiducials without noise (three always are) fit a rotation and a reflection alike, to rounding: which
    one the SVD's sign picks is the machine's last bit, and neither may read as mirrored (FLE 0)."""
    for seed in range(40):
        rng = np.random.default_rng(seed)
        image = np.column_stack([rng.uniform(-50, 50, (n, 2)), np.zeros(n)])
        R = Rotation.random(random_state=seed).as_matrix()
        fit = register(image, to_robot(image, R, np.array([0.1, 0.2, 0.3])))
        np.testing.assert_allclose(fit.rotation, R, atol=1e-12)
        assert fit.fre < 1e-14


def test_some_coplanar_seeds_needed_the_correction():
    """The test above reaches the corrected branch: det(V U^T) < 0 for some of its seeds."""
    dets = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        image = np.column_stack([rng.uniform(-50, 50, (4, 2)), np.zeros(4)]) * 1e-3
        robot = noisy_robot(image * 1e3, 0.0005, seed)
        u, _, vt = np.linalg.svd((image - image.mean(0)).T @ (robot - robot.mean(0)))
        dets.append(np.linalg.det(vt.T @ u.T))
    assert min(dets) < 0 < max(dets)


@pytest.mark.parametrize(("image", "robot"), [(np.zeros((2, 3)), np.zeros((2, 3))), (np.zeros((4, 3)), np.zeros((3, 3)))])
def test_too_few_or_mismatched_points_are_refused(image, robot):
    with pytest.raises(InvalidInput):
        register(image, robot)


def test_batched_rotations_are_proper_and_optimal():
    rng = np.random.default_rng(5)
    h = rng.normal(size=(200, 3, 3))
    R = batched_rotations(h)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    # optimal: no random rotation does better on trace(R H)
    best = np.einsum("dij,dji->d", R, h)
    others = Rotation.random(500, random_state=6).as_matrix()
    assert np.all(best[:, None] >= np.einsum("kij,dji->dk", others, h) - 1e-12)
