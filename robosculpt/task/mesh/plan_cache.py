"""A per-process cache of mesh tasks' layer plans (issue 26): a design study plans each anatomy's cavity once.

A design changes the robot, never the cavity, yet every candidate of a study reads its task files afresh
(:meth:`robosculpt.analysis.study.StudyTask.spec`) and would plan the same cavity again: the layered toolpath
and the distance fields, most of a patient case's run. A plan (:class:`~robosculpt.task.mesh.spec.LayerPlan`)
is a function of the cavity (its mesh, access frame, opening, skull plane and critical structures, placed at
the robot), the tool, the pattern, the corner radius and the axis search only: the cache's key is the SHA-256
of all of them (:func:`fingerprint`: arrays by dtype, shape and bytes, floats exactly), so that a hit returns
the plan those very inputs make, bit for bit. An input the fingerprint does not know makes the plan uncached.

The cached plan's arrays are made read-only, so that no later step can change what the next task reads.
The cache keeps the :data:`MAX_PLANS` most recently used plans of the process (a cohort's anatomies: each plan
holds its distance fields, about 10-40 MB).
"""

from __future__ import annotations

import dataclasses
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["MAX_PLANS", "cached_plan", "cached_of_plan", "clear", "fingerprint", "stats"]

#: Most plans kept per process (least recently used dropped first).
MAX_PLANS = 32

T = TypeVar("T")
_PLANS: OrderedDict[str, Any] = OrderedDict()
_LOCK = threading.Lock()
_DERIVED: OrderedDict[tuple[int, ...], tuple[tuple[Any, ...], Any]] = OrderedDict()
_STATS = {"hits": 0, "misses": 0, "uncached": 0, "derived_hits": 0}


class Unhashable(TypeError):
    """An input the fingerprint does not know: its plan is made, not cached."""


def _feed(h: Any, obj: Any) -> None:
    if obj is None or isinstance(obj, (bool, int, str)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, float):
        h.update(f"f:{obj.hex()};".encode())
    elif isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise Unhashable("an object array")
        h.update(f"a:{obj.dtype.str}:{obj.shape};".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, np.generic):
        _feed(h, obj.item())
    elif isinstance(obj, (tuple, list)):
        h.update(f"{type(obj).__name__}:{len(obj)}(".encode())
        for item in obj:
            _feed(h, item)
        h.update(b")")
    elif isinstance(obj, dict):
        h.update(f"d:{len(obj)}(".encode())
        for key in sorted(obj, key=repr):
            _feed(h, key)
            _feed(h, obj[key])
        h.update(b")")
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"dc:{type(obj).__module__}.{type(obj).__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
        h.update(b")")
    elif type(obj).__module__.startswith("shapely"):
        h.update(f"g:{type(obj).__name__};".encode())
        h.update(obj.wkb)
    else:
        raise Unhashable(f"{type(obj).__module__}.{type(obj).__qualname__}")


def fingerprint(*parts: Any) -> str:
    """SHA-256 (hex) of ``parts``: numbers exactly, arrays by dtype, shape and bytes, dataclasses field by field,
    shapely geometries by their WKB.

    Raises:
        Unhashable: a part (or a field of one) of another type.
    """
    h = hashlib.sha256()
    _feed(h, parts)
    return h.hexdigest()


def _freeze(obj: Any, seen: set[int] | None = None) -> None:
    """Make every array reachable through ``obj``'s dataclass fields, tuples and lists read-only."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        obj.flags.writeable = False
    elif isinstance(obj, (tuple, list)):
        for item in obj:
            _freeze(item, seen)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            _freeze(getattr(obj, f.name), seen)


def cached_plan(parts: tuple[Any, ...], make: Callable[[], T]) -> T:
    """The plan of ``parts`` (everything it depends on): the cached one, or ``make()``'s, frozen and kept."""
    try:
        key = fingerprint(*parts)
    except Unhashable:
        with _LOCK:
            _STATS["uncached"] += 1
        return make()
    with _LOCK:
        if key in _PLANS:
            _PLANS.move_to_end(key)
            _STATS["hits"] += 1
            return _PLANS[key]
    plan = make()  # outside the lock: two threads may both plan a cavity, and keep either (the same bits)
    _freeze(plan)
    with _LOCK:
        _STATS["misses"] += 1
        _PLANS[key] = plan
        _PLANS.move_to_end(key)
        while len(_PLANS) > MAX_PLANS:
            _PLANS.popitem(last=False)
    return plan


def cached_of_plan(anchors: tuple[Any, ...], parts: tuple[Any, ...], make: Callable[[], T]) -> T:
    """What is made of a plan's parts (``anchors``: the toolpath and the distance fields, the same objects) and of
    ``parts`` (fingerprinted), e.g. the searched tool axes, which a cavity moved by a study shares: the cached one, or
    ``make()``'s, frozen and kept (the entry holds the anchors, so that their ids stay theirs while it lives)."""
    try:
        key = (*(id(a) for a in anchors), int(fingerprint(*parts)[:15], 16))
    except Unhashable:
        return make()
    with _LOCK:
        hit = _DERIVED.get(key)
        if hit is not None and all(a is b for a, b in zip(hit[0], anchors, strict=True)):
            _DERIVED.move_to_end(key)
            _STATS["derived_hits"] += 1
            return hit[1]
    value = make()
    _freeze(value)
    with _LOCK:
        _DERIVED[key] = (anchors, value)
        while len(_DERIVED) > MAX_PLANS:
            _DERIVED.popitem(last=False)
    return value


def clear() -> None:
    """Forget every cached plan and the counts."""
    with _LOCK:
        _PLANS.clear()
        _DERIVED.clear()
        for k in _STATS:
            _STATS[k] = 0


def stats() -> dict[str, int]:
    """Hits, misses and uncached plans since the last :func:`clear`, and the plans kept."""
    with _LOCK:
        return {**_STATS, "kept": len(_PLANS)}
