"""The Monte Carlo check: its draws against single fits, its margin probability against brute force and
against a normal CDF in closed form."""

import numpy as np
import pytest
from oracles.fiducials import elongated, octahedron, scattered, to_robot
from scipy.stats import norm

from robosculpt.errors import InvalidInput
from robosculpt.task.registration import (
    check_fiducials,
    draw_registrations,
    margin_probability,
    monte_carlo_tre,
    register,
    target_errors,
    tre_covariance,
)

FLE = 0.0004


def fiducials(image, fle=FLE):
    return check_fiducials(image, to_robot(image), fle)


def test_each_draw_is_the_single_fit_of_its_noise():
    """The batched SVD against a loop of :func:`register`: the generator draws the (D, N, 3) noise in one call."""
    image = scattered(5)
    f = fiducials(image)
    draws = draw_registrations(f, 300, seed=9)
    noise = np.random.default_rng(9).normal(scale=FLE / np.sqrt(3), size=(300, *image.shape))
    truth = to_robot(image)
    for d in range(0, 300, 7):
        fit = register(image, truth + noise[d])
        np.testing.assert_allclose(draws.rotations[d], fit.rotation, atol=1e-12)
        np.testing.assert_allclose(draws.translations[d], fit.translation, atol=1e-14)


def test_draws_are_seeded():
    f = fiducials(scattered(5))
    a, b, c = (draw_registrations(f, 50, seed=s) for s in (1, 1, 2))
    np.testing.assert_array_equal(a.rotations, b.rotations)
    assert not np.allclose(a.translations, c.translations)


def line(point_m, direction, half_length=0.03, spacing=2e-6):
    s = np.arange(-half_length, half_length + spacing / 2, spacing)
    return point_m + s[:, None] * direction


def test_the_probability_at_the_centroid_is_a_normal_cdf():
    """At the fiducials' centroid the error is the mean of the noise: exactly normal, sigma^2 = FLE^2 / (3 N) per axis.
    A straight path passing at distance D: P(D - e.n - r >= m) = Phi((D - r - m) / sigma) to first order (the
    error along the path does nothing, across it only sigma^2 / 2D, 0.5 % of sigma here)."""
    image = octahedron(50)
    f = fiducials(image)
    draws = draw_registrations(f, 10_000, seed=3)
    target = image.mean(0, keepdims=True)
    sigma = FLE / np.sqrt(3 * 6)
    n = np.array([0.0, 0.6, 0.8])
    along = np.array([1.0, 0.0, 0.0])
    burr, gap = 0.001, 0.002
    for z in (1.0, -0.5, 2.0):
        margin = gap - burr - z * sigma
        path = line(to_robot(target)[0] + gap * n, along)
        check = margin_probability(draws, path, target, margin, burr, name="point")
        assert check.nominal_clearance == pytest.approx(gap - burr, abs=1e-9)
        assert check.probability == pytest.approx(norm.cdf(z), abs=4 * check.stderr + 1e-3)


def test_the_probability_off_the_centroid_uses_the_covariance_along_the_path_normal():
    """An elongated layout, a target beyond its end: the error across the path's direction is Fitzpatrick & West's
    sigma along n, sqrt(n^T Sigma n), far from the isotropic TRE / sqrt(3)."""
    image = elongated(3)
    f = fiducials(image)
    draws = draw_registrations(f, 10_000, seed=5)
    target = image.mean(0) + np.array([[100.0, 0.0, 0.0]])
    cov = draws.nominal.rotation @ tre_covariance(image, FLE, target[0]) @ draws.nominal.rotation.T
    burr, gap = 0.0015, 0.004
    for n in (draws.nominal.rotation @ [0.0, 0.0, 1.0], draws.nominal.rotation @ [0.0, 1.0, 0.0]):
        along = np.cross(n, draws.nominal.rotation @ [1.0, 0.0, 0.0])
        along /= np.linalg.norm(along)
        sigma_n = np.sqrt(n @ cov @ n)
        margin = gap - burr - 1.0 * sigma_n
        check = margin_probability(draws, line(to_robot(target)[0] + gap * n, along), target, margin, burr)
        assert check.probability == pytest.approx(norm.cdf(1.0), abs=4 * check.stderr + 2e-3)


def test_the_candidate_filter_is_exact():
    """Against all pairs: every draw's clearance is the brute-force minimum over the path and the structure."""
    image = scattered(6)
    f = fiducials(image, 0.002)
    draws = draw_registrations(f, 400, seed=8)
    rng = np.random.default_rng(2)
    structure = image.mean(0) + rng.normal(scale=8.0, size=(60, 3))
    centre = to_robot(structure.mean(0, keepdims=True))[0]
    path = centre + 0.012 * rng.normal(size=(500, 3)) + [0.0, 0.0, 0.02]
    burr = 0.001
    check = margin_probability(draws, path, structure, 0.0005, burr)
    moved = draws.apply(structure)
    brute = np.array([np.min(np.linalg.norm(m[:, None, :] - path[None], axis=2)) for m in moved]) - burr
    margin = 0.0005
    exact = np.isclose(check.clearances, brute, rtol=0.0, atol=1e-15)
    # where not queried, a bound on the decided side: below the brute minimum when it keeps the margin, above when not
    kept = brute >= margin
    assert np.all(
        exact
        | (kept & (check.clearances <= brute) & (check.clearances >= margin))
        | (~kept & (check.clearances >= brute) & (check.clearances < margin))
    )
    assert check.candidates < len(structure)  # the filter did drop points
    assert 0 < exact.sum() < len(brute)  # some draws were queried, some decided by their bounds
    assert check.probability == pytest.approx(np.mean(kept))


def test_an_empty_path_is_refused():
    f = fiducials(scattered(6))
    with pytest.raises(InvalidInput):
        margin_probability(draw_registrations(f, 10, seed=0), np.zeros((0, 3)), [[0.0, 0, 0]], 0.001, 0.001)
    with pytest.raises(InvalidInput):
        draw_registrations(f, 0)


def test_the_sampled_tre_over_chunks_is_the_rms_of_every_draws_error():
    """5000 draws, more than one chunk: the chunked sum against the errors of all draws at once."""
    image = scattered(3)
    draws = draw_registrations(fiducials(image), 5000, seed=2)
    targets = scattered(4, n=30, extent_mm=(100.0, 100.0, 100.0))
    e = target_errors(draws, targets)
    np.testing.assert_allclose(monte_carlo_tre(draws, targets), np.sqrt(np.mean(np.sum(e**2, axis=2), axis=0)), rtol=1e-12)
