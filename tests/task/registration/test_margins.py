"""The margin factor k against the sampled quantile, and the inflated margins against the hand-computed TRE."""

import math

import numpy as np
import pytest
from oracles.fiducials import octahedron, octahedron_tre, scattered, to_robot
from scipy.stats import chi2, norm

from robosculpt.task.registration import (
    check_fiducials,
    draw_registrations,
    inflate_margins,
    margin_factor,
    margin_probability,
    monte_carlo_tre,
    target_errors,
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


def test_the_record_against_the_octahedron_by_hand():
    image = octahedron(60)
    f = check_fiducials(image, to_robot(image), FLE)
    nerve = np.array([[90.0, 0, 0], [100.0, 0, 0], [130.0, 0, 0]])
    sinus = np.array([[0.0, -70, 0], [0.0, -90, 10]])
    cavity = np.array([[60.0, -20, 0], [70.0, -20, 0]])
    record = inflate_margins(f, [("nerve", nerve, 0.0005), ("sinus", sinus, 0.001)], cavity)
    k = norm.ppf(0.997) / math.sqrt(3)
    assert record.k == pytest.approx(k, rel=1e-12)
    assert record.fre < 1e-12 and record.expected_fre == pytest.approx(math.sqrt(4 / 6) * FLE, rel=1e-12)
    nerve_m, sinus_m = record.margins
    assert nerve_m.tre == pytest.approx(octahedron_tre(FLE, 60, [90.0, 0, 0]), rel=1e-12)  # nearest (70,-20,0): (90,0,0)
    assert nerve_m.tre_largest == pytest.approx(octahedron_tre(FLE, 60, [130.0, 0, 0]), rel=1e-12)
    assert nerve_m.inflated == pytest.approx(0.0005 + k * nerve_m.tre, rel=1e-12)
    assert sinus_m.tre == pytest.approx(octahedron_tre(FLE, 60, [0.0, -70, 0]), rel=1e-12)
    assert record.tre_cavity == pytest.approx(octahedron_tre(FLE, 60, [65.0, -20, 0]), rel=1e-12)
    assert record.tre_cavity_largest == pytest.approx(octahedron_tre(FLE, 60, [70.0, -20, 0]), rel=1e-12)
    # the worst direction's sigma is at least the isotropic model's (the trace is 3 x the mean eigenvalue)
    assert nerve_m.sigma_worst >= nerve_m.tre / math.sqrt(3)
    text = "\n".join(record.lines())
    assert "nerve" in text and "sinus" in text and f"{record.k:.3f}" in text


def test_no_structures_give_an_empty_record():
    image = scattered(4)
    f = check_fiducials(image, to_robot(image), FLE)
    record = inflate_margins(f, [], image[:1])
    assert record.margins == () and record.fre < 1e-12
