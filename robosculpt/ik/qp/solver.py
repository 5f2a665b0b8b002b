"""The small dense QP of the constrained step, solved with daqp (scripts/bench_qp.py picked it).

Problem: minimise 1/2 x^T H x + f^T x subject to lower <= x <= upper (simple bounds on every
variable) and G x <= h. daqp reaches KKT residuals below 1e-12 on these sizes in 5 to 11 us.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["QPSolution", "QPWorkspace", "solve_qp", "QP_OK"]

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


class QPWorkspace:
    """The arrays of one step's QP, allocated once for ``nx`` variables and up to ``max_rows`` rows of G:
    H, f, G, and the bounds ``bl``/``bu`` of the variables then of the rows (as daqp takes them).

    The kernels of :mod:`robosculpt.ik.qp.kernels` write into these; :meth:`solve` passes views to daqp.
    ``sense`` holds daqp's constraint flags, which the kernels set to the last step's active set: daqp's
    documented warm start (flag 1, "active inequality constraint (used as warm start)"; 3 for a lower bound).
    """

    def __init__(self, nx: int, max_rows: int) -> None:
        self.nx = nx
        self.H = np.zeros((nx, nx))
        self.f = np.zeros(nx)
        self.G = np.zeros((max_rows, nx))
        self.bl = np.full(nx + max_rows, -1e30)
        self.bu = np.zeros(nx + max_rows)
        self.sense = np.zeros(nx + max_rows, dtype=np.intc)

    def grow(self, max_rows: int) -> None:
        """Room for ``max_rows`` rows (a Python constraint may add rows beyond the built-in ones)."""
        if max_rows > self.G.shape[0]:
            extra = max_rows - self.G.shape[0]
            self.G = np.vstack([self.G, np.zeros((extra, self.nx))])
            self.bl = np.concatenate([self.bl, np.full(extra, -1e30)])
            self.bu = np.concatenate([self.bu, np.zeros(extra)])
            self.sense = np.zeros(self.nx + max_rows, dtype=np.intc)

    def solve(self, rows: int, lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> QPSolution:
        """The QP with the first ``rows`` rows of G (and, given, other bounds on the variables)."""
        import daqp

        m = self.nx + rows
        bl, bu, sense = self.bl[:m], self.bu[:m], self.sense[:m]
        if lower is not None and upper is not None:  # another problem: no warm start
            bl, bu = np.concatenate([lower, bl[self.nx :]]), np.concatenate([upper, bu[self.nx :]])
            sense = np.zeros(m, dtype=np.intc)
        x, _, exitflag, info = daqp.solve(self.H, self.f, self.G[:rows], bu, bl, sense, **_SETTINGS)
        return QPSolution(x, int(exitflag), info["lam"])
