"""daqp's C solver called from compiled code: the step's QP without a Python call.

daqp's Python module is a Cython wrapper whose ``solve`` fills three C structs (problem, settings, result) and
calls ``daqp_quadprog``; the module exports that C function. The step's kernels call it directly, by symbol
(numba's ``ExternalFunction``, resolved in the process's loaded libraries, so the kernels stay cacheable), with
the structs laid out in int64/float64 arrays as daqp's ``types.h`` and ``api.h`` declare them:

* ``DAQPProblem``: int n, m, ms; then the pointers H, f, A, bupper, blower, sense, break_points; int nh,
  problem_type (bytes 0, 4, 8; 16, 24, ..., 64; 72, 76);
* ``DAQPResult``: the pointers x, lam; double fval, soft_slack; int exitflag (byte 32), iter, nodes; ...;
* ``DAQPSettings``: filled by ``daqp_default_settings``, then ``primal_tol`` (its first double) set.

The same C function on the same arrays gives the Python wrapper's results bit for bit; :func:`check_layout`
solves a small QP both ways once per process and refuses to run on a daqp whose structs differ.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types

from ...errors import RobosculptError

__all__ = ["QP_SETTINGS", "new_structs", "solve", "check_layout"]

#: The settings' primal tolerance (robosculpt.ik.qp.solver: the default leaves 2e-8 complementarity errors).
PRIMAL_TOL = 1e-10
#: Words of the struct buffers: more than daqp's structs take, so that a field added at their end stays zero.
_WORDS = 32


def _load() -> None:
    import daqp
    import llvmlite.binding as llvm

    llvm.load_library_permanently(daqp.__file__)


_load()
#: daqp's functions by symbol (numba types, called in compiled code only: Any to the type checker)
_quadprog: Any = types.ExternalFunction("daqp_quadprog", types.void(types.intp, types.intp, types.intp))
_defaults: Any = types.ExternalFunction("daqp_default_settings", types.void(types.intp))


@njit(cache=True, nogil=True)
def _fill_defaults(settings: np.ndarray) -> None:
    _defaults(settings.ctypes.data)


def new_structs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zeroed problem and result structs and the settings (daqp's defaults, :data:`PRIMAL_TOL`)."""
    problem, result, settings = np.zeros(_WORDS, np.int64), np.zeros(_WORDS, np.int64), np.zeros(_WORDS)
    _fill_defaults(settings)
    settings[0] = PRIMAL_TOL
    return problem, result, settings


QP_SETTINGS = new_structs()[2]


@njit(cache=True, nogil=True)
def solve(
    problem: np.ndarray,
    result: np.ndarray,
    settings: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    G: np.ndarray,
    bu: np.ndarray,
    bl: np.ndarray,
    sense: np.ndarray,
    x: np.ndarray,
    lam: np.ndarray,
    nx: int,
    rows: int,
) -> int:
    """min 1/2 x^T H x + f^T x, bl[:nx] <= x <= bu[:nx], G[:rows] x <= bu[nx:] (bl[nx:] = -1e30), with daqp's
    warm start in ``sense`` (updated in place, as the Python wrapper does); x, lam (nx + rows) out. Returns the
    exit flag. Every array C-contiguous float64 (``sense`` int32); G's rows of length nx."""
    p32 = problem.view(np.int32)
    p32[0], p32[1], p32[2] = nx, nx + rows, nx
    problem[2], problem[3], problem[4] = H.ctypes.data, f.ctypes.data, G.ctypes.data if rows > 0 else 0
    problem[5], problem[6], problem[7] = bu.ctypes.data, bl.ctypes.data, sense.ctypes.data
    problem[8] = 0
    p32[18], p32[19] = 0, 0
    result[0], result[1] = x.ctypes.data, lam.ctypes.data
    _quadprog(result.ctypes.data, problem.ctypes.data, settings.ctypes.data)
    return int(result.view(np.int32)[8])


@functools.cache
def check_layout() -> None:
    """Once a process (cached): solve one QP with bounds and rows by this module and by daqp's Python wrapper; raise
    :class:`~robosculpt.errors.RobosculptError` unless both give the same x, multipliers and exit flag."""
    import daqp

    rng = np.random.default_rng(11)
    n, m = 5, 4
    M = rng.normal(size=(n, n))
    H, f = M @ M.T + np.eye(n), rng.normal(size=n)
    G = np.ascontiguousarray(rng.normal(size=(m, n)))
    bu = np.concatenate([np.full(n, 0.3), rng.normal(size=m)])
    bl = np.concatenate([np.full(n, -0.3), np.full(m, -1e30)])
    x_ref, _, flag_ref, info = daqp.solve(H, f, G, bu, bl, np.zeros(n + m, np.intc), primal_tol=PRIMAL_TOL)
    x, lam = np.zeros(n), np.zeros(n + m)
    problem, result, settings = new_structs()
    flag = solve(problem, result, settings, H, f, G, bu, bl, np.zeros(n + m, np.intc), x, lam, n, m)
    if flag != flag_ref or not (np.array_equal(x, x_ref) and np.array_equal(lam, np.asarray(info["lam"]))):
        version = getattr(daqp, "__version__", "?")
        raise RobosculptError(f"daqp {version}: its C structs are not the ones robosculpt.ik.qp.daqp_native lays out")
