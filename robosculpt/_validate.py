"""Small validators used at the package's boundaries (files, CLI, public functions)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InvalidInput


def finite_number(value: Any, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """Return ``value`` as a float, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInput("must be a number", field=field, value=value)
    v = float(value)
    if not math.isfinite(v):
        raise InvalidInput("must be finite", field=field, value=value)
    if positive and v <= 0:
        raise InvalidInput("must be positive", field=field, value=value, expected="> 0")
    if nonneg and v < 0:
        raise InvalidInput("must not be negative", field=field, value=value, expected=">= 0")
    return v


def finite_vector(value: Any, field: str, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array of the given length."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInput("must be a list of numbers", field=field, value=value) from exc
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        raise InvalidInput(
            "has the wrong shape",
            field=field,
            value=np.shape(value),
            expected=f"a list of {length} numbers" if length else "a flat list",
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInput("must be finite", field=field, value=arr.tolist())
    return arr


def positive_int(value: Any, field: str) -> int:
    """Return ``value`` as a positive int, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise InvalidInput("must be a positive integer", field=field, value=value)
    return int(value)


def check_keys(table: dict, allowed: set[str], where: str) -> None:
    """Reject keys of a TOML table that are not in ``allowed``."""
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InvalidInput(
            "unknown key",
            field=f"{where}.{unknown[0]}" if where else unknown[0],
            expected="one of " + ", ".join(sorted(allowed)),
        )
