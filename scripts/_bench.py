"""Shared timing helper for the benchmark scripts: median of repeated timed blocks."""

from __future__ import annotations

import time

import numpy as np


def median_time(fn, number: int, repeat: int = 7) -> float:
    """Median over ``repeat`` blocks of the mean time (s) of ``number`` calls of ``fn``."""
    fn()
    blocks = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        blocks.append((time.perf_counter() - t0) / number)
    return float(np.median(blocks))
