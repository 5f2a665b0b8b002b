"""One-command report: task -> IK -> collisions -> plots -> scene -> ``index.html`` (issue 6, item 4).

:func:`write_report` writes into a folder::

    index.html            summary table, the figures, the scene (linked and embedded)
    summary.json          the same figures, machine-readable
    run.npz               the IK result (robosculpt ik's arrays, plus the collision distances)
    cut.npz               a mesh task: the simulated cut of the achieved run (robosculpt simulate's file)
    scene.html            the self-contained meshcat page with the baked animation
    figures/*.png, *.pdf  the thesis's figures (robosculpt.view.plots.CAPTIONS): 4.19-4.20, 4.21-4.22,
                          5.1-5.2, 5.3-5.6, the singular values and the collision distances; a mesh
                          task's cut: the engagement, the residual wall, the uncut share of each layer
    scene.png             a headless-Chromium screenshot of the scene (only with ``screenshot=True``)

The folder is written whole or not at all: into a temporary folder beside it, renamed at
the end; ``index.html`` is moved last, so a folder with an ``index.html`` is complete.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from .._validate import instance_of, path_like
from ..analysis.collisions import CollisionReport, collision_report
from ..analysis.registration import has_registration, registration_summary, run_registration_check
from ..analysis.tracking import judge_run
from ..analysis.verdict import OVERCUT_TOLERANCE, Verdict
from ..errors import InvalidInput
from ..ik import ConstrainedSettings, check_formulation, sphere_clearance
from ..ik.integrators import SpecRun, run_spec
from ..ik.result import IKResult
from ..io import atomic_write_text, staged_folder
from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec
from ..view import plots
from ..view.run_view import RunView, SceneOptions
from ..view.static_page import export_html
from ..view.text import collision_rows, cut_rows, format_vector, ik_summary_rows, mesh_task_rows, verdict_rows
from .page import index_html
from .summary import cut_summary, drop_freed_errors, jsonable, mesh_summary, reached_time, stop_reason, task_arrays

__all__ = ["write_report", "Report"]

Stage = Callable[[str], None]
#: How the time split names the stages (a mesh task's planning has its own; the IK stage holds the sampling and the run).
STAGE_NAMES = {"cut": "cut simulation", "registration": "registration check", "index": "summary"}


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` produced."""

    folder: Path
    index: Path
    files: tuple[Path, ...]
    rows: tuple[tuple[str, str], ...]
    result: IKResult
    collisions: CollisionReport | None
    seconds: float
    verdict: Verdict | None = None
    cut: dict[str, np.ndarray] | None = None
    stages: tuple[tuple[str, float], ...] = ()

    def time_split(self) -> str:
        """Where the report's time went, one stage after another: ``"IK 70.1 s, collisions 31.0 s, ..."``."""
        return ", ".join(f"{name} {seconds:.1f} s" for name, seconds in self.stages)


def write_report(robot: Robot, spec: AnyTaskSpec, folder: str | os.PathLike[str], **options: Any) -> Report:
    """Run ``spec`` and write the report folder, whole or not at all: every file is written into a temporary
    folder beside ``folder``, which becomes ``folder`` at the end (:func:`robosculpt.io.staged_folder`); an
    error or an interrupt leaves ``folder`` as it was.

    Args:
        robot, spec: the robot and the task, as :func:`_write_report`.
        folder: output folder (created; existing report files are replaced, other files kept).
        **options: the keywords of :func:`_write_report` (collisions, cut, voxel, scene_options, screenshot,
            run, progress, stage, formulation, constrained).

    Returns:
        The :class:`Report`, its paths in ``folder``.
    """
    instance_of(robot, Robot, "robot", "a Robot")
    final = Path(path_like(folder, "folder"))
    if final.exists() and not final.is_dir():
        raise InvalidInput("the report folder is a file", field="output", value=str(final))
    with staged_folder(final) as staging:
        report = _write_report(robot, spec, staging, **options)
    base = os.path.abspath(staging)  # the report's paths may be absolute (the screenshot's) or relative to the cwd

    def moved(path: Path) -> Path:
        return final / os.path.relpath(os.path.abspath(path), base)

    return replace(report, folder=final, index=moved(report.index), files=tuple(moved(p) for p in report.files))


def _write_report(
    robot: Robot,
    spec: AnyTaskSpec,
    folder: str | os.PathLike[str],
    *,
    collisions: bool = True,
    cut: bool = True,
    voxel: float = 5e-5,
    scene_options: SceneOptions | None = None,
    screenshot: bool = False,
    run: SpecRun | None = None,
    progress: Callable[[int, int], None] | None = None,
    stage: Stage | None = None,
    formulation: str | None = None,
    constrained: ConstrainedSettings | None = None,
) -> Report:
    """Run ``spec`` and write the report folder.

    Args:
        robot: the robot (its URDF file gives the scene's geometry).
        spec: the task (a :class:`~robosculpt.task.TaskSpec`).
        folder: output folder (created; existing report files are replaced).
        collisions: compute the arm-head and self distances (default on).
        cut: a mesh task: simulate the cut of the achieved run (``cut.npz``; off: its checks are not run).
        voxel: the simulation's column pitch (m).
        scene_options: :class:`~robosculpt.view.SceneOptions` of the scene.
        screenshot: also save ``scene.png`` with headless Chromium.
        run: an :class:`~robosculpt.ik.SpecRun` already computed (else it is run here).
        progress: IK progress callback ``(done, total)``.
        stage: callback ``(name)`` called as each stage starts.
        formulation, constrained: the IK formulation and its settings (:func:`robosculpt.ik.run_spec`).

    Returns:
        The :class:`Report`; a run that stopped early is still reported (``result.failure``).
    """
    start = time.perf_counter()
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InvalidInput("the report folder is a file", field="output", value=str(folder))
    folder.mkdir(parents=True, exist_ok=True)
    figures_dir = folder / "figures"
    figures_dir.mkdir(exist_ok=True)
    clock = _StageClock(stage)
    say: Stage = clock.start

    if run is None and hasattr(type(spec), "layer_plan"):  # a mesh task (its class has the lazy plan)
        say("planning")  # a mesh task's layers and axes, made once here; the run samples the plan it keeps
        _ = spec.layer_plan  # type: ignore[attr-defined]
    say("IK")
    formulation = check_formulation(formulation or spec.ik.get("formulation", "augmented"))
    if formulation == "constrained" and constrained is None:
        constrained = ConstrainedSettings.from_table(spec.ik)  # as run_spec reads them
    if run is None:
        run = run_spec(robot, spec, progress=progress, formulation=formulation, constrained=constrained)
    result = run.result
    arrays = result.arrays()
    arrays[schema.Q0] = run.initial.q
    settings = constrained if formulation == "constrained" else None
    cone = result.task.cone
    sphere = None
    if settings is not None and settings.clearance == "inequality":
        sphere = sphere_clearance(robot, result.q, cone.origin, cone.sphere_radius)
    rows = list(ik_summary_rows(result, settings, sphere))
    rows.insert(1, ("initial configuration", f"{format_vector(run.initial.q)} (|e| = {run.initial.residual:.1e})"))
    rows.insert(2, ("robot", f"{robot.source} (sha256 {robot.sha256[:12]}, tool frame {robot.tool_frame})"))
    rows += mesh_task_rows(result.task)
    report = None
    if collisions:
        say("collisions")
        report = collision_report(robot, result)
        arrays.update(report.arrays())
        rows += collision_rows(report)
    simulated = None
    if cut and schema.LAYER in result.task.extras:
        say("cut")
        from ..analysis.cut.simulate import simulate_run
        from ..analysis.cut_file import cut_file_arrays

        simulated = cut_file_arrays(simulate_run(arrays, robot, voxel=voxel), arrays, "run.npz", robot)
        rows += cut_rows(simulated, OVERCUT_TOLERANCE)
    registration = None
    if has_registration(result.task.extras):
        say("registration")
        registration = run_registration_check(robot, arrays)
        rows += [("registration", line) for line in registration.lines()] if registration is not None else []
    verdict = judge_run(
        arrays,
        report,
        task_arrays(result),
        reached=reached_time(result),
        stopped=stop_reason(result),
        cut=simulated,
        registration=registration,
        rows=settings.rows if settings is not None else "full",
    )
    rows = verdict_rows(verdict) + rows
    schema.save(folder / "run.npz", arrays)
    if simulated is not None:
        schema.save(folder / "cut.npz", simulated)

    say("figures")
    figures = [p for p in plots.plot_run(arrays, figures_dir) if p.suffix == ".png"]
    if simulated is not None:
        figures += [p for p in plots.plot_run(simulated, figures_dir) if p.suffix == ".png"]

    say("scene")
    options = scene_options or SceneOptions(collisions=collisions)
    view = RunView.from_result(result)
    view = view.with_cut(simulated, "cut.npz") if simulated is not None else view
    scene = export_html(robot, view, folder / "scene.html", options)
    rows.append(
        (
            "scene",
            f"{scene.frames} frames at {options.fps:g} fps, {scene.path_vertices} path vertices, {scene.bytes / 1e6:.1f} MB",
        )
    )
    shot = None
    if screenshot:
        say("screenshot")
        from ..view.browser import screenshot as take  # only when asked: it needs Chromium

        shot = take(folder / "scene.html", folder / "scene.png").path

    say("index")
    summary: dict[str, Any] = {"verdict": verdict.summary()}
    summary["seconds"] = dict(clock.spent)  # each stage's so far (wall clock; the summary's own not yet)
    summary |= {k: jsonable(v) for k, v in result.summary().items()}
    summary["initial_configuration"] = run.initial.q.tolist()
    summary["initial_error"] = run.initial.residual
    summary["formulation"] = {"name": formulation, **(settings.summary() if settings is not None else {})}
    if settings is not None:
        drop_freed_errors(summary, settings, result, sphere)
    summary |= mesh_summary(result)
    if result.robot is not None:
        summary["robot"] = result.robot.summary()
    if report is not None:
        summary["collisions"] = {
            "margin_m": report.margin,
            "stride": report.stride,
            "min_distance_m": {g: float(np.min(d)) if np.isfinite(d).any() else None for g, d in report.min_distance.items()},
            "closest_pair": {g: list(p) for g, p in report.closest_pair.items()},
            "first_violation_s": report.first_violation,
        }
        if report.patient is not None:
            summary["patient"] = report.patient.summary()
    if simulated is not None:
        summary["cut"] = cut_summary(simulated)
    if registration is not None:
        summary["registration"] = registration_summary(registration)
    atomic_write_text(folder / "summary.json", json.dumps(summary, indent=2))
    files = (
        [folder / "run.npz"]
        + ([folder / "cut.npz"] if simulated is not None else [])
        + [folder / "summary.json", folder / "scene.html"]
    )
    title = f"robosculpt report: {spec.name}"
    atomic_write_text(folder / "index.html", index_html(title, rows, figures, folder, files, shot))
    written = tuple(files + figures + [p.with_suffix(".pdf") for p in figures] + ([shot] if shot else []))
    seconds = time.perf_counter() - start
    stages = clock.stop()
    return Report(folder, folder / "index.html", written, tuple(rows), result, report, seconds, verdict, simulated, stages)


class _StageClock:
    """Each stage's seconds (wall clock), from the call that starts it to the next one's; the stages as
    :data:`STAGE_NAMES` names them."""

    def __init__(self, stage: Stage | None):
        self.stage = stage
        self.spent: dict[str, float] = {}
        self.name: str | None = None
        self.since = time.perf_counter()

    def start(self, name: str) -> None:
        self.stop()
        self.name, self.since = name, time.perf_counter()
        if self.stage is not None:
            self.stage(name)

    def stop(self) -> tuple[tuple[str, float], ...]:
        now = time.perf_counter()
        if self.name is not None:
            shown = STAGE_NAMES.get(self.name, self.name)
            self.spent[shown] = self.spent.get(shown, 0.0) + now - self.since
        self.name, self.since = None, now
        return tuple(self.spent.items())
