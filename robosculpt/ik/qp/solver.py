"""The small dense QP of the constrained step, solved with daqp (scripts/bench_qp.py picked it): the Python call of
the reference step (:mod:`robosculpt.ik.qp.reference`); the compiled step calls daqp's C function
(:mod:`robosculpt.ik.qp.daqp_native`).

Problem: minimise 1/2 x^T H x + f^T x subject to lower <= x <= upper (simple bounds on every
variable) and G x <= h. daqp reaches KKT residuals below 1e-12 on these sizes in 5 to 11 us.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["QPSolution", "solve_qp", "QP_OK"]

#: daqp's exit flags that mean a solution (1: optimal, 2: soft optimal).
QP_OK = (1, 2)
#: Tolerances (scripts/bench_qp.py: the default primal tolerance leaves 2e-8 complementarity errors).
_SETTINGS = {"primal_tol": 1e-10}


class QPSolution(NamedTuple):
    """x, daqp's exit flag, and the multipliers of the bounds then of the rows of G (signed)."""

    x: np.ndarray
    exitflag: int
    multipliers: np.ndarray

    @property
    def ok(self) -> bool:
        return self.exitflag in QP_OK


def solve_qp(H: np.ndarray, f: np.ndarray, lower: np.ndarray, upper: np.ndarray, G: np.ndarray, h: np.ndarray) -> QPSolution:
    """Solve the QP; ``G`` (m x n) and ``h`` (m) may be empty (m = 0)."""
    import daqp

    n = H.shape[0]
    A = np.ascontiguousarray(G, dtype=float).reshape(-1, n)
    bu = np.ascontiguousarray(np.concatenate([upper, h]), dtype=float)
    bl = np.ascontiguousarray(np.concatenate([lower, np.full(A.shape[0], -1e30)]), dtype=float)
    sense = np.zeros(bu.shape[0], dtype=np.intc)
    x, _, exitflag, info = daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray(f), A, bu, bl, sense, **_SETTINGS)
    return QPSolution(np.asarray(x, dtype=float), int(exitflag), np.asarray(info["lam"], dtype=float))
