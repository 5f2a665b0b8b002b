"""Time the cut simulation (issue 23, item 3) on the shipped mastoid run, on one core.

    PYTHONPATH=. .venv/bin/python scripts/bench_simulate.py [RUN.npz] [--repeat 5]

Without RUN.npz it runs ``robosculpt ik mastoid`` into a temporary file first. Prints the compile time (the first
call less the median), the median of ``--repeat`` runs at 0.05 mm (wall and CPU seconds, and each phase), and how the
time grows with the samples (every 4th, every 2nd, all: the same cut) and with 1/voxel^3 (0.2, 0.1, 0.05, 0.035 mm).
CPU seconds are the process's, which the other work on a shared machine does not inflate as much as the wall clock.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one core, before numba is imported
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def timed(fn, repeat: int) -> tuple[float, float, dict[str, float], object]:
    """Median wall and CPU seconds of ``repeat`` calls, the phases of the median call, and its result."""
    runs = []
    for _ in range(repeat):
        phases: dict[str, float] = {}
        w, c = time.perf_counter(), time.process_time()
        out = fn(phases)
        runs.append((time.perf_counter() - w, time.process_time() - c, phases, out))
    runs.sort(key=lambda r: r[0])
    wall, cpu, phases, out = runs[len(runs) // 2]
    return wall, cpu, phases, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", help="a mesh task's run (robosculpt ik mastoid -o R.npz)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    from robosculpt.analysis.cut.scene import CutScene
    from robosculpt.analysis.cut.simulate import achieved_poses, simulate_cut
    from robosculpt.model.provenance import RobotRecord

    path = args.run
    if path is None:
        path = str(Path(tempfile.mkdtemp()) / "R.npz")
        subprocess.run([sys.executable, "-m", "robosculpt", "ik", "mastoid", "-o", path], check=True, capture_output=True)
    data = dict(np.load(path))
    record = RobotRecord.from_arrays(data)
    assert record is not None, "the run has no robot record"
    robot = record.robot()
    scene = CutScene.from_arrays(data)
    w0 = time.perf_counter()
    t, centres, axes = achieved_poses(robot, data)
    fk = time.perf_counter() - w0
    n = len(t)
    print(f"{path}: {n} samples over {t[-1] - t[0]:.1f} s, NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")

    def run(step: int = 1, voxel: float = 5e-5):
        return lambda phases: simulate_cut(scene, t[::step], centres[::step], axes[::step], voxel=voxel, timings=phases)

    w = time.perf_counter()
    run()({})
    first = time.perf_counter() - w
    wall, cpu, phases, res = timed(run(), args.repeat)
    print(f"FK of q(t) (first call, compiled on its first use): {fk:.3f} s")
    print(f"compile (first call less the median): {first - wall:.2f} s")
    print(f"mastoid at 0.05 mm: median of {args.repeat}: {wall:.3f} s wall, {cpu:.3f} s CPU")
    print("  phases: " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items()))
    print(
        f"  uncut {res.uncut_fraction:.4f} (of the reachable {res.uncut_reachable_fraction:.4f}), max overcut "
        f"{res.max_overcut * 1e3:.4f} mm, critical {res.min_critical_distance * 1e3} mm, "
        f"shaft depth {res.max_shaft_depth * 1e3:.3f} mm"
    )
    reps = max(3, args.repeat // 2)
    print("samples (the same path, every k-th sample):")
    for step, label in ((4, "1/4"), (2, "1/2"), (1, "all")):
        wall, cpu, phases, _ = timed(run(step=step), reps)
        print(
            f"  {label:>3} ({len(t[::step]):6d}): {wall:.3f} s wall, {cpu:.3f} s CPU  ["
            + ", ".join(f"{k} {v:.3f}" for k, v in phases.items())
            + "]"
        )
    print("voxel (1/voxel^3 relative to 0.2 mm):")
    for voxel in (2e-4, 1e-4, 5e-5, 3.5e-5):
        wall, cpu, phases, _ = timed(run(voxel=voxel), reps)
        print(
            f"  {voxel * 1e3:.3f} mm (x{(2e-4 / voxel) ** 3:5.1f}): {wall:.3f} s wall, {cpu:.3f} s CPU  ["
            + ", ".join(f"{k} {v:.3f}" for k, v in phases.items())
            + "]"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
