"""Cost of the scene: build, animation baking, page export, and a headless-Chromium screenshot (Task 1).

    python scripts/bench_viz.py

Prints medians. The page holds 1201 animation frames (60 s at 20 fps) of 16
moving nodes plus the red-link tracks, and 3694 vertices per path line.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import median_time  # noqa: E402

from robosculpt.ik import run_spec  # noqa: E402
from robosculpt.model import Robot  # noqa: E402
from robosculpt.task import load_spec  # noqa: E402
from robosculpt.view import MeshcatServer, RunView, Scene, export_html, find_chromium, screenshot  # noqa: E402  # noqa: E402


def main() -> None:
    robot = Robot.default()
    view = RunView.from_result(run_spec(robot, load_spec("task1")).result)
    with MeshcatServer() as server:
        vis = server.visualizer()
        build = median_time(lambda: Scene(vis, robot, view), 1, repeat=3)
        scene = Scene(vis, robot, view)
        anim = median_time(scene.animation, 1, repeat=3)
        bake = median_time(scene.bake, 1, repeat=3)
        frame = median_time(lambda: scene.display(len(scene.frames) // 2), 20, repeat=5)
    print(f"start meshcat server          {median_time(lambda: MeshcatServer().start().stop(), 1, repeat=3):8.3f} s")
    print(f"scene build (incl. collisions) {build:8.3f} s  ({len(scene.frames)} frames)")
    print(f"animation tracks               {anim:8.3f} s")
    print(f"bake (tracks + send)           {bake:8.3f} s")
    print(f"one live frame (display)       {frame * 1e3:8.2f} ms  (play at 20 fps needs < 50 ms)")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "task1.html"
        times = []
        for _ in range(3):
            out = export_html(robot, view, page)
            times.append(out.seconds)
        print(f"export_html, whole page        {np.median(times):8.3f} s  ({out.bytes / 1e6:.1f} MB)")
        if find_chromium():
            shots = []
            for _ in range(3):
                t0 = time.perf_counter()
                screenshot(page, Path(tmp) / "shot.png", wait_ms=1500)
                shots.append(time.perf_counter() - t0)
            print(f"Chromium screenshot (1.5 s)    {np.median(shots):8.3f} s")
        else:
            print("Chromium screenshot: skipped (no chromium)")


if __name__ == "__main__":
    main()
