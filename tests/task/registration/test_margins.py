"""The margin factor k against the sampled quantile, and the inflated margins against the hand-computed TRE."""

import math

import numpy as np
import pytest
from oracles.fiducials import elongated, octahedron, octahedron_tre, scattered, to_robot
from scipy.stats import chi2, norm

from robosculpt.task.registration import (
    check_fiducials,
    directional_factor,
    draw_registrations,
    inflate_margins,
    margin_factor,
    margin_probability,
    monte_carlo_tre,
    target_errors,
    tre_covariance,
)

FLE = 0.0003


def test_k_at_the_default_confidence():
    # Phi^{-1}(0.997) = 2.7478 (tables), over sqrt(3); the 3-D radius would be sqrt(chi2_3^{-1}(0.997) / 3) = 2.155
    assert margin_factor(0.997) == pytest.approx(2.7478 / math.sqrt(3), rel=1e-4)
    assert math.sqrt(chi2.ppf(0.997, 3) / 3) / margin_factor(0.997) == pytest.approx(1.358, abs=0.001)


@pytest.mark.parametrize("confidence", [0.9, 0.99, 0.997])
def test_k_is_the_sampled_quantile_of_the_error_along_a_direction(confidence):
    """Re-registrations under noise at the fiducials' centroid (the error there is isotropic): the confidence
    quantile of the error along any direction is k times the sampled RMS TRE (10^5 draws: the 0.997 quantile
    from 300 samples beyond it, ~ 3 % scatter)."""
    image = octahedron(50)
    draws = draw_registrations(check_fiducials(image, to_robot(image), FLE), 100_000, seed=1)
    target = image.mean(0, keepdims=True)
    e = target_errors(draws, target)[:, 0]
    tre = monte_carlo_tre(draws, target)[0]
    # at the centroid the predicted error is isotropic: the directional k is the isotropic one
    assert directional_factor(confidence, tre_covariance(image, FLE, target[0])) == pytest.approx(margin_factor(confidence))
    rng = np.random.default_rng(2)
    for n in rng.normal(size=(4, 3)):
        n /= np.linalg.norm(n)
        assert np.quantile(e @ n, confidence) == pytest.approx(margin_factor(confidence) * tre, rel=0.05)


def test_the_inflated_margin_holds_with_the_confidence():
    """The path planned at the inflated margin from a target at the centroid keeps the original margin in
    `confidence` of the draws (Monte Carlo, 10^4 draws at 0.95: stderr 0.2 %)."""
    image = octahedron(50)
    f = check_fiducials(image, to_robot(image), FLE, confidence=0.95)
    target = image.mean(0, keepdims=True)
    record = inflate_margins(f, [("nerve", target, 0.0005)], target + [0.0, 0.0, 5.0])
    burr, n = 0.001, np.array([0.0, 0.0, 1.0])
    s = np.arange(-0.02, 0.02, 2e-6)
    path = to_robot(target)[0] + (burr + record.inflated[0]) * n + s[:, None] * [1.0, 0.0, 0.0]
    check = margin_probability(draw_registrations(f, 10_000, seed=7), path, target, 0.0005, burr)
    assert check.nominal_clearance == pytest.approx(record.inflated[0], abs=1e-9)
    assert check.probability == pytest.approx(0.95, abs=4 * check.stderr)


@pytest.mark.parametrize("layout", ["scattered", "elongated"])
def test_the_inflated_margin_holds_on_the_worst_side(layout):
    """Off the centroid the error is anisotropic: a path passing on the side of its largest sigma keeps the original
    margin in `confidence` of the draws, one on the side of its smallest in more (4 x 10^4 draws at 0.99: stderr
    0.05 %). With the isotropic k the worst side keeps it in only ~ 97.5 % of the draws (its k is 20 % short)."""
    image = scattered(0) if layout == "scattered" else elongated(3)
    f = check_fiducials(image, to_robot(image), FLE, confidence=0.99)
    target = image.mean(0, keepdims=True) + [100.0, 0.0, 0.0]
    record = inflate_margins(f, [("nerve", target, 0.0005)], target)
    m = record.margins[0]
    draws = draw_registrations(f, 40_000, seed=3)
    cov = draws.nominal.rotation @ tre_covariance(image, FLE, target[0]) @ draws.nominal.rotation.T
    _, v = np.linalg.eigh(cov)
    burr, s = 0.001, np.arange(-0.02, 0.02, 2e-6)[:, None]
    probability = {}
    for side, n, along in (("worst", v[:, 2], v[:, 0]), ("best", v[:, 0], v[:, 2])):
        for name, inflated in (("directional", m.inflated), ("isotropic", 0.0005 + record.k_isotropic * m.tre)):
            path = to_robot(target)[0] + (burr + inflated) * n + s * along
            check = margin_probability(draws, path, target, 0.0005, burr)
            probability[side, name] = check.probability
    assert probability["worst", "directional"] == pytest.approx(0.99, abs=0.002)
    assert probability["best", "directional"] > 0.995
    assert probability["worst", "isotropic"] < 0.985


def test_the_record_against_the_octahedron_by_hand():
    image = octahedron(60)
    f = check_fiducials(image, to_robot(image), FLE)
    nerve = np.array([[90.0, 0, 0], [100.0, 0, 0], [130.0, 0, 0]])
    sinus = np.array([[0.0, -70, 0], [0.0, -90, 10]])
    cavity = np.array([[60.0, -20, 0], [70.0, -20, 0]])
    record = inflate_margins(f, [("nerve", nerve, 0.0005), ("sinus", sinus, 0.001)], cavity)
    assert record.k_isotropic == pytest.approx(norm.ppf(0.997) / math.sqrt(3), rel=1e-12)
    assert record.fre < 1e-12 and record.expected_fre == pytest.approx(math.sqrt(4 / 6) * FLE, rel=1e-12)
    nerve_m, sinus_m = record.margins
    assert nerve_m.tre == pytest.approx(octahedron_tre(FLE, 60, [90.0, 0, 0]), rel=1e-12)  # nearest (70,-20,0): (90,0,0)
    assert nerve_m.tre_largest == pytest.approx(octahedron_tre(FLE, 60, [130.0, 0, 0]), rel=1e-12)
    # by hand: the error along r has sigma^2 / N, across it sigma^2 / N (1 + 3 |r|^2 / (2 a^2)) (f_k^2 = 2 a^2 / 3)
    r2 = (90 / 60) ** 2
    k = norm.ppf(0.997) * math.sqrt((1 + 1.5 * r2) / (3 * (1 + r2)))
    assert nerve_m.k == pytest.approx(k, rel=1e-9)
    assert nerve_m.sigma_worst == pytest.approx(FLE / math.sqrt(3 * 6) * math.sqrt(1 + 1.5 * r2), rel=1e-9)
    assert nerve_m.inflated == pytest.approx(0.0005 + k * nerve_m.tre, rel=1e-12)
    assert sinus_m.tre == pytest.approx(octahedron_tre(FLE, 60, [0.0, -70, 0]), rel=1e-12)
    assert record.tre_cavity == pytest.approx(octahedron_tre(FLE, 60, [65.0, -20, 0]), rel=1e-12)
    assert record.tre_cavity_largest == pytest.approx(octahedron_tre(FLE, 60, [70.0, -20, 0]), rel=1e-12)
    text = "\n".join(record.lines())
    assert "nerve" in text and "sinus" in text and f"{nerve_m.k:.3f}" in text


def test_no_structures_give_an_empty_record():
    image = scattered(4)
    f = check_fiducials(image, to_robot(image), FLE)
    record = inflate_margins(f, [], image[:1])
    assert record.margins == () and record.fre < 1e-12
