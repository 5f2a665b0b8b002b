"""The constrained step's QP solver against brute force (enumerated active sets) and its KKT conditions."""

import itertools

import numpy as np
import pytest

from robosculpt.ik.qp.solver import solve_qp


def brute_force_qp(H, f, lo, hi, G, h):
    """The exact minimiser by enumerating active sets (tiny problems only): the oracle."""
    n = H.shape[0]
    rows = [(np.eye(n)[i], hi[i]) for i in range(n)] + [(-np.eye(n)[i], -lo[i]) for i in range(n)]
    rows += list(zip(G, h, strict=True))
    best, best_x = np.inf, None
    for k in range(n + 1):
        for active in itertools.combinations(range(len(rows)), k):
            A = np.array([rows[i][0] for i in active]).reshape(-1, n)
            b = np.array([rows[i][1] for i in active])
            K = np.block([[H, A.T], [A, np.zeros((k, k))]])
            try:
                sol = np.linalg.solve(K, np.r_[-f, b])
            except np.linalg.LinAlgError:
                continue
            x = sol[:n]
            if all(r @ x <= c + 1e-10 for r, c in rows):
                val = 0.5 * x @ H @ x + f @ x
                if val < best - 1e-14:
                    best, best_x = val, x
    return best_x


@pytest.mark.parametrize("seed", range(12))
def test_qp_step_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, m = 3, 3
    A = rng.normal(size=(4, n))
    H = A.T @ A + 1e-3 * np.eye(n)
    f = rng.normal(size=n)
    lo, hi = -rng.uniform(0.2, 1.0, n), rng.uniform(0.2, 1.0, n)
    G = rng.normal(size=(m, n))
    h = G @ rng.uniform(lo, hi) + rng.uniform(0.0, 0.3, m)  # feasible by construction
    sol = solve_qp(H, f, lo, hi, G, h)
    assert sol.ok
    x = sol.x
    np.testing.assert_allclose(x, brute_force_qp(H, f, lo, hi, G, h), atol=1e-9)
    # KKT: stationarity with the bound and row multipliers, complementarity, feasibility
    lam_b, lam_g = sol.multipliers[:n], sol.multipliers[n:]
    assert np.abs(H @ x + f + lam_b + G.T @ lam_g).max() < 1e-9
    assert np.all(lam_g >= -1e-12) and np.abs(lam_g * (G @ x - h)).max() < 1e-9
    assert np.all(G @ x <= h + 1e-9) and np.all((x >= lo - 1e-9) & (x <= hi + 1e-9))
