"""Workspace sampling throughput, and the whole ``robosculpt manipulability`` command.

1. ``sample_workspace``: 1e6 samples of the (6.4) box, all cores, J_aug measures, the thesis filter
   (the thesis needed about 140 s for 1e6 samples, Matlab with MEX).
2. The whole command, unfiltered (264 MB of arrays): ``robosculpt manipulability --samples N -o MAP.npz``
   in a fresh process, its wall time and how much of it is not the sampling (start, loading the
   kernels, writing the file), medians over ``--repeats``; with the default engine (numba kernels
   on threads, sampled into the file) and, in the same run, with ``--engine pinocchio`` (Pinocchio
   and LAPACK in a spawn pool): the ratio between them.

Usage: python scripts/bench_manipulability.py [--samples N] [--repeats 3] [--command-only] [--no-peer]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--command-only", action="store_true")
    parser.add_argument("--no-peer", action="store_true", help="skip the --engine pinocchio runs")
    args = parser.parse_args()
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if not args.command_only:
        sampling(args.samples, args.repeats)
    ours = command(args.samples, args.repeats)
    if not args.no_peer:
        peer = command(args.samples, args.repeats, "pinocchio")
        print(f"default engine / --engine pinocchio: {peer / ours:.2f}x faster")
    print(f"load average: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
