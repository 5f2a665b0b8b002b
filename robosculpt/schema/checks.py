"""The checks that come from a kind's declaration: on writing (exactly what is declared) and on reading.

:func:`check_written` guards the writers: an array a kind does not declare, of another dtype or
shape, is a bug of the package (:class:`ResultKindError`, exit 70), caught before the file is written.
:func:`validate` guards the readers: a file's kind, its declared arrays' shapes and dtypes, numbers
finite, a stopped run's record, joint values and increasing times; its errors name the file, the
array, the value found and what was expected (one line, exit 2).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import InvalidInput
from . import names as N
from .declare import DTYPES, Array, Dim, Kind
from .kinds import RUN, kind_of

__all__ = ["validate", "check_written", "ResultKindError", "MAX_JOINT_VALUE", "FAILURE_ARRAYS"]

#: Largest joint value a result file may hold (rad or m): beyond, a revolute angle has lost its digits and a
#: prismatic stroke is no robot's (``q = 1e308`` made the view's positions overflow to NaN).
MAX_JOINT_VALUE = 1e6
#: The record of a stopped run: its time and message go together; the kind and the sample index are optional.
FAILURE_ARRAYS = (N.FAILURE_TIME, N.FAILURE_MESSAGE, N.FAILURE_KIND, N.FAILURE_INDEX)


class ResultKindError(RuntimeError):
    """A writer was about to write arrays its kind does not declare: a bug of the package, not of the input
    (the CLI's internal error, exit 70)."""

    def __init__(self, message: str, name: str, found: object = None, declared: str | None = None) -> None:
        super().__init__(f"{name}: {message}" + (f" (got {found!r}, declared {declared})" if declared is not None else ""))


def _shown(dims: tuple[Dim, ...]) -> str:
    return "(" + ", ".join(str(d) for d in dims) + ("," if len(dims) == 1 else "") + ")"


def _check_shape(name: str, decl: Array, shape: tuple[int, ...], bound: dict[str, int], source: str) -> None:
    """Bind ``decl``'s letters to ``shape`` in ``bound`` (per member of a family); raise naming the array."""
    suffix = name if decl.family else ""
    dims = decl.dims
    ok = len(shape) == len(dims)
    if ok:
        for size, want in zip(shape, dims, strict=True):
            key = f"{want}[{suffix}]" if suffix and isinstance(want, str) else want
            have = bound.setdefault(key, size) if isinstance(key, str) else key
            ok = ok and size == have
    if not ok:
        keys = [f"{w}[{suffix}]" if suffix and isinstance(w, str) else w for w in dims]
        expected = tuple(bound.get(k, w) if isinstance(k, str) else w for k, w in zip(keys, dims, strict=True))
        raise InvalidInput(
            "array has the wrong shape", field=f"{source}: {name}", value=shape, expected=f"{_shown(expected)} ({decl.shape})"
        )


def _check_dtype(name: str, decl: Array, dtype: np.dtype, source: str) -> None:
    _, read, words = DTYPES[decl.dtype]
    if dtype.kind not in read:
        what = {"U": "text", "b1": "boolean", "i8": "integer"}.get(decl.dtype, "numeric")
        raise InvalidInput(
            f"array is not {what}", field=f"{source}: {name}", value=str(dtype), expected=f"{words} ({decl.dtype})"
        )


def check_written(arrays: Mapping[str, object], kind: Kind | None = None) -> Kind:
    """Check that ``arrays`` are exactly what their kind declares (names, dtypes, shapes, the required ones).

    Args:
        arrays: name -> array, as about to be written; their kind in ``result_kind`` unless ``kind``.

    Raises:
        ResultKindError: naming the array, what it is and what is declared.
    """
    kind = kind or kind_of(arrays)
    if kind is None:
        raise ResultKindError("arrays of no declared kind", N.KIND, str(arrays.get(N.KIND)), "a kind of schema.KINDS")
    missing = [k for k in kind.required if k not in arrays]
    if missing:
        raise ResultKindError("lacks required arrays", kind.name, missing, ", ".join(kind.required))
    declared = kind.declared(arrays)
    bound: dict[str, int] = {}
    for name, value in arrays.items():
        decl = declared.get(name)
        if decl is None:
            raise ResultKindError(f"array not declared by the {kind.name} kind", name, "", ", ".join(kind.names))
        arr = np.asarray(value)
        want = DTYPES[decl.dtype][0]
        same = arr.dtype.kind == "U" if decl.dtype == "U" else arr.dtype == np.dtype(want)
        if not same:
            raise ResultKindError("array of another dtype than declared", name, str(arr.dtype), decl.dtype)
        try:
            _check_shape(name, decl, arr.shape, bound, kind.name)
        except InvalidInput as exc:
            raise ResultKindError(exc.message, name, arr.shape, str(exc.expected)) from None
    return kind


def _check_failure(data: Mapping[str, object], source: str) -> None:
    """A stopped run's record: ``failure_time`` with ``failure_message`` (their types are declared)."""
    present = [k for k in FAILURE_ARRAYS if k in data]
    if not present:
        return
    for need in (N.FAILURE_TIME, N.FAILURE_MESSAGE):
        if need not in data:
            raise InvalidInput(
                "the record of a stopped run is incomplete",
                field=f"{source}: {need}",
                value=None,
                expected=f"{N.FAILURE_TIME} and {N.FAILURE_MESSAGE} together (found {', '.join(present)})",
            )
    for name in present:
        arr = np.asarray(data[name])
        decl = RUN.declared([name])[name]
        if arr.shape != () or arr.dtype.kind not in DTYPES[decl.dtype][1]:
            raise InvalidInput(
                "has the wrong type",
                field=f"{source}: {name}",
                value=f"{arr.dtype} of shape {arr.shape}",
                expected={"f8": "a number", "i8": "an integer", "U": "a text"}[decl.dtype],
            )


def _check_values(data: Mapping[str, object], kind: Kind, source: str) -> None:
    """Finite numbers (inf where declared), joint values in range, increasing times."""
    declared = kind.declared(data)
    for name, value in data.items():
        arr = np.asarray(value)
        if arr.dtype.kind != "f":
            continue
        decl = declared.get(name)
        bad = np.isnan(arr) if decl is not None and decl.infinite else ~np.isfinite(arr)
        if bad.any():
            where = np.argwhere(bad)[0]
            raise InvalidInput(
                "array holds NaN or inf",
                field=f"{source}: {name}",
                value=f"at index {tuple(int(i) for i in where)}",
                expected="finite values",
            )
    q = np.asarray(data[N.Q]) if N.Q in data else np.zeros(0)
    if q.size and float(np.abs(q.astype(float)).max()) > MAX_JOINT_VALUE:
        where = np.unravel_index(int(np.abs(q.astype(float)).argmax()), q.shape)
        raise InvalidInput(
            "joint value out of range",
            field=f"{source}: {N.Q}",
            value=f"{float(q[where]):.3g} at index {tuple(int(i) for i in where)}",
            expected=f"|q| <= {MAX_JOINT_VALUE:g} (rad or m)",
        )
    t = np.asarray(data[N.T], dtype=float) if N.T in data else np.zeros(0)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InvalidInput("times must increase", field=f"{source}: {N.T}", value=f"t[{k + 1}] after t[{k}]")


def validate(data: Mapping[str, object], source: str = "file") -> Kind:
    """Check a result file's arrays on reading: its kind, its declared arrays' shapes and dtypes, the values.

    Arrays the kind does not declare are left alone but for finiteness (a file of another planner may hold more).

    Raises:
        InvalidInput: naming the file and the array, the shape or value found and what was expected.
    """
    kind = kind_of(data)
    if kind is None:
        raise InvalidInput(
            "nothing to plot or read: not a robosculpt result file",
            field=source,
            expected="a file of robosculpt task, ik, manipulability or placement",
        )
    kind.check(data, source)
    _check_failure(data, source)
    bound: dict[str, int] = {}
    for name, decl in kind.declared(data).items():
        arr = np.asarray(data[name])
        _check_shape(name, decl, arr.shape, bound, source)
        if name not in FAILURE_ARRAYS:  # checked with their record
            _check_dtype(name, decl, arr.dtype, source)
    if bound.get(kind.samples) == 0:
        raise InvalidInput("the file holds no samples", field=f"{source}: {N.T}", value=0, expected="at least 1 sample")
    if "m" in bound and "n" in bound and bound["m"] < bound["n"] and N.PATH_TIME not in data:  # a constrained run may slow
        raise InvalidInput(
            "the run is longer than its task", field=f"{source}: {N.T}", value=bound["n"], expected=f"<= {bound['m']}"
        )
    _check_values(data, kind, source)
    return kind
