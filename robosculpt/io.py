"""Result files: the one atomic writer, and ``.npz``/JSON readers with clear errors.

Every file robosculpt writes goes through :func:`atomic_writer`: the bytes go to a
hidden temporary file beside the target, which is renamed over the target only once
it is complete, so a reader never sees half a file and an interrupted write leaves
the previous file (or none) in place. The new file gets the user's umask, as an
ordinary ``open`` would give it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import InvalidInput

__all__ = ["atomic_writer", "atomic_write_text", "atomic_write_bytes", "save_npz", "load_npz", "load_json", "output_folder"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def output_folder(path: str | os.PathLike[str]) -> Path:
    """The folder ``path`` will be written into; raise :class:`InvalidInput` unless it exists."""
    folder = Path(path).parent
    folder = folder if str(folder) else Path(".")
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field="output", value=str(folder))
    return folder


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success rename it to ``path``, on any error remove it.

    Args:
        path: The file to (re)write.
        mode: ``"wb"`` (binary) or ``"w"`` (UTF-8 text).

    Raises:
        InvalidInput: The output folder does not exist.
    """
    if mode not in ("wb", "w"):
        raise InvalidInput("unsupported mode", field="mode", value=mode, expected="'wb' or 'w'")
    target = Path(path)
    folder = output_folder(target)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        encoding = None if mode == "wb" else "utf-8"
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            yield fh
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_writer(path, "w") as fh:
        fh.write(text)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_writer(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def save_npz(path: str | os.PathLike[str], arrays: Mapping[str, Any]) -> Path:
    """Write named arrays to ``path`` (.npz, uncompressed) atomically."""
    with atomic_writer(path, "wb") as fh:
        np.savez(fh, **arrays)
    return Path(path)


def load_npz(path: str | os.PathLike[str], required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read a .npz file into a dict, checking that ``required`` arrays are present."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInput("no such result file", field="file", value=str(path))
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"not a readable .npz file: {exc}", field="file", value=str(path)) from exc
    missing = [k for k in required if k not in data]
    if missing:
        raise InvalidInput("the file lacks required arrays", field=str(path), value=missing, expected=", ".join(required))
    return data


def load_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file, or raise :class:`InvalidInput` naming the file."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InvalidInput("no such file", field="file", value=str(path)) from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidInput(f"not a readable JSON file: {exc}", field="file", value=str(path)) from exc
