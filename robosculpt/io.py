"""Result files: the one atomic writer, and the ``.npz`` reader with clear errors.

Every file robosculpt writes goes through :func:`atomic_writer`: the bytes go to a
hidden temporary file beside the target, which is renamed over the target only once
it is complete, so a reader never sees half a file and an interrupted write leaves
the previous file (or none) in place; the temporary is removed on any error or
interrupt, and one left by a killed process (its name carries the writer's pid) is
removed by the next write to the same path. The new file gets the user's umask, as
an ordinary ``open`` would give it.
"""

from __future__ import annotations

import contextlib
import glob
import math
import os
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from . import _signals
from ._validate import MAX_RESULT_BYTES, regular_file
from .errors import InvalidInput

__all__ = [
    "atomic_writer",
    "atomic_write_text",
    "atomic_write_bytes",
    "staged_folder",
    "save_npz",
    "load_npz",
    "output_folder",
    "check_output_file",
    "check_output_dir",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def output_folder(path: str | os.PathLike[str], field: str = "output") -> Path:
    """The folder ``path`` will be written into; raise :class:`InvalidInput` (naming ``field``) unless it exists."""
    folder = Path(path).parent
    folder = folder if str(folder) else Path(".")
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field=field, value=str(folder))
    return folder


def check_output_file(path: str | os.PathLike[str], field: str = "output") -> Path:
    """Check, before any work, that ``path`` can be written: its folder exists and is writable, it is no folder."""
    target = Path(path)
    folder = output_folder(target, field)
    if target.is_dir():
        raise InvalidInput("the output is a folder", field=field, value=str(target), expected="a file path")
    if target.exists() and not target.is_file():
        raise InvalidInput("the output is not a regular file", field=field, value=str(target))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InvalidInput("the output folder is not writable", field=field, value=str(folder))
    return target


def check_output_dir(path: str | os.PathLike[str], field: str = "output") -> Path:
    """Check, before any work, that ``path`` is or can be made a writable folder."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise InvalidInput("the output folder is a file", field=field, value=str(target), expected="a folder path")
    parent = target if target.exists() else target.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidInput("the output folder cannot be written", field=field, value=str(target))
    return target


def _remove_stale_temporaries(folder: Path, name: str) -> None:
    """Remove ``.NAME.PID.*.tmp`` files and folders of writers that no longer run (a killed write's leftovers)."""
    for tmp in folder.glob(f".{glob.escape(name)}.*.tmp"):
        parts = tmp.name[len(name) + 2 :].split(".")
        if not parts or not parts[0].isdigit():
            continue
        try:
            os.kill(int(parts[0]), 0)
        except ProcessLookupError:
            if tmp.is_dir() and not tmp.is_symlink():  # a staged folder (staged_folder)
                shutil.rmtree(tmp, ignore_errors=True)
            with contextlib.suppress(OSError):
                tmp.unlink()
        except OSError:
            continue


@overload
def atomic_writer(
    path: str | os.PathLike[str], mode: Literal["wb", "w+b"] = "wb"
) -> contextlib.AbstractContextManager[IO[bytes]]: ...
@overload
def atomic_writer(path: str | os.PathLike[str], mode: Literal["w"]) -> contextlib.AbstractContextManager[IO[str]]: ...
def atomic_writer(path: str | os.PathLike[str], mode: str = "wb") -> contextlib.AbstractContextManager[IO[bytes] | IO[str]]:
    """Open a temporary file beside ``path``; on success rename it to ``path``, on any error remove it.

    Args:
        path: The file to (re)write.
        mode: ``"wb"`` (binary), ``"w"`` (UTF-8 text) or ``"w+b"`` (binary, readable and mappable:
            the handle's ``name`` is then the temporary file's path).

    Raises:
        InvalidInput: The output folder does not exist.
    """
    if mode not in ("wb", "w", "w+b"):
        raise InvalidInput("unsupported mode", field="mode", value=mode, expected="'wb', 'w' or 'w+b'")
    return _atomic_writer(Path(path), mode)


@contextlib.contextmanager
def _atomic_writer(target: Path, mode: str) -> Iterator[IO[bytes] | IO[str]]:
    """:func:`atomic_writer`'s work, once its mode is known."""
    folder = output_folder(target)
    _remove_stale_temporaries(folder, target.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=folder)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        if mode == "w+b":
            os.close(fd)
            with open(tmp, "r+b") as fh:
                yield fh
        else:
            with os.fdopen(fd, mode, encoding=None if mode == "wb" else "utf-8") as fh:
                yield fh
        _signals.check()  # a stop signal whose KeyboardInterrupt a library swallowed: no result committed
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def staged_folder(path: str | os.PathLike[str], last: str = "index.html") -> Iterator[Path]:
    """A temporary folder beside ``path`` to write a set of files into; they appear in ``path`` together at the end.

    A new ``path`` is the temporary folder renamed (atomic). Into an existing folder the files move by renames,
    its old ``last`` file removed first and the new one moved last (so a folder with ``last`` is complete), stop
    signals deferred meanwhile (:func:`robosculpt._signals.deferred`); its other files stay. On any error or
    interrupt the temporary folder is removed and ``path`` is left as it was; one left by a killed process
    (its name carries the pid) is removed by the next staging beside it.

    Raises:
        InvalidInput: ``path`` is a file.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise InvalidInput("the output folder is a file", field="output", value=str(target), expected="a folder path")
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(target.parent, target.name)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _signals.check()
        with _signals.deferred():
            try:
                os.rename(tmp, target)  # a new (or empty) folder: one rename
            except OSError:
                _move_into(tmp, target, last)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _move_into(source: Path, target: Path, last: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        (target / last).unlink()
    for root, _, files in os.walk(source):
        here = target / Path(root).relative_to(source)
        here.mkdir(exist_ok=True)
        for name in files:
            if Path(root) != source or name != last:
                os.replace(os.path.join(root, name), here / name)
    if (source / last).exists():
        os.replace(source / last, target / last)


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


def save_npz(path: str | os.PathLike[str], arrays: Mapping[str, ArrayLike]) -> Path:
    """Write named arrays to ``path`` (.npz, uncompressed) atomically."""
    with atomic_writer(path, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]  # (the stub checks each array against allow_pickle: bool)
    return Path(path)


def load_npz(path: str | os.PathLike[str], required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read a .npz file (a regular file, at most 8 GiB) into a dict, checking that ``required`` arrays are present."""
    path = regular_file(path, "file", MAX_RESULT_BYTES, "result file")
    try:
        _check_members(path)
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InvalidInput(f"not a readable .npz file: {first}", field="file", value=str(path)) from exc
    missing = [k for k in required if k not in data]
    if missing:
        raise InvalidInput("the file lacks required arrays", field=str(path), value=missing, expected=", ".join(required))
    return data


def _check_members(path: Path) -> None:
    """Refuse, before any array is read, a file that is not a zip archive (a ``.npy``) and a member whose header
    declares more data than the member holds (a 60-byte ``.npy`` declaring 7e11 elements would be allocated first),
    or members that expand to more than :data:`MAX_RESULT_BYTES`.

    Raises:
        ValueError: naming the member (made an :class:`InvalidInput` by :func:`load_npz`).
    """
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic == b"\x93NUMPY":
        raise ValueError("a single array (.npy), not an archive of named arrays (.npz)")
    with zipfile.ZipFile(path) as z:
        members = [i for i in z.infolist() if i.filename.endswith(".npy")]
        if sum(i.file_size for i in members) > MAX_RESULT_BYTES:
            raise ValueError(f"its arrays expand to more than {MAX_RESULT_BYTES} bytes")
        for info in members:
            with z.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    continue  # left to numpy (version 3.0 headers: UTF-8 field names)
                need = math.prod(shape) * dtype.itemsize
                have = info.file_size - fh.tell()
            if need > have:
                raise ValueError(f"array {info.filename[:-4]!r} declares {need} bytes of data, the file holds {have}")
