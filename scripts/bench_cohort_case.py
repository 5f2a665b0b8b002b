"""One generated cohort case's cost in a design study: the first evaluation of a candidate, then the next ones.

A study of the case (``[[task]] file = CASE``, ``rate``), the thesis's DH robot with ``joint3.d`` and
``cavity.clearance_margin`` free, is evaluated in this process for ``--candidates`` random candidates
(:func:`robosculpt.analysis.study.evaluate`, as a worker runs them): the first plans the cavity, the
others find its plan in the process's cache (robosculpt.task.mesh.plan_cache). Prints each evaluation's
wall time, its status, the cache's counts, and where the time of a warm evaluation goes (cProfile).

Usage: python scripts/bench_cohort_case.py cohort/case_000.toml [--rate 20] [--candidates 3] [--no-profile] [--no-cache]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from pathlib import Path

from robosculpt.analysis.study.evaluate import evaluate
from robosculpt.analysis.study.search import make_search
from robosculpt.analysis.study.study import Study
from robosculpt.task.mesh import plan_cache

ROOT = Path(__file__).resolve().parent.parent
STUDY = """\
name = "bench_cohort_case"
[robot]
dh = "{dh}"
[[parameter]]
name = "joint3.d"
lower = 0.07
upper = 0.09
[[parameter]]
name = "cavity.clearance_margin"
lower = 0.010
upper = 0.020
[[task]]
file = "{case}"
rate = {rate}
[objective]
maximize = "min_mu1"
[search]
method = "random"
budget = {n}
seed = 0
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", type=Path)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--no-cache", action="store_true", help="keep no plan (every candidate plans the cavity, as before)")
    a = ap.parse_args()
    if a.no_cache:
        plan_cache.MAX_PLANS = 0
    text = STUDY.format(dh=ROOT / "urdf" / "robosculpt_dh.toml", case=a.case.resolve(), rate=a.rate, n=a.candidates)
    t0 = time.perf_counter()
    study = Study.from_text(text, ".", "<bench>")
    print(f"study built (the task file read, its IK checked): {time.perf_counter() - t0:.2f} s")
    candidates = make_search(study).ask()
    for i, c in enumerate(candidates):
        prof = cProfile.Profile() if (i == len(candidates) - 1 and not a.no_profile and i > 0) else None
        t0 = time.perf_counter()
        if prof:
            prof.enable()
        ev = evaluate((study, c.index, c.values))
        if prof:
            prof.disable()
        dt = time.perf_counter() - t0
        print(f"candidate {i}: {dt:.2f} s, {ev.status} {ev.reason[:120]} (cache {plan_cache.stats()})")
        if prof:
            out = io.StringIO()
            pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(r"robosculpt/(task|ik|analysis)", 18)
            print(out.getvalue())


if __name__ == "__main__":
    main()
