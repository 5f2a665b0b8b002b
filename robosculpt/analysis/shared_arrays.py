"""Where a map's workers write their rows: this process's memory, or one scratch file on this host.

:class:`MemoryArrays` serve workers that share this process's memory (threads, this process);
:class:`SharedArrays`, processes of this host, through a file in ``/dev/shm``; a scratch folder left
by a killed process is removed by the next map (:func:`remove_stale_scratch`).
"""

from __future__ import annotations

import glob
import os
from typing import Any

import numpy as np

from ..npz_file import MappedArrays, MappedHandle

__all__ = ["MemoryArrays", "SharedArrays", "SharedHandle", "remove_stale_scratch"]


class MemoryArrays:
    """Arrays in this process's memory, for workers that share it (:class:`ThreadExecutor`, :class:`SerialExecutor`).

    Args:
        specs: name -> (shape, dtype) of each array.
    """

    def __init__(self, specs: dict[str, tuple[tuple[int, ...], Any]]) -> None:
        self.arrays = {name: np.empty(shape, dtype) for name, (shape, dtype) in specs.items()}

    def open(self, name: str) -> np.ndarray:
        """The array ``name`` itself."""
        return self.arrays[name]


#: What a worker gets to write into :class:`SharedArrays` (the file's path and each array's place).
SharedHandle = MappedHandle


def _free_bytes(folder: str) -> int:
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


def remove_stale_scratch(base: str) -> list[str]:
    """Remove the ``robosculpt-PID-*`` scratch folders in ``base`` whose process no longer runs; return their paths.

    A map killed (SIGKILL, a crash) before it released its :class:`SharedArrays` leaves its file, as large as
    the map, in ``/dev/shm`` (memory); the next map removes it. A folder of a live process is left alone.
    """
    import shutil

    removed = []
    for path in glob.glob(os.path.join(glob.escape(base), "robosculpt-*-*")):
        pid = os.path.basename(path).split("-")[1]
        if not pid.isdigit() or int(pid) == os.getpid() or not os.path.isdir(path):
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
        except OSError:  # another user's live process
            continue
    return removed


class SharedArrays:
    """Arrays in one scratch file that workers on this host write into (no result pickled back, no concatenation).

    The file lives in a fresh folder ``robosculpt-PID-*`` under ``/dev/shm`` when it exists (else the temporary
    folder); folders of processes that no longer run (killed before :meth:`release`) are removed first;
    each array starts on a 64-byte boundary. Workers map it through ``handle``
    (a :class:`~robosculpt.npz_file.MappedHandle`); :meth:`release` removes the folder once they
    are done: the parent's mappings stay valid until its arrays are dropped.

    Args:
        specs: name -> (shape, dtype) of each array.
    """

    def __init__(self, specs: dict[str, tuple[tuple[int, ...], Any]]) -> None:
        import tempfile

        layout, end = {}, 0
        for name, (shape, dtype) in specs.items():
            layout[name] = (end, tuple(shape), np.dtype(dtype).str)
            end += -(-int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize // 64) * 64
        shm = "/dev/shm"
        base = shm if os.path.isdir(shm) and os.access(shm, os.W_OK) and _free_bytes(shm) > 2 * end + (1 << 20) else None
        remove_stale_scratch(base or tempfile.gettempdir())
        self.folder = tempfile.mkdtemp(prefix=f"robosculpt-{os.getpid()}-", dir=base)
        try:
            path = os.path.join(self.folder, "arrays")
            with open(path, "wb") as fh:
                fh.truncate(max(end, 1))
            mapped = MappedArrays(path, layout)
        except BaseException:
            self.release()
            raise
        self.arrays = mapped.arrays
        self.handle = mapped.handle

    def release(self) -> None:
        """Remove the file (the arrays stay readable here)."""
        import shutil

        shutil.rmtree(self.folder, ignore_errors=True)
