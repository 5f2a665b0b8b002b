"""Design studies on Dask: evaluations per second with 1 and 2 LocalCluster workers, and the issue's study.

1. Throughput: the head-clearance study as a random search of ``--evaluations`` candidates
   (Task 1 at 100 Hz and Task 2 at 200 Hz, RK4), on a LocalCluster of 1 then 2 worker processes;
   the cluster's start is not counted. Prints each run's evaluations per second, the median over
   ``--repeats`` and the 2-worker / 1-worker ratio.
2. The study itself (``studies/head_clearance.toml``, CMA-ES, budget 200) on 2 workers: time, the best
   design, and its min mu1 against the thesis's Test 1 placement (Task 1 as the thesis runs it,
   ``robosculpt placement``). ``--skip-study`` leaves it out.

Usage: python scripts/bench_optimize.py [--evaluations 16] [--repeats 1] [--skip-study]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from robosculpt.analysis.executor import DaskExecutor
from robosculpt.analysis.placement import compare_placements, thesis_placement_pair
from robosculpt.analysis.study.run import StudyFolder, run_study
from robosculpt.analysis.study.study import Study
from robosculpt.model import Robot
from robosculpt.task import load_spec

ROOT = Path(__file__).resolve().parent.parent
STUDY = ROOT / "studies" / "head_clearance.toml"


def _study(method: str, budget: int) -> Study:
    text = STUDY.read_text().replace('method = "cmaes"', f'method = "{method}"').replace("budget = 200", f"budget = {budget}")
    return Study.from_text(text, STUDY.parent, str(STUDY))


def throughput(workers: int, evaluations: int) -> tuple[float, float]:
    """(evaluations per second, median seconds of one evaluation in its worker) of a random study on a
    LocalCluster of ``workers`` (its start excluded): the second tells a busy machine from a poor scaling."""
    executor = DaskExecutor(None, workers)
    try:
        warm = _study("random", workers)  # every worker imports and compiles once
        with tempfile.TemporaryDirectory() as tmp:
            run_study(StudyFolder(Path(tmp) / "warm", warm), executor)
            study = _study("random", evaluations)
            t0 = time.perf_counter()
            result = run_study(StudyFolder(Path(tmp) / "run", study), executor)
            rate = evaluations / (time.perf_counter() - t0)
            return rate, float(np.median([e.seconds for e in result.evaluations]))
    finally:
        executor.close()


def the_study() -> None:
    study = Study.load(STUDY)
    test1 = compare_placements(Robot.default(), load_spec("task1"), thesis_placement_pair(load_spec("task1")))[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        executor = DaskExecutor(None, 2)
        try:
            result = run_study(StudyFolder(Path(tmp) / "hc", study), executor)
        finally:
            executor.close()
        seconds = time.perf_counter() - t0
    best = result.best
    count = len(result.evaluations)
    print(f"study {STUDY.name}: {count} evaluations, {result.feasible} feasible, {seconds:.1f} s with the cluster")
    if best is None:
        print("no feasible design")
        return
    m = best.metrics
    values = ", ".join(f"{p.name} = {v:.5g}" for p, v in zip(study.parameters, best.values, strict=True))
    print(f"best #{best.index}: {values}")
    print(
        f"  min head distance {m['min_head_distance'] * 1e3:.2f} mm, max |e_p| {m['max_err_pos']:.2e} m, "
        f"min mu1 {m['min_mu1']:.4g} = {m['min_mu1'] / test1.min_mu1:.3f} x Test 1's {test1.min_mu1:.4g}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--skip-study", action="store_true")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores shared)")
    rates = {}
    for workers in (1, 2):
        runs = [throughput(workers, args.evaluations) for _ in range(args.repeats)]
        rates[workers] = float(np.median([r for r, _ in runs]))
        each = float(np.median([s for _, s in runs]))
        print(
            f"{workers} worker(s): "
            + ", ".join(f"{r:.3f}" for r, _ in runs)
            + f" evaluations/s (median {rates[workers]:.3f}); one evaluation {each:.2f} s (median)"
        )
    print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}x (goal >= 1.7x)")
    if not args.skip_study:
        the_study()
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
