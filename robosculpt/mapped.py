"""Arrays that the workers of this host fill in place: ``.npy`` files in a folder, mapped by :func:`numpy.lib.format.open_memmap`.

* :class:`MappedArrays` creates the files of given (shape, dtype) and maps them here; its
  :class:`MappedHandle` (picklable: the folder and the names) maps them in other processes of
  this host, so that their rows reach the arrays without being pickled back.
* :func:`npz_stage` is where a large map is sampled: its arrays are ``.npy`` files in a hidden
  folder beside the output (on its file system: the pages are the disk's, not memory), and
  :meth:`NpzStage.finish` writes the ``.npz`` from them with :func:`numpy.savez` (through
  :func:`robosculpt.io.atomic_writer`: a reader never sees half of it), then removes the folder.

Each file gets its bytes on disk when it is made (``posix_fallocate``): a mapped page with no
disk behind it would kill the process (SIGBUS) when the disk fills.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import DTypeLike

from .errors import InvalidInput
from .io import output_folder, save_npz

__all__ = ["Specs", "MappedHandle", "MappedArrays", "NpzStage", "npz_stage"]

#: name -> (shape, dtype) of arrays to lay out.
Specs = Mapping[str, tuple[tuple[int, ...], DTypeLike]]


class MappedHandle(NamedTuple):
    """A picklable view of mapped arrays: a worker on this host maps them from their folder."""

    folder: str
    names: tuple[str, ...]

    def open(self, name: str) -> np.memmap:
        """The array ``name``, memory-mapped for writing."""
        return np.lib.format.open_memmap(os.path.join(self.folder, f"{name}.npy"), mode="r+")


def _reserve(path: str, size: int, field: str) -> None:
    """Give the file ``path`` its ``size`` bytes on disk now, or raise :class:`InvalidInput` when they are not free."""
    fd = os.open(path, os.O_RDWR)
    try:
        os.posix_fallocate(fd, 0, size)
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
            raise
        st = os.fstatvfs(fd)  # a file system without fallocate: then check the space instead
        if exc.errno == errno.ENOSPC or st.f_bavail * st.f_frsize < size:
            raise InvalidInput(
                "not enough free disk space", field=field, expected=f"{size / 1e6:.0f} MB free in its folder"
            ) from None
    finally:
        os.close(fd)


class MappedArrays:
    """Arrays of ``specs`` as ``.npy`` files in ``folder`` (made here), mapped; ``handle`` maps them elsewhere.

    Args:
        folder: An existing folder.
        specs: name -> (shape, dtype).
        field: Named by the error when the disk has no room.
        reserve: Give the files their bytes now (else they are sparse: a scratch folder in memory).
    """

    def __init__(self, folder: str, specs: Specs, field: str = "output", reserve: bool = True) -> None:
        self.arrays: dict[str, np.memmap] = {}
        for name, (shape, dtype) in specs.items():
            path = os.path.join(folder, f"{name}.npy")
            self.arrays[name] = np.lib.format.open_memmap(path, mode="w+", dtype=np.dtype(dtype), shape=tuple(shape))
            if reserve:
                _reserve(path, os.path.getsize(path), field)
        self.handle = MappedHandle(folder, tuple(specs))

    def open(self, name: str) -> np.ndarray:
        """The array ``name`` as mapped here (threads of this process share it)."""
        return self.arrays[name]


class NpzStage:
    """The arrays of an ``.npz`` laid out before they are computed, in a hidden folder beside ``path``."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._folder: str | None = None
        self.finished = False

    def allocate(self, specs: Specs) -> MappedArrays:
        """Lay out arrays of the given (shape, dtype) and map them; fill them before :meth:`finish`.

        Raises:
            InvalidInput: the output's folder has not twice their size free (the arrays, then the file).
        """
        if self._folder is not None:
            raise RuntimeError("allocated twice")
        folder = output_folder(self.path)
        size = sum(int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize for shape, dtype in specs.values())
        st = os.statvfs(folder)
        if st.f_bavail * st.f_frsize < 2 * size:  # the arrays, then the file written from them
            raise InvalidInput(
                "not enough free disk space", field=str(self.path), expected=f"{2 * size / 1e6:.0f} MB free in its folder"
            )
        # named as atomic_writer's temporaries: the folder of a killed map is removed by the next write beside it
        self._folder = tempfile.mkdtemp(prefix=f".{self.path.name}.{os.getpid()}.", suffix=".tmp", dir=folder)
        return MappedArrays(self._folder, specs, str(self.path))

    def finish(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Write ``arrays`` (the mapped ones among them) to the ``.npz``, atomically; then remove the folder."""
        if self.finished:
            raise RuntimeError("finished twice")
        save_npz(self.path, arrays)
        self.finished = True
        self.discard()

    def discard(self) -> None:
        """Remove the folder (arrays mapped from it stay readable here until they are dropped)."""
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)


@contextlib.contextmanager
def npz_stage(path: str | os.PathLike[str]) -> Iterator[NpzStage]:
    """An :class:`NpzStage` for ``path``; its folder is removed at the end, whatever happens."""
    stage = NpzStage(path)
    try:
        yield stage
        if not stage.finished:
            raise RuntimeError("the npz stage was not finished")
    finally:
        stage.discard()
