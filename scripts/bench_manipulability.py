"""Workspace sampling throughput: 1e6 samples of the (6.4) box, all cores, J_aug measures.

The thesis needed about 140 s for 1e6 samples (Matlab with MEX). Usage:
python scripts/bench_manipulability.py [--samples N]
"""

from __future__ import annotations

import argparse

import numpy as np

from robosculpt import analysis as M


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=1_000_000)
    args = parser.parse_args()
    times = []
    for _ in range(3):
        r = M.sample_workspace(args.samples, "wide", filter=M.THESIS_FILTER)
        times.append(r.seconds)
    t = float(np.median(times))
    print(
        f"{args.samples} samples, thesis filter (6.5)-(6.6): kept {r.kept}; median {t:.2f} s "
        f"({t / args.samples * 1e6:.2f} us per sample); thesis: about 140 s per 1e6 -> {140 / (t * 1e6 / args.samples):.0f}x"
    )


if __name__ == "__main__":
    main()
