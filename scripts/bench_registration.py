"""Registration timings (issue 24, item 4): the closed-form fit, Fitzpatrick's TRE, and the Monte Carlo check.

Eight fiducials scattered over a head (mm), FLE 0.3 mm. Medians of repeated blocks (``_bench.median_time``):
the fit of the fiducials; the predicted TRE at 300 structure points; 10^4 re-registrations (batched SVD); the
margin check of one structure of 300 points against a burr path of 3000 samples over those 10^4 draws (KD-tree
on the path, candidates filtered); and the same check by brute force over every pair for 200 draws, scaled to
10^4, for comparison. Usage: python scripts/bench_registration.py [--draws 10000]
"""

from __future__ import annotations

import argparse

import numpy as np
from _bench import median_time
from scipy.spatial.transform import Rotation

from robosculpt.task.registration import (
    check_fiducials,
    draw_registrations,
    margin_probability,
    monte_carlo_tre,
    predicted_tre,
    register_fiducials,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=10_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    image = np.array([-40.0, 25.0, 30.0]) + rng.uniform(-1, 1, (8, 3)) * [60.0, 50.0, 40.0]
    R = Rotation.from_euler("zyx", [0.7, -0.4, 1.9]).as_matrix()
    t = np.array([0.412, -0.031, 0.198])
    robot = image * 1e-3 @ R.T + t + rng.normal(scale=0.0003 / np.sqrt(3), size=image.shape)
    fiducials = check_fiducials(image, robot, 0.0003)
    fit = register_fiducials(fiducials)
    # a nerve: 300 points along a curved tube 12 mm beside the cavity; the path: 3000 burr samples in a bowl
    s = np.linspace(0, 1, 300)
    nerve = np.column_stack([-30 + 20 * s, 20 + 6 * np.sin(3 * s), 22 + 10 * s]) + rng.normal(scale=0.8, size=(300, 3))
    u = np.linspace(0, 30 * np.pi, 3000)
    rad = np.linspace(8, 1, 3000)
    bowl_mm = np.column_stack([-45 + rad * np.cos(u), 20 + rad * np.sin(u), 30 - np.linspace(0, 6, 3000)])
    path = fit.apply(bowl_mm)

    print(f"fit of {len(image)} fiducials: {median_time(lambda: register_fiducials(fiducials), 2000) * 1e6:.1f} us")
    print(f"predicted TRE at 300 points: {median_time(lambda: predicted_tre(image, 0.0003, nerve), 2000) * 1e6:.1f} us")
    draws_time = median_time(lambda: draw_registrations(fiducials, args.draws, seed=1, registration=fit), 1, repeat=5)
    print(f"{args.draws} re-registrations (batched SVD): {draws_time * 1e3:.1f} ms")
    draws = draw_registrations(fiducials, args.draws, seed=1, registration=fit)
    print(f"Monte Carlo TRE at 300 points: {median_time(lambda: monte_carlo_tre(draws, nerve), 1, repeat=5) * 1e3:.1f} ms")
    nominal = margin_probability(draws, path, nerve, 0.0, 0.001).nominal_clearance
    margin = nominal - 0.0001  # the path 0.1 mm beyond the margin: a probability between 0 and 1
    check = margin_probability(draws, path, nerve, margin, 0.001, name="nerve")
    check_time = median_time(lambda: margin_probability(draws, path, nerve, margin, 0.001), 1, repeat=5)
    print(
        f"margin check, {len(nerve)} structure points x {len(path)} path samples x {args.draws} draws: "
        f"{check_time * 1e3:.1f} ms ({check.candidates} candidate points; P = {check.probability:.4f})"
    )
    few = draw_registrations(fiducials, 200, seed=1, registration=fit)

    def brute() -> None:
        moved = few.apply(nerve)
        for m in moved:
            np.min(np.sum((m[:, None, :] - path[None]) ** 2, axis=2))

    brute_time = median_time(brute, 1, repeat=3) * args.draws / 200
    print(f"the same by brute force over every pair (200 draws, scaled to {args.draws}): {brute_time:.1f} s")
    total = draws_time + check_time
    print(f"median of the {args.draws}-draw Monte Carlo (draws + one structure's check): {total * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
