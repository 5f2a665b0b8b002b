"""Workspace sampling throughput, and the whole ``robosculpt manipulability`` command.

1. ``sample_workspace``: 1e6 samples of the (6.4) box, all cores, J_aug measures, the thesis filter
   (the thesis needed about 140 s for 1e6 samples, Matlab with MEX).
2. The whole command, unfiltered (264 MB of arrays): ``robosculpt manipulability --samples N -o MAP.npz``
   in a fresh process, its wall time and how much of it is not the sampling (start, loading the
   kernels, writing the file), medians over ``--repeats``; with the default engine (numba kernels
   on threads, sampled into the file) and, in the same run, with ``--engine pinocchio`` (Pinocchio
   and LAPACK in a spawn pool): the ratio between them.
3. ``--writes``: the file's write alone, medians over ``--repeats``: an unfiltered map of N samples laid out
   beside its file, filled (as the workers would) and saved; and an in-memory run (Task 1 at 100 Hz, 6001
   samples, the arrays of the ``run`` kind) saved by numpy.savez. Run it at another commit too
   (``PYTHONPATH=OTHER``): it uses that commit's map writer (``robosculpt.npz_file``, or ``robosculpt.mapped``
   of the alternative issue 22 measured), for a comparison on one machine.

Usage: python scripts/bench_manipulability.py [--samples N] [--repeats 3] [--command-only] [--no-peer] [--writes]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from robosculpt import analysis as M


def sampling(samples: int, repeats: int) -> None:
    times = []
    for _ in range(repeats):
        r = M.sample_workspace(samples, "wide", filter=M.THESIS_FILTER)
        times.append(r.seconds)
    t = float(np.median(times))
    print(
        f"{samples} samples, thesis filter (6.5)-(6.6): kept {r.kept}; median {t:.2f} s "
        f"({t / samples * 1e6:.2f} us per sample); thesis: about 140 s per 1e6 -> {140 / (t * 1e6 / samples):.0f}x"
    )


def command(samples: int, repeats: int, engine: str | None = None) -> float:
    """Median wall time of the whole command (a fresh output file each run, as a user's would be)."""
    walls, rest = [], []
    extra = ["--engine", engine] if engine else []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            out = Path(tmp) / f"m{k}.npz"
            t0 = time.perf_counter()
            proc = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "robosculpt",
                    "manipulability",
                    "--samples",
                    str(samples),
                    *extra,
                    "-o",
                    str(out),
                    "--quiet",
                ],
                capture_output=True,
                text=True,
                check=True,
            )
            wall = time.perf_counter() - t0
            sampled = float(re.search(r"time\s+([\d.]+) s", proc.stdout).group(1))  # type: ignore[union-attr]
            walls.append(wall)
            rest.append(wall - sampled)
        size = out.stat().st_size / 1e6
    print(
        f"whole command{' --engine ' + engine if engine else ''}, {samples} samples unfiltered ({size:.0f} MB): "
        f"median {np.median(walls):.2f} s (runs {', '.join(f'{w:.2f}' for w in walls)}); "
        f"not sampling: median {np.median(rest):.2f} s"
    )
    return float(np.median(walls))


def _map_specs(samples: int) -> dict[str, tuple[tuple[int, ...], type]]:
    rows = {"q": (7,), "position": (3,), "rotation": (3, 3), "sigma": (7,)}
    specs = {k: ((samples, *rows.get(k, ())), np.float64) for k in ("q", "position", "rotation", "mu1", "mu2", "mu3", "sigma")}
    return specs | {"index": ((samples,), np.int64)}


def _run_arrays(n: int = 6001) -> dict[str, np.ndarray]:
    """A run's arrays as ``robosculpt ik task1`` writes them (the names and shapes of the run kind)."""
    rng = np.random.default_rng(0)
    shapes = {"t": (n,), "q": (n, 7), "qdot": (n, 7), "qddot": (n, 7), "err_pos": (n, 3), "err_ori": (n, 3)}
    shapes |= {"err_prismatic": (n,), "sigma": (n, 7), "manipulability": (n,), "condition": (n,), "task_t": (n,)}
    shapes |= {"p": (n, 3), "R": (n, 3, 3), "v": (n, 3), "w": (n, 3), "w_exact": (n, 3), "q7": (n,), "q7dot": (n,)}
    shapes |= {"q7dot_exact": (n,), "edge_clearance": (n,), "crossing_depth": (n,), "theta": (n,), "phi": (n,), "alpha": (n,)}
    shapes |= {"cone_origin": (3,), "cone_rotation": (3, 3), "cone_dims": (5,), "q0": (7,), "gains": (7,), "step_time": ()}
    out = {k: rng.standard_normal(s) for k, s in shapes.items()}
    return out | {"dls_active": np.zeros(n, dtype=bool), "integrator": np.array("thesis"), "result_kind": np.array("run")}


def writes(samples: int, repeats: int) -> None:
    """Median times of the map's write (laid out, filled, saved) and of an in-memory run's."""
    from robosculpt.io import save_npz as save_run  # every array in memory: numpy.savez

    try:  # the map sampled in place: the hand-written writer of this commit and the ones before
        from robosculpt.npz_file import npz_writer as stage

        name = "npz_file (in place, ZIP64, CRCs on every core); the run: np.savez"
    except ImportError:  # the alternative measured for issue 22 (commit 3f257c3 of branch h-results)
        from robosculpt.mapped import npz_stage as stage  # type: ignore[import-not-found,no-redef]

        name = "mapped .npy files (open_memmap) + np.savez; the run: np.savez"
    maps, runs = [], []
    run = _run_arrays()
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            path = Path(tmp) / f"m{k}.npz"
            t0 = time.perf_counter()
            with stage(path) as out:
                mapped = out.allocate(_map_specs(samples))
                for a in mapped.arrays.values():
                    a[...] = 1  # the workers' rows
                arrays = dict(mapped.arrays) | {"z_axis": mapped.arrays["rotation"][:, :, 2]}
                out.finish(arrays)
            maps.append(time.perf_counter() - t0)
            path.unlink()
            t0 = time.perf_counter()
            save_run(Path(tmp) / "run.npz", run)
            runs.append(time.perf_counter() - t0)
    memory = {k: np.ones(shape, dtype) for k, (shape, dtype) in _map_specs(samples).items()}  # a filtered map's
    memory["z_axis"] = memory["rotation"][:, :, 2]
    savez, zip64 = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats if name.startswith("npz_file") else 0):
            t0 = time.perf_counter()
            save_run(Path(tmp) / "a.npz", memory)
            savez.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            with stage(Path(tmp) / "b.npz") as out:  # every member from its own memory: npz_file's other way
                out.finish(memory)
            zip64.append(time.perf_counter() - t0)
    if savez:
        print(
            f"in-memory map of {samples} samples saved: np.savez median {np.median(savez):.3f} s;"
            f" npz_file {np.median(zip64):.3f} s"
        )
    print(f"writer: {name}")
    runs_of = ", ".join(f"{t:.3f}" for t in maps)
    print(f"map of {samples} samples laid out, filled and saved: median {np.median(maps):.3f} s ({runs_of})")
    size = sum(a.nbytes for a in run.values()) / 1e6
    print(f"in-memory run (6001 samples, {size:.1f} MB) saved: median {np.median(runs) * 1e3:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--command-only", action="store_true")
    parser.add_argument("--no-peer", action="store_true", help="skip the --engine pinocchio runs")
    parser.add_argument("--writes", action="store_true", help="time only the map's and a run's write")
    args = parser.parse_args()
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if args.writes:
        writes(args.samples, args.repeats)
        return
    if not args.command_only:
        sampling(args.samples, args.repeats)
    ours = command(args.samples, args.repeats)
    if not args.no_peer:
        peer = command(args.samples, args.repeats, "pinocchio")
        print(f"default engine / --engine pinocchio: {peer / ours:.2f}x faster")
    print(f"load average: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
