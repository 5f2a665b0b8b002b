"""daqp's C function called from compiled code against daqp's own Python wrapper (the same solver, bit for bit), on
random QPs with simple bounds, rows and warm-start flags; tests/ik/qp/test_solver.py checks daqp itself against
brute-force enumeration of active sets."""

import daqp
import numpy as np

from robosculpt.ik.qp import daqp_native


def _problem(rng, n, m):
    M = rng.normal(size=(n, n))
    H, f = M @ M.T + 0.1 * np.eye(n), rng.normal(size=n)
    G = np.ascontiguousarray(rng.normal(size=(m, n))) if m else np.zeros((1, n))
    x0 = rng.uniform(-0.05, 0.05, n)  # a feasible point: rows through it with some slack, some tight
    bu = np.concatenate([rng.uniform(0.1, 1.0, n), G[:m] @ x0 + rng.uniform(0.0, 0.3, m)])
    bl = np.concatenate([-rng.uniform(0.1, 1.0, n), np.full(m, -1e30)])
    return H, f, G, bu, bl


def test_the_c_call_gives_the_wrappers_results_bit_for_bit():
    """500 random QPs (8 variables, 0-12 rows), cold and warm-started from the last active set's flags."""
    daqp_native.check_layout()
    rng = np.random.default_rng(21)
    problem, result, settings = daqp_native.new_structs()
    solved = 0
    for _ in range(500):
        n, m = 8, int(rng.integers(0, 13))
        H, f, G, bu, bl = _problem(rng, n, m)
        sense = rng.choice([0, 0, 1], size=n + m).astype(np.intc)  # some rows flagged active: daqp's warm start
        x_ref, _, flag_ref, info = daqp.solve(H, f, G[:m], bu, bl, sense.copy(), primal_tol=daqp_native.PRIMAL_TOL)
        x, lam, mine = np.zeros(n), np.zeros(n + m), sense.copy()
        flag = daqp_native.solve(problem, result, settings, H, f, G, bu, bl, mine, x, lam, n, m)
        assert flag == flag_ref
        if flag in (1, 2):
            solved += 1
            np.testing.assert_array_equal(x, x_ref)
            np.testing.assert_array_equal(lam, info["lam"])
            assert np.all(x >= bl[:n] - 1e-9) and np.all(x <= bu[:n] + 1e-9) and np.all(G[:m] @ x <= bu[n:] + 1e-9)
    assert solved == 500
