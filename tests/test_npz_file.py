"""npz files written in place: read back by numpy, zipfile and Info-ZIP exactly as numpy.savez's, atomically."""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from robosculpt.npz_file import MappedHandle, npz_writer

ARRAYS = {
    "floats": np.random.default_rng(0).standard_normal((1000, 7)),
    "text": np.array("kernel"),
    "empty": np.zeros((0, 3)),
    "ints": np.arange(5, dtype=np.int64),
    "words": np.array(["ab", "cde"]),
    "flags": np.array([True, False, True]),
    "strided": np.random.default_rng(1).standard_normal((10, 3, 3))[:, :, 2],
    "scalar": np.array(3.5),
    "μ1 ünïcode": np.arange(3.0),  # a non-ASCII name: the UTF-8 flag
}


def save_npz_stored(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Every member written from its own memory (none laid out): the writer's other way."""
    with npz_writer(path) as writer:
        writer.finish(arrays)


def _read(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _same_as_savez(path: Path, arrays: dict[str, np.ndarray], tmp_path: Path) -> None:
    reference = tmp_path / "savez.npz"
    np.savez(reference, **arrays)
    ours, theirs = _read(path), _read(reference)
    assert list(ours) == list(theirs)
    for k in theirs:
        assert ours[k].dtype == theirs[k].dtype and ours[k].shape == theirs[k].shape, k
        assert np.array_equal(ours[k], theirs[k]), k
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None  # every member's CRC-32
        assert [i.compress_type for i in zf.infolist()] == [zipfile.ZIP_STORED] * len(arrays)


def test_save_reads_back_as_savez(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    save_npz_stored(path, ARRAYS)
    _same_as_savez(path, ARRAYS, tmp_path)


@pytest.mark.skipif(shutil.which("unzip") is None, reason="Info-ZIP's unzip is not installed")
def test_info_zip_checks_the_archive(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    with npz_writer(path) as writer:
        mapped = writer.allocate({"big": ((5000, 3), np.float64)})
        mapped.arrays["big"][:] = 1.5
        writer.finish({"big": mapped.arrays["big"], **ARRAYS})
    out = subprocess.run(["unzip", "-t", str(path)], capture_output=True, text=True)
    assert out.returncode == 0 and "No errors detected" in out.stdout


def test_allocated_members_are_the_file(tmp_path: Path) -> None:
    """Writes through the mapped arrays (here and from a handle, as another process would) land in the file."""
    path = tmp_path / "m.npz"
    specs = {"q": ((4096, 7), np.float64), "index": ((4096,), np.int64)}
    with npz_writer(path) as writer:
        mapped = writer.allocate(specs)
        mapped.arrays["q"][:2048] = 2.0
        handle = MappedHandle(*mapped.handle)  # what a worker unpickles
        handle.open("q")[2048:] = 3.0
        handle.open("index")[:] = np.arange(4096)
        for a in mapped.arrays.values():
            assert a.ctypes.data % 64 == 0  # each member's data on a 64-byte boundary
        writer.finish({"q": mapped.arrays["q"], "index": mapped.arrays["index"], "extra": np.array("x")})
    back = _read(path)
    assert np.all(back["q"][:2048] == 2.0) and np.all(back["q"][2048:] == 3.0)
    assert np.array_equal(back["index"], np.arange(4096)) and str(back["extra"]) == "x"
    _same_as_savez(path, back, tmp_path)
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():  # the data start (after both headers) is aligned in the file itself
            with open(path, "rb") as fh:
                fh.seek(info.header_offset + 26)
                name_len, extra_len = (int(x) for x in np.frombuffer(fh.read(4), "<u2"))
            header_len = int(np.frombuffer(zf.read(info.filename)[8:10], "<u2")[0])
            data = info.header_offset + 30 + name_len + extra_len + 10 + header_len
            assert data % 64 == 0, info.filename


def test_an_allocated_member_must_come_from_its_map(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    with pytest.raises(ValueError, match="q: an allocated member"), npz_writer(path) as writer:
        writer.allocate({"q": ((10, 2), np.float64)})
        writer.finish({"q": np.zeros((10, 2))})
    assert list(tmp_path.iterdir()) == []  # nothing half-written, no temporary left


def test_an_error_before_finishing_leaves_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    save_npz_stored(path, {"a": np.arange(3)})
    with pytest.raises(KeyboardInterrupt), npz_writer(path) as writer:
        writer.allocate({"q": ((1000, 7), np.float64)})
        raise KeyboardInterrupt
    assert sorted(os.listdir(tmp_path)) == ["m.npz"] and list(_read(path)) == ["a"]
    with pytest.raises(RuntimeError, match="not finished"), npz_writer(path) as writer:
        writer.allocate({"q": ((10, 7), np.float64)})
    assert sorted(os.listdir(tmp_path)) == ["m.npz"]


def test_objects_are_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="objects"):
        save_npz_stored(tmp_path / "o.npz", {"o": np.array([{}, 1], dtype=object)})
    assert list(tmp_path.iterdir()) == []
