"""Arrays filled in place (.npy files mapped by open_memmap) and the .npz written from them: read back by numpy,
zipfile and Info-ZIP exactly as numpy.savez's, atomically, the stage's folder gone whatever happens."""

import multiprocessing
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from robosculpt.mapped import MappedArrays, MappedHandle, npz_stage

ARRAYS = {
    "floats": np.random.default_rng(0).standard_normal((1000, 7)),
    "text": np.array("kernel"),
    "empty": np.zeros((0, 3)),
    "ints": np.arange(5, dtype=np.int64),
    "words": np.array(["ab", "cde"]),
    "flags": np.array([True, False, True]),
    "strided": np.random.default_rng(1).standard_normal((10, 3, 3))[:, :, 2],
    "scalar": np.array(3.5),
}


def _read(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _fill(handle: MappedHandle, start: int) -> None:
    """What a worker process does: map the arrays by their folder and write its rows."""
    q = handle.open("q")
    q[start:] = 3.0
    q.flush()


def test_rows_written_here_and_in_another_process_reach_the_file(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    with npz_stage(path) as stage:
        mapped = stage.allocate({"q": ((4096, 7), np.float64), "index": ((4096,), np.int64)})
        mapped.arrays["q"][:2048] = 2.0
        mapped.arrays["index"][:] = np.arange(4096)
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: it sees only the pickled handle
        worker = ctx.Process(target=_fill, args=(mapped.handle, 2048))
        worker.start()
        worker.join(60)
        assert worker.exitcode == 0
        stage.finish({**mapped.arrays, **ARRAYS})
    back = _read(path)
    assert np.all(back["q"][:2048] == 2.0) and np.all(back["q"][2048:] == 3.0)
    assert np.array_equal(back["index"], np.arange(4096))
    reference = tmp_path / "savez.npz"
    np.savez(reference, q=back["q"], index=back["index"], **ARRAYS)
    theirs = _read(reference)
    assert list(back) == list(theirs)
    for k, v in theirs.items():
        assert back[k].dtype == v.dtype and back[k].shape == v.shape and np.array_equal(back[k], v), k
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None  # every member's CRC-32
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_STORED}
    assert sorted(os.listdir(tmp_path)) == ["m.npz", "savez.npz"]  # the stage's folder is gone


@pytest.mark.skipif(shutil.which("unzip") is None, reason="Info-ZIP's unzip is not installed")
def test_info_zip_checks_the_archive(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    with npz_stage(path) as stage:
        mapped = stage.allocate({"big": ((5000, 3), np.float64)})
        mapped.arrays["big"][:] = 1.5
        stage.finish({"big": mapped.arrays["big"], **ARRAYS})
    out = subprocess.run(["unzip", "-t", str(path)], capture_output=True, text=True)
    assert out.returncode == 0 and "No errors detected" in out.stdout


def test_an_error_before_finishing_leaves_the_old_file(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    np.savez(path, a=np.arange(3))
    with pytest.raises(KeyboardInterrupt), npz_stage(path) as stage:
        stage.allocate({"q": ((1000, 7), np.float64)})
        assert len(os.listdir(tmp_path)) == 2  # the stage's folder, beside the file
        raise KeyboardInterrupt
    assert sorted(os.listdir(tmp_path)) == ["m.npz"] and list(_read(path)) == ["a"]
    with pytest.raises(RuntimeError, match="not finished"), npz_stage(path) as stage:
        stage.allocate({"q": ((10, 7), np.float64)})
    assert sorted(os.listdir(tmp_path)) == ["m.npz"]


def test_the_files_get_their_bytes_on_disk(tmp_path: Path) -> None:
    """Reserved, not sparse: a mapped page with no disk behind it would kill the process when the disk fills."""
    mapped = MappedArrays(str(tmp_path), {"q": ((100_000, 7), np.float64)})
    st = os.stat(tmp_path / "q.npy")
    assert st.st_blocks * 512 >= 100_000 * 7 * 8  # allocated blocks, not only the apparent size
    (tmp_path / "scratch").mkdir()
    sparse = MappedArrays(str(tmp_path / "scratch"), {"s": ((100_000, 7), np.float64)}, reserve=False)
    assert os.stat(tmp_path / "scratch" / "s.npy").st_blocks * 512 < 100_000 * 7 * 8
    del mapped, sparse
