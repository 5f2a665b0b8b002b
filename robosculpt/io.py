"""Result files: atomic ``.npz`` writing and reading with clear errors."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import InvalidInput

__all__ = ["save_npz", "load_npz"]


def save_npz(path: str | os.PathLike, arrays: dict) -> Path:
    """Write named arrays to ``path`` (.npz) through a temporary file and a rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field="output", value=str(folder))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_npz(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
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
