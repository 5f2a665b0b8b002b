"""What every figure shares: matplotlib's pyplot on the Agg backend, array checks, titles, the atomic save."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .. import schema
from ..errors import InvalidInput
from ..io import atomic_writer

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["Data", "pyplot", "need", "title", "save"]

#: The arrays of a result file, as :func:`robosculpt.io.load_npz` returns them.
Data = Mapping[str, Any]


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def need(data: Data, *keys: str) -> None:
    missing = [k for k in keys if k not in data]
    if missing:
        raise InvalidInput("the result file lacks arrays for this figure", field="file", value=missing)


def title(data: Data, what: str) -> str:
    name = str(data[schema.TASK_NAME]) if schema.TASK_NAME in data else "task"
    return f"{name}: {what}"


def save(fig: Figure, folder: str | os.PathLike[str], stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.pdf`` in ``folder`` (atomically); return the paths."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field="output", value=str(folder))
    out = []
    for ext in ("png", "pdf"):
        path = folder / f"{stem}.{ext}"
        with atomic_writer(path, "wb") as fh:
            fig.savefig(fh, format=ext, dpi=110)
        out.append(path)
    pyplot().close(fig)
    return out
