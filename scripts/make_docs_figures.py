"""Regenerate the README's figures under docs/ (needs Chromium for the scene screenshots).

    python scripts/make_docs_figures.py

Runs ``robosculpt report task1`` into a temporary folder, then copies the scene
screenshot and two figures, and takes a second screenshot at Task 1's closest
arm-head approach (t = 32.95 s), where link 5's housing turns red.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from robosculpt.ik import run_spec
from robosculpt.model import Robot
from robosculpt.report import write_report
from robosculpt.task import load_spec
from robosculpt.view import RunView, export_html, screenshot

DOCS = Path(__file__).resolve().parent.parent / "docs"


def main() -> None:
    DOCS.mkdir(exist_ok=True)
    robot = Robot.default()
    spec = load_spec("task1")
    run = run_spec(robot, spec)
    with tempfile.TemporaryDirectory() as tmp:
        report = write_report(robot, spec, Path(tmp) / "report", run=run, screenshot=True)
        shutil.copyfile(report.folder / "scene.png", DOCS / "task1_scene.png")
        for stem in ("errors", "collision_distances"):
            shutil.copyfile(report.folder / "figures" / f"{stem}.png", DOCS / f"task1_{stem}.png")
        page = Path(tmp) / "collision.html"
        export_html(robot, RunView.from_result(run.result).between(32.5, 34.0), page)
        screenshot(page, DOCS / "task1_collision.png", wait_ms=800)
    for p in sorted(DOCS.glob("*.png")):
        print(f"wrote {p} ({p.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
