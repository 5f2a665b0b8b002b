"""Small validators used at the package's boundaries (files, CLI, public functions)."""

from __future__ import annotations

import math
import os
import stat
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidInput

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def finite_number(value: object, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """Return ``value`` as a float, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidInput("must be a number", field=field, value=value)
    try:
        v = float(value)
    except OverflowError:  # an int beyond float range (TOML and JSON integers are unbounded in Python)
        raise InvalidInput("out of range", field=field, value=_short(value), expected="a finite number") from None
    if not math.isfinite(v):
        raise InvalidInput("must be finite", field=field, value=value)
    if positive and v <= 0:
        raise InvalidInput("must be positive", field=field, value=value, expected="> 0")
    if nonneg and v < 0:
        raise InvalidInput("must not be negative", field=field, value=value, expected=">= 0")
    return v


def _short(value: object) -> Any:
    """``value`` for a message: an int of more than 20 digits as its digit count (``str`` of 10**5000 is refused)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**20:
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    return value


def boolean(value: object, field: str) -> bool:
    """``value`` if it is ``true`` or ``false``: ``"no"``, 0 or 1 are refused (a TOML string is not a switch)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidInput("must be true or false", field=field, value=value, expected="a boolean")
    return bool(value)


def _is_number(x: object) -> bool:
    return not isinstance(x, (bool, np.bool_)) and isinstance(x, (int, float, np.integer, np.floating))


def _all_numbers(value: object) -> bool:
    """True when every element of ``value`` (an array, or lists and tuples nested) is an int or a float, no bool or text."""
    todo = [value]
    while todo:  # a stack, not recursion: nesting depth is the user's
        v = todo.pop()
        if isinstance(v, np.ndarray):
            if v.dtype.kind not in "iuf":
                return False
        elif isinstance(v, (list, tuple)):
            todo.extend(v)
        elif not _is_number(v):
            return False
    return True


def numeric_array(value: object, field: str, what: str = "must be a list of numbers") -> np.ndarray:
    """``value`` as a float array if every element is a number (``true`` or ``"1"`` are not), else raise ``what``."""
    if not _all_numbers(value):
        raise InvalidInput(what, field=field, value=value)
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting
        raise InvalidInput(what, field=field, value=value) from exc


def finite_vector(value: object, field: str, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array of the given length (numbers only: no booleans, no strings)."""
    arr = numeric_array(value, field)
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        raise InvalidInput(
            "has the wrong shape",
            field=field,
            value=arr.shape,
            expected=f"a list of {length} numbers" if length else "a flat list",
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInput("must be finite", field=field, value=arr.tolist())
    return arr


def positive_int(value: object, field: str) -> int:
    """Return ``value`` as a positive int, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise InvalidInput("must be a positive integer", field=field, value=_short(value))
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


#: Most joints a robot may have (a serial arm has a handful; 50 bounds every array by the joint count): DH tables
#: and URDFs are checked against it when read, before Pinocchio allocates its data.
MAX_JOINTS = 50
#: Largest input files read: TOML tables (task files, DH tables), URDFs, result files (bytes).
MAX_TOML_BYTES = 1 << 20
MAX_URDF_BYTES = 64 << 20
MAX_RESULT_BYTES = 8 << 30


def regular_file(path: object, field: str, max_bytes: int, what: str = "file") -> Path:
    """``path`` as a Path if it is a regular file of at most ``max_bytes``, else raise naming ``field``.

    Only regular files are read: a FIFO, a device or a directory is refused before it is opened
    (opening a FIFO would block).
    """
    p = Path(path_like(path, field))
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InvalidInput(f"no such {what}", field=field, value=str(p)) from None
    except OSError as exc:
        raise InvalidInput(f"cannot read the {what}: {exc.strerror}", field=field, value=str(p)) from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise InvalidInput(f"the {what} is {kind}", field=field, value=str(p), expected="a regular file")
    if st.st_size > max_bytes:
        raise InvalidInput(
            f"the {what} is too large", field=field, value=f"{st.st_size} bytes", expected=f"at most {max_bytes} bytes"
        )
    return p


def read_text(path: object, field: str, max_bytes: int, what: str = "file") -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` (see :func:`regular_file`)."""
    p = regular_file(path, field, max_bytes, what)
    try:
        return p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"the {what} is not UTF-8 text (byte {exc.start})", field=field, value=str(p)) from None
    except OSError as exc:
        raise InvalidInput(f"cannot read the {what}: {exc.strerror}", field=field, value=str(p)) from None


def bounded_int(value: object, field: str, upper: int, lower: int = 1) -> int:
    """``value`` as an int in [lower, upper], else raise with the bound in the message."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInput("must be an integer", field=field, value=value, expected=f"in [{lower}, {upper}]")
    if not lower <= int(value) <= upper:
        raise InvalidInput("out of range", field=field, value=int(value), expected=f"in [{lower}, {upper}]")
    return int(value)


def shown_value(value: object) -> Any:
    """``value`` itself when short (None, a number, a short string), else ``<TypeName>``; a huge integer as
    :func:`_short` shows it (its digits cannot even be printed past 4300)."""
    if value is None or isinstance(value, (bool, int, float, np.number)) or (isinstance(value, str) and len(value) <= 60):
        return _short(value)
    return f"<{type(value).__name__}>"


def instance_of(value: object, kind: type | tuple[type, ...], field: str, expected: str) -> Any:
    """``value`` if it is a ``kind``, else raise :class:`InvalidInput` naming ``field``, the value's type and ``expected``."""
    if not isinstance(value, kind):
        raise InvalidInput(f"must be {expected}, not {type(value).__name__}", field=field, value=shown_value(value))
    return value


def path_like(value: object, field: str) -> str | os.PathLike[str]:
    """``value`` if it is a file path (``str`` or ``os.PathLike``), else raise naming ``field``."""
    if not isinstance(value, (str, os.PathLike)):
        raise InvalidInput(
            f"must be a file path (str or os.PathLike), not {type(value).__name__}", field=field, value=shown_value(value)
        )
    return value


def array_of_shape(value: object, field: str, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None: any length on that axis), numbers only, else raise ``what`` expected."""
    arr = numeric_array(value, field, f"must be {what}")
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)):
        raise InvalidInput("has the wrong shape", field=field, value=arr.shape, expected=what)
    return arr


#: Deepest nesting of arrays and tables read from a TOML file (the shipped files nest 3 deep).
MAX_TOML_DEPTH = 32
#: TOML integers are 64-bit (TOML 1.0, "Integer"); Python's parser reads any size, so the range is checked here.
_INT64 = (-(1 << 63), (1 << 63) - 1)


def parse_toml(text: str, field: str) -> dict[str, Any]:
    """Parse TOML ``text`` (the file named ``field``), refusing deep nesting and integers outside 64 bits.

    Raises:
        InvalidInput: not TOML, nested deeper than :data:`MAX_TOML_DEPTH` (the parser recurses:
            5000 nested arrays exhaust Python's stack), or an integer outside the 64-bit range
            that TOML 1.0 defines (``10**400`` is no float either).
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInput(f"not valid TOML: {exc}", field=field) from exc
    except RecursionError:
        raise InvalidInput(
            "nested too deeply", field=field, expected=f"at most {MAX_TOML_DEPTH} levels of arrays and tables"
        ) from None
    todo: list[tuple[str, Any, int]] = [(k, v, 1) for k, v in doc.items()]
    while todo:  # a stack, not recursion
        key, v, depth = todo.pop()
        if depth > MAX_TOML_DEPTH:
            raise InvalidInput("nested too deeply", field=f"{field}: {key}", expected=f"at most {MAX_TOML_DEPTH} levels")
        if isinstance(v, dict):
            todo.extend((f"{key}.{k}", x, depth + 1) for k, x in v.items())
        elif isinstance(v, list):
            todo.extend((f"{key}[{i}]", x, depth + 1) for i, x in enumerate(v))
        elif isinstance(v, int) and not isinstance(v, bool) and not _INT64[0] <= v <= _INT64[1]:
            raise InvalidInput("integer out of range", field=f"{field}: {key}", value=_short(v), expected="a 64-bit integer")
    return doc
