"""Where independent work items run: this process, local worker processes, or a Dask cluster.

Every map of the package (workspace chunks, placements, a study's evaluations) goes through
one seam, :class:`Executor`: ``map_unordered(fn, items)`` yields ``(i, fn(items[i]))`` as
items finish, in any order; the callers put results back by index, so nothing depends on
the number of workers or on which finishes first.

* :class:`SerialExecutor`: this process (``workers=1``, tests, the one timed evaluation);
* :class:`ThreadExecutor`: threads of this process, for work that releases the GIL (the
  workspace map's numba engine): nothing to start, pickle or copy;
* :class:`ProcessExecutor`: a ``spawn`` pool of this machine's cores (the workspace map's
  default: it starts in a fraction of a second);
* :class:`DaskExecutor`: Dask ``distributed``: a ``LocalCluster`` of single-threaded worker
  processes bound to 127.0.0.1 (``address=None``), or an existing cluster at
  ``tcp://HOST:PORT`` (``dask scheduler`` / ``dask worker``, or dask-jobqueue on SLURM/PBS).

``fn`` must be a module-level function and ``items`` picklable: the workers import the
package and build what they need (a robot from its URDF text) themselves. Executors whose
workers share this process's memory (``shares_memory``) get the result arrays themselves.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

import numpy as np

from .._validate import positive_int
from ..errors import InvalidInput
from ..npz_file import MappedArrays, MappedHandle

__all__ = [
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "ThreadExecutor",
    "DaskExecutor",
    "SharedArrays",
    "SharedHandle",
    "MemoryArrays",
    "open_executor",
    "worker_name",
    "CONNECT_TIMEOUT",
]

#: Seconds to wait for an external scheduler before calling it unreachable.
CONNECT_TIMEOUT = 5.0


def worker_name() -> str:
    """``host:pid`` of the process running this call (the evaluations table's ``worker`` column)."""
    return f"{socket.gethostname()}:{os.getpid()}"


class Executor(Protocol):
    """Runs ``fn`` over items and yields ``(index, result)`` as they finish."""

    workers: int
    description: str
    #: True when every worker runs on this machine (they may then write into shared files).
    shares_host: bool
    #: True when every worker runs in this process (they may then write into its arrays).
    shares_memory: bool

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...

    def close(self) -> None: ...


class SerialExecutor:
    """Every item in this process, in order."""

    workers = 1
    description = "this process"
    shares_host = True
    shares_memory = True

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(item)

    def close(self) -> None:
        return None


def _indexed(args: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, i, item = args
    return i, fn(item)


class ThreadExecutor:
    """``workers`` threads of this process (for functions that release the GIL, e.g. numba ``nogil`` kernels)."""

    shares_host = True
    shares_memory = True

    def __init__(self, workers: int | None = None) -> None:
        self.workers = (os.cpu_count() or 1) if workers is None else positive_int(workers, "workers")
        self.description = f"{self.workers} threads"
        self._pool: Any = None

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="robosculpt")
        pending = {self._pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield pending.pop(future), future.result()
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class ProcessExecutor:
    """A ``spawn`` pool of ``workers`` processes on this machine (started on first use)."""

    shares_host = True
    shares_memory = False

    def __init__(self, workers: int | None = None, initializer: Callable[..., None] | None = None, initargs: tuple = ()) -> None:
        self.workers = (os.cpu_count() or 1) if workers is None else positive_int(workers, "workers")
        self.description = f"{self.workers} local processes"
        self._init = (initializer, initargs)
        self._pool: Any = None

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        if self._pool is None:
            import multiprocessing as mp

            initializer, initargs = self._init
            self._pool = mp.get_context("spawn").Pool(self.workers, initializer=initializer, initargs=initargs)
        yield from self._pool.imap_unordered(_indexed, [(fn, i, item) for i, item in enumerate(items)])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None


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


class SharedArrays:
    """Arrays in one scratch file that workers on this host write into (no result pickled back, no concatenation).

    The file lives in a fresh folder under ``/dev/shm`` when it exists (else the temporary folder);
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
        self.folder = tempfile.mkdtemp(prefix="robosculpt-", dir=base)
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


def _loopback_or_here(host: str) -> bool:
    if host in ("127.0.0.1", "localhost", "::1", socket.gethostname()):
        return True
    try:
        return host in {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None)}
    except OSError:
        return False


def check_scheduler_address(address: str, field: str = "--scheduler") -> str:
    """``tcp://HOST:PORT`` (or ``HOST:PORT``) checked for its form, not yet for an answer."""
    if not isinstance(address, str) or not address.strip():
        raise InvalidInput("must be a scheduler address", field=field, value=address, expected="tcp://HOST:PORT")
    text = address.strip()
    if "://" not in text:
        text = "tcp://" + text
    proto, _, rest = text.partition("://")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "tls", "inproc", "ucx", "ws", "wss") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InvalidInput("not a scheduler address", field=field, value=address, expected="tcp://HOST:PORT")
    return text


class DaskExecutor:
    """Dask ``distributed``: a LocalCluster (``address=None``) or the cluster at ``address``.

    Args:
        address: ``tcp://HOST:PORT`` of a running ``dask scheduler``, or None for a LocalCluster.
        workers: LocalCluster worker processes (default: all cores), one thread each, on 127.0.0.1.
        timeout: Seconds to wait for the scheduler (and, for an external one, for one worker).

    Raises:
        InvalidInput: the address is malformed, the scheduler does not answer, or it has no worker.
    """

    def __init__(self, address: str | None = None, workers: int | None = None, timeout: float = CONNECT_TIMEOUT) -> None:
        import logging

        from distributed import Client, LocalCluster

        self._cluster: Any = None
        if address is None:
            n = (os.cpu_count() or 1) if workers is None else positive_int(workers, "--workers")
            self._cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = Client(self._cluster)
            self.description = f"Dask LocalCluster, {n} worker processes on 127.0.0.1"
        else:
            address = check_scheduler_address(address)
            try:
                self._client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                raise InvalidInput(
                    f"no Dask scheduler answers ({type(exc).__name__})",
                    field="--scheduler",
                    value=address,
                    expected="a running `dask scheduler` (with `dask worker`s) at that address",
                ) from exc
            except Exception as exc:  # noqa: BLE001 - the peer's bytes are input: garbage fails in Dask's decoding
                # (a frame length read from text: "Unable to allocate 7.26 EiB" from numpy, msgpack's errors...)
                raise InvalidInput(
                    f"the server does not speak Dask's protocol ({type(exc).__name__}: {str(exc)[:80]})",
                    field="--scheduler",
                    value=address,
                    expected="a running `dask scheduler` at that address",
                ) from None
            try:
                self._client.wait_for_workers(1, timeout=timeout)
            except (OSError, TimeoutError) as exc:
                self._client.close()
                raise InvalidInput(
                    "the Dask scheduler has no worker", field="--scheduler", value=address, expected="at least one dask worker"
                ) from exc
            self.description = f"Dask scheduler {address}"
        infos = self._client.scheduler_info()["workers"]
        self.workers = sum(int(w.get("nthreads", 1)) for w in infos.values()) or 1
        self.shares_host = all(_loopback_or_here(w.get("host", "")) for w in infos.values())
        self.shares_memory = False
        self.description += f" ({self.workers} threads)"

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        futures = self._client.map(fn, list(items), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in as_completed(futures):
                yield index[future.key], future.result()
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def open_executor(scheduler: str | None = None, workers: int | None = None, *, local: str = "dask") -> Executor:
    """The executor of ``--scheduler`` and ``--workers``: Dask at ``scheduler``; else ``local``:
    ``"dask"``, a LocalCluster of ``workers`` processes; ``"process"``, a spawn pool (one worker:
    this process). Close it when done.

    Raises:
        InvalidInput: ``--workers`` with ``--scheduler``, or an unreachable scheduler.
    """
    if scheduler is not None:
        if workers is not None:
            raise InvalidInput("--workers sizes a local cluster", field="--workers", expected="no --workers with --scheduler")
        return DaskExecutor(scheduler)
    if workers is not None:
        positive_int(workers, "--workers")
    if local == "process":
        return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
    if local != "dask":
        raise InvalidInput("unknown local executor", field="local", value=local, expected="'dask' or 'process'")
    return DaskExecutor(None, workers)
