"""A map's arrays on their way to the file: shared files the workers write into, and the npz written from them.

:func:`collect_chunks` gathers a sampled map: workers on this host write their kept rows into
:class:`~robosculpt.analysis.executor.SharedArrays` (nothing pickled back, no concatenation;
the rows are compacted in place when a filter dropped some), workers elsewhere send them back.
:func:`save_npz_stored` writes a result file as :func:`numpy.savez` does (an uncompressed zip
of ``.npy`` members, the same arrays), but from the arrays' own memory: no copy on save.
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import schema
from ..io import atomic_writer
from ..model.measures import measures_batch
from ..model.robot import Robot
from .executor import Executor, SharedArrays

__all__ = ["Specs", "map_specs", "collect_chunks", "save_npz_stored"]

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
) -> dict[str, np.ndarray]:
    """Run ``chunk`` over ``items`` (blocks ``item[3]:item[4]`` of ``block`` samples each, the item's
    last element the shared handle or None) on ``executor``; the kept rows of every array, in sample order.

    Workers on this host write into :class:`~robosculpt.analysis.executor.SharedArrays`
    (compacted here when a filter dropped rows); others send their kept rows back.
    """
    samples = next(iter(specs.values()))[0][0]
    shared = SharedArrays(specs) if executor.shares_host else None
    try:
        results: dict[int, Any] = {}
        done = 0
        for i, out in executor.map_unordered(chunk, [item + (shared.handle if shared else None,) for item in items]):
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
        return {k: a[:end] for k, a in arrays.items()}
    finally:
        if shared is not None:
            shared.release()


def save_npz_stored(path: str | os.PathLike[str], arrays: Mapping[str, Any]) -> None:
    """Write named arrays as an uncompressed ``.npz``, atomically, each member straight from its array's memory.

    Read back by :func:`numpy.load` exactly as a :func:`numpy.savez` file (``.npy`` version 1.0
    headers); arrays of Python objects are refused, as ``allow_pickle=False`` readers would.
    """
    with atomic_writer(path, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, value in arrays.items():
            arr = np.asarray(value)
            if arr.dtype.hasobject:
                raise TypeError(f"{name}: arrays of Python objects are not written")
            if not arr.flags.c_contiguous:
                arr = arr.copy(order="C")  # a strided view (z_axis); the big arrays are contiguous
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array_header_1_0(member, np.lib.format.header_data_from_array_1_0(arr))
                if arr.size:
                    member.write(arr.reshape(-1).data)  # the array's own buffer
