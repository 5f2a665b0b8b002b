"""One-command report: task -> IK -> collisions -> plots -> scene -> ``index.html`` (issue 6, item 4).

:func:`write_report` writes into a folder::

    index.html            summary table, the figures, the scene (linked and embedded)
    summary.json          the same figures, machine-readable
    run.npz               the IK result (robosculpt ik's arrays, plus the collision distances)
    scene.html            the self-contained meshcat page with the baked animation
    figures/*.png, *.pdf  the thesis's figures (robosculpt.plots)
    scene.png             a headless-Chromium screenshot of the scene (only with ``screenshot=True``)

Every file is written atomically; ``index.html`` is written last, so a folder
with an ``index.html`` is complete.
"""

from __future__ import annotations

import html
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dh import atomic_write_text
from .errors import InvalidInput
from .model import Robot

__all__ = ["format_vector", "ik_summary_rows", "collision_rows", "write_report", "Report"]


def format_vector(a, fmt="{: .4g}") -> str:
    """``[ 1, 0.5, ...]`` with 4 significant digits: the summary tables' vectors."""
    return "[" + ", ".join(fmt.format(x) for x in np.ravel(a)) + "]"


def ik_summary_rows(result) -> list[tuple[str, str]]:
    """(label, value) rows of an IK result's summary table (CLI and report)."""
    s = result.summary()
    rows = [
        ("task / integrator", f"{s['task']} / {s['integrator']} at {s['rate_hz']:g} Hz, {s['samples']} samples"),
        (
            "gains Kp, Ko, Kq",
            f"{format_vector(result.gains.position)}, {format_vector(result.gains.orientation)}, {result.gains.prismatic:g}",
        ),
        ("max position error", f"{s['max_err_pos_m']:.3e} m at t = {s['t_max_err_pos_s']:.4g} s"),
        ("max orientation error", f"{s['max_err_ori_rad']:.3e} rad at t = {s['t_max_err_ori_s']:.4g} s"),
        ("max prismatic error", f"{s['max_err_prismatic_m']:.3e} m"),
        ("joint min", format_vector(s["q_min"])),
        ("joint max", format_vector(s["q_max"])),
        ("max |qdot|", format_vector(s["max_abs_qdot"])),
        ("max |qddot|", format_vector(s["max_abs_qddot"])),
        ("min sigma(J_aug), min mu1", f"{s['min_sigma']:.4g}, {s['min_mu1']:.4g}"),
        ("time per step", f"{s['step_time_us']:.2f} us (loop {s['total_time_s']:.3f} s)"),
    ]
    if s["dls_samples"]:
        rows.append(("DLS fallback used", f"{s['dls_samples']} samples"))
    if s["failure"]:
        f = result.failure
        rows.append(("RUN STOPPED", f"{f.message} at t = {f.time:.6g} s (sample {f.index})"))
    return rows


def collision_rows(report) -> list[tuple[str, str]]:
    """(label, value) rows of a :class:`~robosculpt.collisions.CollisionReport`."""
    from .collisions import GROUPS

    rows = [("collision checks", f"every {report.stride} samples, margin {report.margin * 1e3:g} mm")]
    for g in GROUPS:
        d = report.min_distance[g]
        if not np.isfinite(d).any():
            continue
        k = int(np.argmin(d))
        a, b = report.closest_pair[g]
        first = report.first_violation[g]
        state = "ok" if first is None else f"VIOLATED, first at t = {first:.6g} s"
        rows.append((f"min distance {g}", f"{d[k] * 1e3:.2f} mm at t = {report.t[k]:.4g} s ({a} - {b}); {state}"))
    return rows


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` produced."""

    folder: Path
    index: Path
    files: tuple[Path, ...]
    rows: tuple[tuple[str, str], ...]
    result: object
    collisions: object | None
    seconds: float


_STYLE = """
body { font: 14px/1.5 system-ui, sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; }
td { border-bottom: 1px solid #ddd; padding: 3px 10px; vertical-align: top; }
td:first-child { color: #555; white-space: nowrap; }
.bad { color: #b00; font-weight: 600; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; border: 1px solid #eee; }
iframe { width: 100%; height: 620px; border: 1px solid #ccc; }
"""


def _index_html(title: str, rows, figures: list[Path], folder: Path, extra_files: list[Path], screenshot: Path | None) -> str:
    def cell(value: str) -> str:
        cls = ' class="bad"' if ("VIOLATED" in value or "stopped" in value.lower()) else ""
        return f"<td{cls}>{html.escape(value)}</td>"

    table = "\n".join(f"<tr><td>{html.escape(k)}</td>{cell(v)}</tr>" for k, v in rows)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        "<h2>Summary</h2>",
        f"<table>{table}</table>",
        '<h2>Scene</h2><p><a href="scene.html">Open the scene</a> (meshcat, offline; drag to orbit, '
        "the Animations panel under Open Controls replays the run).</p>",
    ]
    if screenshot is not None:
        parts.append(f'<figure><img src="{screenshot.name}" alt="scene screenshot"></figure>')
    parts.append('<iframe src="scene.html" title="scene"></iframe>')
    parts.append("<h2>Figures</h2>")
    for png in figures:
        rel = png.relative_to(folder).as_posix()
        pdf = png.with_suffix(".pdf").relative_to(folder).as_posix()
        parts.append(
            f'<figure><img src="{rel}" alt="{html.escape(png.stem)}"><figcaption>{html.escape(png.stem)} '
            f'(<a href="{pdf}">PDF</a>)</figcaption></figure>'
        )
    parts.append("<h2>Files</h2><ul>")
    for f in extra_files:
        rel = f.relative_to(folder).as_posix()
        parts.append(f'<li><a href="{rel}">{html.escape(rel)}</a></li>')
    parts.append("</ul></body></html>")
    return "\n".join(parts)


def write_report(
    robot: Robot,
    spec,
    folder: str | os.PathLike,
    *,
    collisions: bool = True,
    scene_options=None,
    screenshot: bool = False,
    run=None,
    progress=None,
    stage=None,
) -> Report:
    """Run ``spec`` (a :class:`~robosculpt.tasks.TaskSpec`) and write the report folder.

    Args:
        robot: the robot (its URDF file gives the scene's geometry).
        spec: the task.
        folder: output folder (created; existing report files are replaced).
        collisions: compute the arm-head and self distances (default on).
        scene_options: :class:`~robosculpt.viz.SceneOptions` of the scene.
        screenshot: also save ``scene.png`` with headless Chromium.
        run: an :class:`~robosculpt.ik.SpecRun` already computed (else it is run here).
        progress: IK progress callback ``(done, total)``.
        stage: callback ``(name)`` called as each stage starts.

    Returns:
        The :class:`Report`; a run that stopped early is still reported (``result.failure``).
    """
    from . import plots
    from .ik import run_spec
    from .io import save_npz
    from .viz import RunView, SceneOptions, export_html

    start = time.perf_counter()
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidInput("the report folder is a file", field="output", value=str(folder))
    folder.mkdir(parents=True, exist_ok=True)
    figures_dir = folder / "figures"
    figures_dir.mkdir(exist_ok=True)
    say = stage or (lambda name: None)

    say("IK")
    if run is None:
        run = run_spec(robot, spec, progress=progress)
    result = run.result
    arrays = result.arrays()
    arrays["q0"] = run.initial.q
    rows = list(ik_summary_rows(result))
    rows.insert(1, ("initial configuration", f"{format_vector(run.initial.q)} (|e| = {run.initial.residual:.1e})"))
    rows.insert(2, ("robot", str(robot.source)))
    report = None
    if collisions:
        say("collisions")
        from .collisions import collision_report

        report = collision_report(robot, result)
        arrays.update(report.arrays())
        rows += collision_rows(report)
    save_npz(folder / "run.npz", arrays)

    say("figures")
    figures = [p for p in plots.plot_run(arrays, figures_dir) if p.suffix == ".png"]

    say("scene")
    options = scene_options or SceneOptions(collisions=collisions)
    scene = export_html(robot, RunView.from_result(result), folder / "scene.html", options)
    rows.append(
        (
            "scene",
            f"{scene.frames} frames at {options.fps:g} fps, {scene.path_vertices} path vertices, {scene.bytes / 1e6:.1f} MB",
        )
    )
    shot = None
    if screenshot:
        say("screenshot")
        from .browser import screenshot as take

        shot = take(folder / "scene.html", folder / "scene.png").path

    say("index")
    summary = {k: _jsonable(v) for k, v in result.summary().items()}
    summary["initial_configuration"] = run.initial.q.tolist()
    if report is not None:
        summary["collisions"] = {
            "margin_m": report.margin,
            "stride": report.stride,
            "min_distance_m": {g: float(np.min(d)) if np.isfinite(d).any() else None for g, d in report.min_distance.items()},
            "closest_pair": {g: list(p) for g, p in report.closest_pair.items()},
            "first_violation_s": report.first_violation,
        }
    atomic_write_text(folder / "summary.json", json.dumps(summary, indent=2))
    files = [folder / "run.npz", folder / "summary.json", folder / "scene.html"]
    title = f"robosculpt report: {spec.name}"
    atomic_write_text(folder / "index.html", _index_html(title, rows, figures, folder, files, shot))
    written = tuple(files + figures + [p.with_suffix(".pdf") for p in figures] + ([shot] if shot else []))
    return Report(folder, folder / "index.html", written, tuple(rows), result, report, time.perf_counter() - start)
