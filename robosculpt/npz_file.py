"""``.npz`` files written in place: members laid out first, filled through memory maps, closed with their CRCs.

Only for a large map sampled in place (``robosculpt manipulability`` unfiltered): every array in memory is
written by :func:`numpy.savez` (:func:`robosculpt.io.save_npz`). Issue 22 measured the alternative, the map's
arrays in ``.npy`` files mapped by :func:`numpy.lib.format.open_memmap` and the ``.npz`` written from them by
:func:`numpy.savez`: its write of a 1e6-sample map took 0.65 to 0.75 s longer (one more copy of 264 MB, its
CRC-32 on one core), against 2.5 s for the whole command (``scripts/bench_manipulability.py --writes``).

An ``.npz`` is a zip archive of ``.npy`` members. :class:`NpzWriter` writes one that
:func:`numpy.load` and :mod:`zipfile` read like :func:`numpy.savez`'s (stored, not compressed;
ZIP64 headers, so members and files may pass 4 GiB), in two ways:

* :meth:`NpzWriter.allocate` lays out members of known shape at the start of the file (a sparse
  file: nothing is written yet) and returns them as memory-mapped arrays. Workers fill them where
  they run (threads, or processes on this host through :class:`MappedHandle`), so the data reach
  the file without a copy; :meth:`NpzWriter.finish` then writes their CRC-32s into their headers.
* :meth:`NpzWriter.finish` writes every other array as a member straight from its own memory.

Each member's data starts on a 64-byte boundary of the file. The file itself is made by
:func:`npz_writer`, through :func:`robosculpt.io.atomic_writer`: a reader never sees half of it.
"""

from __future__ import annotations

import contextlib
import os
import struct
import time
import zlib
from collections.abc import Iterator, Mapping
from typing import IO, Any, NamedTuple

import numpy as np

from .io import atomic_writer

__all__ = ["NpzWriter", "MappedHandle", "npz_writer", "npy_header"]

_LOCAL = struct.Struct("<4s2B4HL2L2H")  # local file header (APPNOTE 4.3.7)
_CENTRAL = struct.Struct("<4s4B4HL2L5H2L")  # central directory header (4.3.12)
_END64 = struct.Struct("<4sQ2H2L4Q")  # ZIP64 end of central directory (4.3.14)
_LOCATOR64 = struct.Struct("<4sLQL")  # ZIP64 end of central directory locator (4.3.15)
_END = struct.Struct("<4s4H2LH")  # end of central directory (4.3.16)
_ZIP64 = 0xFFFFFFFF
_VERSION = 45  # 4.5: ZIP64
_ALIGN = 64


def npy_header(shape: tuple[int, ...], dtype: Any, start: int = 0) -> bytes:
    """A ``.npy`` version 1.0 header whose data begin at a multiple of 64 bytes when it begins at ``start``."""
    dtype = np.dtype(dtype)
    text = f"{{'descr': {dtype.str!r}, 'fortran_order': False, 'shape': {tuple(shape)!r}, }}"
    fixed = 10  # magic (6), version (2), header length (2)
    pad = -(start + fixed + len(text) + 1) % _ALIGN
    body = (text + " " * pad + "\n").encode("latin1")
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(body)) + body


class _Member(NamedTuple):
    key: str  # the array's name
    name: bytes  # the member's: key.npy
    offset: int  # of the local header
    header: bytes  # the .npy header
    size: int  # .npy header + data, bytes


def _dos_time() -> tuple[int, int]:
    t = time.localtime()
    return (t.tm_hour << 11) | (t.tm_min << 5) | (t.tm_sec // 2), ((t.tm_year - 1980) << 9) | (t.tm_mon << 5) | t.tm_mday


class MappedHandle(NamedTuple):
    """A picklable view of laid-out arrays: a worker on this host maps them from the file's path."""

    path: str
    layout: dict[str, tuple[int, tuple[int, ...], str]]  # name -> (data offset, shape, dtype)

    def open(self, name: str) -> np.memmap:
        """The array ``name``, memory-mapped for writing."""
        offset, shape, dtype = self.layout[name]
        return np.memmap(self.path, dtype=np.dtype(dtype), mode="r+", offset=offset, shape=shape)


class MappedArrays:
    """Arrays laid out in a file and mapped here; ``handle`` maps them in other processes of this host."""

    def __init__(self, path: str, layout: dict[str, tuple[int, tuple[int, ...], str]]) -> None:
        self.handle = MappedHandle(path, layout)
        self.arrays: dict[str, np.memmap] = {name: self.handle.open(name) for name in layout}

    def open(self, name: str) -> np.ndarray:
        """The array ``name`` as mapped here (threads of this process share it)."""
        return self.arrays[name]


class NpzWriter:
    """Writes an ``.npz`` archive into ``fh`` (opened ``"w+b"`` at its start); see the module's docstring.

    Args:
        fh: The file, opened ``"w+b"``.
        target: The path the file will have (for messages).
    """

    def __init__(self, fh: IO[bytes], target: str | None = None) -> None:
        self._fh = fh
        self._target = target or str(fh.name)
        self._members: list[_Member] = []
        self._mapped: dict[str, np.memmap] = {}
        self._end = 0
        self._time = _dos_time()
        self._finished = False
        self._crcs: dict[bytes, int] = {}

    def _local_header(self, name: bytes, crc: int, size: int) -> bytes:
        extra = struct.pack("<2H2Q", 1, 16, size, size)
        t, d = self._time
        flags = _utf8(name)
        return _LOCAL.pack(b"PK\x03\x04", _VERSION, 0, flags, 0, t, d, crc, _ZIP64, _ZIP64, len(name), len(extra)) + name + extra

    def _place(self, name: str, shape: tuple[int, ...], dtype: Any) -> tuple[_Member, int]:
        encoded = f"{name}.npy".encode()
        offset = self._end
        start = offset + len(self._local_header(encoded, 0, 0))
        header = npy_header(shape, dtype, start)
        nbytes = int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
        member = _Member(name, encoded, offset, header, len(header) + nbytes)
        self._members.append(member)
        self._end = start + member.size
        return member, start + len(header)

    def allocate(self, specs: Mapping[str, tuple[tuple[int, ...], Any]]) -> MappedArrays:
        """Lay out members of the given (shape, dtype) and map them; fill them before :meth:`finish`."""
        if self._members:
            raise RuntimeError("allocate before any other member")
        layout = {}
        for name, (shape, dtype) in specs.items():
            _, data = self._place(name, tuple(shape), dtype)
            layout[name] = (data, tuple(shape), np.dtype(dtype).str)
        self._reserve(self._end)
        mapped = MappedArrays(str(self._fh.name), layout)
        self._mapped = dict(mapped.arrays)
        return mapped

    def _reserve(self, size: int) -> None:
        """Give the file its ``size`` bytes on disk now: a mapped page with no disk behind it kills the process (SIGBUS)."""
        import errno

        from .errors import InvalidInput

        self._fh.flush()
        fd = self._fh.fileno()
        try:
            os.posix_fallocate(fd, 0, size)
            room = True
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                raise
            st = os.fstatvfs(fd)  # no room, or a file system without fallocate: then check the space instead
            room = exc.errno != errno.ENOSPC and st.f_bavail * st.f_frsize >= size
            if room:
                self._fh.truncate(size)
        if not room:
            raise InvalidInput(
                "not enough free disk space for the file", field=self._target, expected=f"{size / 1e6:.0f} MB free in its folder"
            )

    def _write_member(self, name: str, array: np.ndarray) -> None:
        member, data = self._place(name, array.shape, array.dtype)
        buffer = _bytes(array)
        crc = zlib.crc32(buffer, zlib.crc32(member.header))
        self._fh.seek(member.offset)
        self._fh.write(self._local_header(member.name, crc, member.size))
        self._fh.write(member.header)
        self._fh.write(buffer)
        self._crcs[member.name] = crc

    def finish(self, arrays: Mapping[str, Any]) -> None:
        """Write ``arrays`` (those allocated must be the mapped arrays themselves), the CRCs and the directory."""
        if self._finished:
            raise RuntimeError("finished twice")
        for name, mapped in self._mapped.items():
            given = arrays.get(name, mapped)
            if not (isinstance(given, np.ndarray) and given.shape == mapped.shape and np.shares_memory(given, mapped)):
                raise ValueError(f"{name}: an allocated member must be written through its mapped array")
            mapped.flags.writeable = False  # the file's CRC is taken now: later writes would break it
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(os.cpu_count() or 1) as pool:  # the members' CRC-32s side by side (zlib releases the GIL)
            crcs = list(pool.map(lambda m: zlib.crc32(_bytes(self._mapped[m.key]), zlib.crc32(m.header)), self._members))
        for member, crc in zip(list(self._members), crcs, strict=True):
            self._crcs[member.name] = crc
            self._fh.seek(member.offset)
            self._fh.write(self._local_header(member.name, crc, member.size) + member.header)
        for name, value in arrays.items():
            if name in self._mapped:
                continue
            arr = np.asarray(value)
            if arr.dtype.hasobject:
                raise TypeError(f"{name}: arrays of Python objects are not written")
            self._write_member(name, arr if arr.flags.c_contiguous else arr.copy(order="C"))  # a strided view: z_axis
        self._write_directory()
        self._finished = True

    def _write_directory(self) -> None:
        t, d = self._time
        start = self._end
        entries = []
        for m in self._members:
            extra = struct.pack("<2H3Q", 1, 24, m.size, m.size, m.offset)
            version = (_VERSION, 3, _VERSION, 0)  # made by 4.5 on Unix, needs 4.5, reserved
            sizes = (self._crcs[m.name], _ZIP64, _ZIP64, len(m.name), len(extra), 0)  # CRC, sizes in the extra; no comment
            place = (0, 0, 0o600 << 16, _ZIP64)  # disk, internal and external (rw-------) attributes, offset in the extra
            header = _CENTRAL.pack(b"PK\x01\x02", *version, _utf8(m.name), 0, t, d, *sizes, *place)
            entries.append(header + m.name + extra)
        directory = b"".join(entries)
        count, end64 = len(entries), start + len(directory)
        tail = _END64.pack(b"PK\x06\x06", 44, _VERSION, _VERSION, 0, 0, count, count, len(directory), start)
        tail += _LOCATOR64.pack(b"PK\x06\x07", 0, end64, 1)
        tail += _END.pack(b"PK\x05\x06", 0, 0, min(count, 0xFFFF), min(count, 0xFFFF), _ZIP64, _ZIP64, 0)
        self._fh.seek(start)
        self._fh.write(directory + tail)
        self._fh.flush()


def _utf8(name: bytes) -> int:
    """The general-purpose flag of a member's name: bit 11 (UTF-8) unless it is ASCII, as :mod:`zipfile` sets it."""
    return 0 if name.isascii() else 0x800


def _bytes(array: np.ndarray) -> Any:
    """The bytes of a C-contiguous array, without a copy."""
    return array.reshape(-1).view(np.uint8) if array.size else b""


@contextlib.contextmanager
def npz_writer(path: str | os.PathLike[str]) -> Iterator[NpzWriter]:
    """An :class:`NpzWriter` on a temporary file beside ``path``, renamed to ``path`` once finished."""
    with atomic_writer(path, "w+b") as fh:
        writer = NpzWriter(fh, str(path))
        yield writer
        if not writer._finished:
            raise RuntimeError("the npz writer was not finished")
