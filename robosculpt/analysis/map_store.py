"""A map's arrays on their way to the file: where the workers write their rows, and the file written from them.

:func:`collect_chunks` gathers a sampled map without pickling it back or concatenating it:

* given an :class:`~robosculpt.npz_file.NpzWriter` (an unfiltered map, whose size is known),
  the arrays are the output file's own members, memory-mapped: threads and processes of this
  host write their rows into the file, and saving it writes only the CRCs and the small arrays;
* else threads write into arrays of this process (:class:`~robosculpt.analysis.executor.MemoryArrays`)
  and processes of this host into a scratch file (:class:`~robosculpt.analysis.executor.SharedArrays`),
  compacted in place when a filter dropped rows; threads of a filtered map, and workers
  elsewhere, hand their kept rows back (a thread's without a copy), so that memory follows the
  rows kept, not the samples drawn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import schema
from ..model.measures import measures_batch
from ..model.robot import Robot
from ..npz_file import MappedArrays, NpzWriter
from .executor import Executor, MemoryArrays, SharedArrays

__all__ = ["Specs", "map_specs", "collect_chunks"]

#: name -> (shape, dtype) of the arrays of a map.
Specs = dict[str, tuple[tuple[int, ...], Any]]


def map_specs(robot: Robot, samples: int, jacobian: str, space: str) -> Specs:
    """(shape, dtype) of every array of a map of ``samples`` rows (at most that many are kept)."""
    width = measures_batch(np.zeros((1, 6, robot.nq)), jacobian, space).sigma.shape[1]
    rows = {schema.Q: (robot.nq,), schema.POSITION: (3,), schema.ROTATION: (3, 3), schema.SIGMA: (width,)}
    keys = (schema.Q, schema.POSITION, schema.ROTATION, schema.MU1, schema.MU2, schema.MU3, schema.SIGMA)
    return {k: ((samples, *rows.get(k, ())), np.float64) for k in keys} | {schema.INDEX: ((samples,), np.int64)}


def collect_chunks(
    executor: Executor,
    chunk: Callable[[tuple[Any, ...]], Any],
    items: list[tuple[Any, ...]],
    specs: Specs,
    block: int,
    progress: Callable[[int, int], None] | None,
    destination: NpzWriter | None = None,
    filtered: bool = False,
) -> dict[str, np.ndarray]:
    """Run ``chunk`` over ``items`` (blocks ``item[3]:item[4]`` of ``block`` samples each, the item's
    last element where to write, or None) on ``executor``; the kept rows of every array, in sample order.

    Args:
        destination: The output file, when every sample is kept (its members are then the arrays).
        filtered: True when a filter may drop samples (``destination`` is then not used).
    """
    samples = next(iter(specs.values()))[0][0]
    shared: MemoryArrays | SharedArrays | MappedArrays | None = None
    if destination is not None and executor.shares_host and not filtered:
        shared = destination.allocate(specs)
    elif executor.shares_memory:
        shared = None if filtered else MemoryArrays(specs)
    elif executor.shares_host:
        shared = SharedArrays(specs)
    where = shared if executor.shares_memory else getattr(shared, "handle", None)
    try:
        results: dict[int, Any] = {}
        done = 0
        for i, out in executor.map_unordered(chunk, [item + (where,) for item in items]):
            results[i] = out
            done = min(samples, done + (items[i][4] - items[i][3]) * block)
            if progress:
                progress(done, samples)
        if shared is None:
            parts = [results[i] for i in range(len(items))]
            return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        arrays, end = shared.arrays, 0
        for i, item in enumerate(items):  # compact: chunk i's kept rows follow chunk i-1's
            first, kept = item[3] * block, results[i]
            if first != end and kept:
                for a in arrays.values():
                    a[end : end + kept] = a[first : first + kept]
            end += kept
        if isinstance(shared, MappedArrays) and end != samples:
            raise RuntimeError("a map written into its file must keep every sample")
        return {k: a if end == a.shape[0] else a[:end] for k, a in arrays.items()}
    finally:
        if isinstance(shared, SharedArrays):
            shared.release()
