"""Fitzpatrick, West & Maurer's predicted TRE and FRE against a hand computation and against re-registration
under sampled noise (the Monte Carlo's own batched SVD, and a plain loop of single fits for the FRE)."""

import numpy as np
import pytest
from oracles.fiducials import elongated, noisy_robot, octahedron, octahedron_tre, scattered, to_robot

from robosculpt.task.registration import (
    check_fiducials,
    draw_registrations,
    expected_fre,
    fiducial_layout,
    monte_carlo_tre,
    predicted_tre,
    register,
    structure_tre,
    target_errors,
    tre_covariance,
)

FLE = 0.0003


def fiducials(image, fle=FLE):
    return check_fiducials(image, to_robot(image), fle)


def test_the_octahedron_by_hand():
    targets = np.array([[0.0, 0, 0], [60, 0, 0], [30, -40, 20], [0, 0, 150]])
    np.testing.assert_allclose(predicted_tre(octahedron(60), FLE, targets), octahedron_tre(FLE, 60, targets), rtol=1e-12)
    # at the centroid: FLE / sqrt(N)
    assert predicted_tre(octahedron(60), FLE, [0.0, 0, 0]) == pytest.approx(FLE / np.sqrt(6), rel=1e-12)


def test_the_layout_of_the_octahedron():
    lay = fiducial_layout(octahedron(60))
    np.testing.assert_allclose(lay.f2, 2 * 0.06**2 / 3, rtol=1e-12)
    np.testing.assert_allclose(lay.centroid, 0, atol=1e-15)


def test_the_covariances_trace_is_the_formula():
    image = scattered(3)
    targets = scattered(9, n=20, extent_mm=(150, 150, 150))
    cov = tre_covariance(image, FLE, targets)
    np.testing.assert_allclose(np.sqrt(np.trace(cov, axis1=1, axis2=2)), predicted_tre(image, FLE, targets), rtol=1e-12)


LAYOUTS = {
    "octahedron": octahedron(50),
    "scattered 0": scattered(0),
    "scattered 1": scattered(1, n=5),
    "scattered 2": scattered(2, n=12),
    "elongated 0": elongated(0),
    "elongated 1": elongated(1, n=5),
}


@pytest.mark.parametrize("name", list(LAYOUTS))
def test_the_prediction_is_within_ten_percent_of_the_monte_carlo(name):
    """At the centroid, inside the layout, and out to 2.5 times its extent (a cavity beside the fiducials)."""
    image = LAYOUTS[name]
    centre = image.mean(0)
    rng = np.random.default_rng(11)
    targets = np.vstack([centre, centre + rng.normal(scale=40, size=(6, 3)), centre + [150.0, 0, 0], centre + [0, 0, 120.0]])
    draws = draw_registrations(fiducials(image), 10_000, seed=list(LAYOUTS).index(name))
    mc = monte_carlo_tre(draws, targets)
    predicted = predicted_tre(image, FLE, targets)
    np.testing.assert_allclose(predicted, mc, rtol=0.10)
    # the first-order formula is much better than 10 % here (FLE is 0.3 mm on a layout of centimetres)
    assert np.max(np.abs(predicted / mc - 1)) < 0.05


def test_the_covariance_against_the_monte_carlo_across_an_elongated_layout():
    """Across the bar the error is several times larger than along it: the covariance's directions, sampled."""
    image = elongated(2)
    target = image.mean(0) + [120.0, 0.0, 0.0]  # beyond the bar's end: rotations about y and z swing it
    draws = draw_registrations(fiducials(image), 20_000, seed=4)
    e = target_errors(draws, target[None])[:, 0]
    sampled = np.cov(e.T)
    predicted = draws.nominal.rotation @ tre_covariance(image, FLE, target) @ draws.nominal.rotation.T
    w = np.linalg.eigvalsh(predicted)
    assert w[-1] > 10 * w[0]
    np.testing.assert_allclose(sampled, predicted, atol=0.05 * w[-1])


@pytest.mark.parametrize("n", [3, 4, 6, 10])
def test_the_fre_expectation_against_sampling(n):
    """<FRE^2> = (1 - 2/N) FLE^2: single fits in a loop (not the batched SVD); 2000 trials of 3N - 6 degrees
    of freedom each (the chi-square's relative sd sqrt(2 / (2000 (3N - 6)))): within 5 %."""
    image = scattered(20 + n, n=n)
    fre2 = [register(image, noisy_robot(image, FLE, seed)).fre ** 2 for seed in range(2000)]
    assert np.mean(fre2) == pytest.approx(expected_fre(n, FLE) ** 2, rel=0.05)


def test_a_structures_nearest_point_centroid_and_largest():
    image = octahedron(60)
    structure = np.array([[100.0, 0, 0], [120.0, 0, 0], [140.0, 0, 0]])
    cavity = np.array([[80.0, 0, 0], [70.0, 5, 0]])
    s = structure_tre(image, FLE, structure, cavity)
    np.testing.assert_array_equal(s.nearest_point, [100.0, 0, 0])
    assert s.nearest == pytest.approx(octahedron_tre(FLE, 60, [100.0, 0, 0]), rel=1e-12)
    assert s.centroid == pytest.approx(octahedron_tre(FLE, 60, [120.0, 0, 0]), rel=1e-12)
    assert s.largest == pytest.approx(octahedron_tre(FLE, 60, [140.0, 0, 0]), rel=1e-12)
