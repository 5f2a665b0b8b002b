"""The studio's two goals (issue 16), medians on this machine.

1. Slider -> redrawn arm: one accepted DH change (d3 moved), i.e. the model rebuild through
   ``dh edit``'s code (DHTable.with_joint, dh_to_urdf, Pinocchio), FK and the viser scene
   update (the arm's nodes replaced and posed), with a real viser server on 127.0.0.1 and,
   when Chromium and chromedriver are installed, a headless browser connected to it.
2. Task 1 at 100 Hz rerun: task sampling, initial configuration, the thesis's IK and the
   collision distances, as the run panel's Run does (in the calling thread).

Usage: python scripts/bench_studio.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import threading
import time

from robosculpt._resources import default_table_path
from robosculpt.model import DHTable
from robosculpt.studio import Studio
from robosculpt.studio.design import DesignState
from robosculpt.studio.run import RunRequest, execute
from robosculpt.studio.server import StudioServer
from robosculpt.task import load_spec


def _browser(url: str):
    """A headless Chromium on the page (None without Chromium or chromedriver)."""
    import shutil
    import tempfile

    from robosculpt.view import find_chromium
    from robosculpt.view.browser import CHROMIUM_FLAGS

    if find_chromium() is None or shutil.which("chromedriver") is None:
        return None
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = find_chromium()
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='robosculpt-bench-')}")
    driver = webdriver.Chrome(options=options, service=Service(shutil.which("chromedriver")))  # no Selenium Manager: offline
    driver.get(url)
    time.sleep(8)
    return driver


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    spec = load_spec("task1")
    state = DesignState(DHTable.load(default_table_path()))
    with StudioServer(0) as server:
        studio = Studio(server.server, state.robot, {"task1": spec}, state)
        driver = _browser(server.url)
        times = []
        for k in range(args.repeats):
            d3 = 0.075 + 0.001 * (k % 20 + 1)
            start = time.perf_counter()
            design = state.set_field("joint3", "d", d3)
            studio._design_changed(design)  # what the d3 slider's callback runs
            server.server.flush()
            times.append(time.perf_counter() - start)
        clients = len(server.server.get_clients())
        studio.close()
        if driver is not None:
            driver.quit()
    print(
        f"slider -> redrawn arm (rebuild + FK + scene update, {clients} browser(s) connected): "
        f"median {1e3 * statistics.median(times):.1f} ms, 90th percentile {1e3 * sorted(times)[int(0.9 * len(times))]:.1f} ms, "
        f"first {1e3 * times[0]:.1f} ms, over {args.repeats}"
    )
    robot = state.robot
    runs = []
    for _ in range(max(3, args.repeats // 6)):
        done = execute(robot, RunRequest(spec, 100.0), threading.Event())
        runs.append(done.seconds)
    print(
        f"Task 1 at 100 Hz rerun (sampling, initial configuration, IK, collisions): "
        f"median {statistics.median(runs):.3f} s over {len(runs)} ({done.run.result.n} samples)"
    )


if __name__ == "__main__":
    main()
