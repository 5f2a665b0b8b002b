"""The compiled step's arrays in three flat buffers, so that one kernel call passes them all.

A numba call types each argument it is given (some 0.2 us an array here): the step's forty arrays cost more
to pass than to fill. :class:`Arena` lays them out once in one float64, one int64 and one int32 buffer
(daqp's constraint flags) and keeps, per named slot, a NumPy view for the Python side. The kernels receive
the three buffers and read each slot back as a view (:func:`floats`, :func:`ints`, :func:`flags`): the
offset of slot s is ``index[s]`` (float slots), ``index[len(FLOATS) + s]`` (int slots) and
``index[len(FLOATS) + len(INTS) + s]`` (int32 slots), ``index`` being the int64 buffer's head.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["Arena", "FLOATS", "INTS", "FLAGS", "REPORT", "floats", "ints", "flags", "slot"]

#: The float64 slots, in this order (the kernels name them by position: :func:`slot`).
FLOATS = (
    "frames", "q_ref", "kp", "ko", "tp", "lim", "sphere", "pairs", "x", "out", "Jt", "A", "ff", "fb", "err", "H", "f",
    "bl", "bu", "G", "warm", "D", "W", "par", "lam", "x2", "lam2", "x3", "lam3", "bl3", "bu3", "shape_size",
    "shape_place", "field", "qp_settings", "guess", "narrow", "P", "Jw", "chain",
)  # fmt: skip
#: The slots of a step's report, consecutive in that order: one copy of their span is the step's outcome.
REPORT = ("x", "out", "Jt", "A", "ff", "fb", "err")
#: The int64 slots.
INTS = ("sup", "near", "bodies", "codes", "keys", "order", "bits", "shape_kind", "shape_joint", "pair_geoms",
        "pair_mode", "fallback", "qp_problem", "qp_result", "state", "kind1", "chain_kinds")  # fmt: skip
#: The int32 slots (daqp's flags).
FLAGS = ("sense", "sense3")
_NF, _NI = len(FLOATS), len(INTS)


def slot(name: str) -> int:
    """The position of slot ``name`` in ``index`` (module docstring)."""
    if name in FLOATS:
        return FLOATS.index(name)
    if name in INTS:
        return len(FLOATS) + INTS.index(name)
    return len(FLOATS) + len(INTS) + FLAGS.index(name)


class Arena:
    """The three buffers and a view of each slot (``arena["H"]``), from the slots' shapes.

    Args:
        shapes: Per slot name, its shape; every slot of :data:`FLOATS`, :data:`INTS` and :data:`FLAGS`.
    """

    def __init__(self, shapes: dict[str, tuple[int, ...]]) -> None:
        head = len(FLOATS) + len(INTS) + len(FLAGS)
        sizes = {name: int(np.prod(shapes[name])) for name in (*FLOATS, *INTS, *FLAGS)}
        self.F = np.zeros(sum(sizes[s] for s in FLOATS))
        self.I = np.zeros(head + sum(sizes[s] for s in INTS), dtype=np.int64)
        self.S = np.zeros(max(1, sum(sizes[s] for s in FLAGS)), dtype=np.int32)
        self.views: dict[str, np.ndarray] = {}
        for names, buf, start in ((FLOATS, self.F, 0), (INTS, self.I, head), (FLAGS, self.S, 0)):
            offset = start
            for name in names:
                self.I[slot(name)] = offset
                self.views[name] = buf[offset : offset + sizes[name]].reshape(shapes[name])
                offset += sizes[name]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.views[name]

    def span(self, first: str, last: str) -> tuple[int, int]:
        """The float buffer's range from slot ``first`` to the end of slot ``last`` (consecutive float slots)."""
        start = int(self.I[slot(first)])
        return start, int(self.I[slot(last)]) + self.views[last].size


@njit(cache=True, nogil=True, inline="always")
def floats(F: np.ndarray, I: np.ndarray, s: int, size: int) -> np.ndarray:
    """Float slot ``s`` (its position in :data:`FLOATS`) as a 1-D view of ``size`` entries."""
    o = I[s]
    return F[o : o + size]


@njit(cache=True, nogil=True, inline="always")
def ints(I: np.ndarray, s: int, size: int) -> np.ndarray:
    """Int slot ``s`` (its position in :data:`INTS`) as a 1-D view."""
    o = I[_NF + s]
    return I[o : o + size]


@njit(cache=True, nogil=True, inline="always")
def flags(S: np.ndarray, I: np.ndarray, s: int, size: int) -> np.ndarray:
    """Int32 slot ``s`` (its position in :data:`FLAGS`) as a 1-D view."""
    o = I[_NF + _NI + s]
    return S[o : o + size]
