"""``robosculpt plot``, ``view`` and ``report``: figures, the 3-D scene, the one-command report."""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .. import schema
from ..errors import InvalidInput
from ._common import (
    EXIT_OK,
    EXIT_RUN_FAILED,
    EXIT_SAFETY,
    Parser,
    SubParsers,
    add_formulation,
    add_quiet,
    add_urdf,
    flags,
    formulation_settings,
    load_robot,
    print_table,
    progress_bar,
    robot_for_result,
    run_spec_with_progress,
    sigterm_as_interrupt,
    stopped,
)

if TYPE_CHECKING:
    import numpy as np

    from ..model.robot import Robot
    from ..view.meshcat_server import MeshcatServer
    from ..view.run_view import RunView, SceneOptions
    from ..view.scene import Scene


def cmd_plot(args: argparse.Namespace) -> int:
    """The figures of a result file, chosen by its kind, as PNG and PDF."""
    from ..io import load_npz
    from ..view.plots import FIGURES, figures_for, save

    data = load_npz(args.file)
    kind = schema.validate(data, args.file)
    stems = figures_for(data)
    # as plots.plot_run, but every figure is drawn before any is written: a file lacking one figure's arrays leaves none
    drawn = [(stem, fn(data)) for stem, fn in FIGURES[kind.kind] if stem in stems]
    Path(args.output).mkdir(parents=True, exist_ok=True)  # checked before: check_outputs
    for stem, fig in drawn:
        for path in save(fig, args.output, stem):
            print(f"wrote {path}")
    return EXIT_OK


#: The scene options' fields and the flags that set them (the library names the field, the CLI the flag).
SCENE_FLAGS = {"fps": "--fps", "speed": "--speed", "path_points": "--path-points", "tool_axes": "--tool-axes"}


def scene_options(args: argparse.Namespace) -> SceneOptions:
    """The scene options of ``view`` and ``report``."""
    from ..view.run_view import SceneOptions

    return SceneOptions(
        path_points=args.path_points,
        tool_axes=args.tool_axes,
        fps=args.fps,
        speed=args.speed,
        show_sphere=not args.no_sphere,
        show_head=not args.no_head,
        collisions=not args.no_collisions,
    )


def _run_view(args: argparse.Namespace, robot: Robot) -> tuple[RunView, str | None]:
    """(RunView, failure message or None) of a task file or preset, run through the IK."""
    from ..task.files import load_spec
    from ..view.run_view import RunView
    from ..view.text import failure_text

    spec = load_spec(args.source)
    result = run_spec_with_progress(args, robot, spec, **formulation_settings(args, spec)).result
    failure = None
    if result.failure is not None:
        failure = f"{failure_text(result.failure)}; showing the {result.n} samples kept"
    return RunView.from_result(result), failure


@flags(**SCENE_FLAGS)
def cmd_view(args: argparse.Namespace) -> int:
    """The scene of a run: an offline page, a live server on 127.0.0.1, or a screenshot."""
    from ..view.static_page import export_html, serve

    if not (args.html or args.open or args.screenshot):
        raise InvalidInput("nothing to do", field="view", expected="--html OUT.html, --open and/or --screenshot PNG")
    if args.seconds is not None and not args.open:
        raise InvalidInput("--seconds only applies to --open", field="--seconds", value=args.seconds)
    options = scene_options(args)
    if args.source.endswith(".npz"):
        from ..io import load_npz
        from ..view.run_view import RunView

        data = load_npz(args.source)
        if schema.validate(data, args.source) is schema.CUT:
            return _view_cut(args, data)
        robot = robot_for_result(args, data, args.source)
        view, failure = RunView.from_arrays(data, args.source), None
    else:
        robot = load_robot(args)
        view, failure = _run_view(args, robot)
    if args.window is not None:
        view = view.between(*args.window)
    if args.cut is not None:
        view = view.with_cut(_cut_file(args.cut), args.cut)
    if failure:
        stopped(failure)
    with tempfile.TemporaryDirectory(prefix="robosculpt-view-") as scratch:
        html = args.html or (str(Path(scratch) / "scene.html") if args.screenshot else None)
        if html:
            out = export_html(robot, view, html, options)
            if args.html:
                print(
                    f"wrote {out.path} ({out.bytes / 1e6:.1f} MB: {out.frames} frames at {options.fps:g} fps over "
                    f"{out.duration_s:.1f} s, {out.path_vertices} path vertices)"
                )
        if args.screenshot and html:
            from ..view.browser import screenshot

            shot = screenshot(html, args.screenshot)
            print(f"wrote {shot.path}")
    if args.open:

        def ready(server: MeshcatServer, scene: Scene) -> None:
            print(
                f"serving {server.page_url} (meshcat server pid {server.pid}, 127.0.0.1 only; the bare viewer is at "
                f"{server.web_url}); Ctrl-C to stop",
                flush=True,
            )

        with sigterm_as_interrupt():
            try:
                serve(robot, view, options, seconds=args.seconds, on_ready=ready)
            except KeyboardInterrupt:
                pass
        print("meshcat server stopped", flush=True)
    return EXIT_RUN_FAILED if failure else EXIT_OK


def _cut_file(path: str) -> dict[str, np.ndarray]:
    """The arrays of ``--cut CUT.npz`` (a cut file, refused otherwise)."""
    from ..io import load_npz

    data = load_npz(path)
    kind = schema.validate(data, path)
    if kind is not schema.CUT:
        raise InvalidInput("not a cut file", field=f"--cut: {path}", value=kind.name, expected="a CUT.npz of robosculpt simulate")
    return data


def _view_cut(args: argparse.Namespace, data: dict[str, np.ndarray]) -> int:
    """``view CUT.npz``: the cut's scene alone (no arm; the run it simulated is not opened)."""
    from ..view.cut_scene import CutView, export_cut_html, serve_cut

    if args.cut is not None or args.window is not None:
        flag = "--cut" if args.cut is not None else "--window"
        raise InvalidInput("a cut file is drawn alone", field=flag, expected="--cut and --window with a run or a task")
    with flags(path_points="--path-points"):
        view = CutView.from_arrays(data, args.source, path_points=args.path_points)
    with tempfile.TemporaryDirectory(prefix="robosculpt-view-") as scratch:
        html = args.html or (str(Path(scratch) / "scene.html") if args.screenshot else None)
        if html:
            out = export_cut_html(view, html)
            if args.html:
                print(f"wrote {out.path} ({out.bytes / 1e6:.1f} MB, {out.path_vertices} path vertices)")
        if args.screenshot and html:
            from ..view.browser import screenshot

            print(f"wrote {screenshot(html, args.screenshot).path}")
    if args.open:

        def ready(server: MeshcatServer) -> None:
            print(f"serving {server.page_url} (meshcat server pid {server.pid}, 127.0.0.1 only); Ctrl-C to stop", flush=True)

        with sigterm_as_interrupt():
            try:
                serve_cut(view, seconds=args.seconds, on_ready=ready)
            except KeyboardInterrupt:
                pass
        print("meshcat server stopped", flush=True)
    return EXIT_OK


@flags(**SCENE_FLAGS)
def cmd_report(args: argparse.Namespace) -> int:
    """Task -> IK -> collisions -> figures -> scene -> DIR/index.html."""
    from ..report import Stage, write_report
    from ..task.files import load_spec
    from ..view.text import failure_text, violation_lines

    if args.source.endswith(".npz"):
        raise InvalidInput(
            "a report runs a task file or preset", field="FILE_OR_PRESET", value=args.source, expected="task1, task2 or a .toml"
        )
    robot = load_robot(args)
    loading = time.perf_counter()
    spec = load_spec(args.source)
    loading = time.perf_counter() - loading
    bar, progress = progress_bar(args, spec.samples, f"IK {spec.name}")
    stages: Stage | None = None
    if bar is not None:

        def stages(name: str) -> None:
            bar.set_description(f"report: {name}")

    report = write_report(
        robot,
        spec,
        args.output,
        **formulation_settings(args, spec),
        collisions=not args.no_collisions,
        cut=not args.no_cut,
        scene_options=scene_options(args),
        screenshot=args.screenshot,
        progress=progress,
        stage=stages,
    )
    if bar is not None:
        bar.close()
    print_table(list(report.rows))
    split = f"task {loading:.1f} s, {report.time_split()}"  # the task: its files read, its surfaces and its plan
    print(f"wrote {report.index} and {len(report.files)} files beside it in {report.seconds + loading:.1f} s ({split})")
    if report.collisions is not None:
        for line in violation_lines(report.collisions):
            sys.stderr.write(f"robosculpt: {line}\n")
    if report.result.failure is not None:
        stopped(failure_text(report.result.failure))
    status = report.verdict.status if report.verdict is not None else "safe"
    return {"unsafe": EXIT_SAFETY, "stopped": EXIT_RUN_FAILED}.get(status, EXIT_OK)


def _add_scene_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=float, default=20.0, help="animation frames per second (default 20)")
    p.add_argument("--speed", type=float, default=1.0, help="run seconds per playback second (default 1)")
    p.add_argument("--path-points", type=int, default=4000, help="most vertices per path line (default 4000)")
    p.add_argument("--tool-axes", type=int, default=40, help="number of tool-axis traces (default 40)")
    p.add_argument("--no-sphere", action="store_true", help="hide the clearance sphere at start")
    p.add_argument("--no-head", action="store_true", help="hide the head at start")
    p.add_argument("--no-collisions", action="store_true", help="no witness segment, red links or collision summary")
    add_quiet(p)


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``plot``, ``view`` and ``report``."""
    p = sub.add_parser("plot", help="the thesis's figures (PNG and PDF) from a task, IK, manipulability, placement or cut file")
    p.add_argument("file", help="RUN.npz, TASK.npz, MAP.npz, PLACEMENT.npz or CUT.npz")
    p.add_argument("-o", "--output", required=True, help="folder for the figures (created)")
    p.set_defaults(func=cmd_plot, output_kind="dir")

    p = sub.add_parser("view", help="meshcat scene of a run or a cut: self-contained HTML, live on 127.0.0.1, or a screenshot")
    p.add_argument(
        "source",
        metavar="FILE_OR_PRESET|RUN.npz|CUT.npz",
        help="task file or preset (run through the IK), RUN.npz, or CUT.npz (the cut alone)",
    )
    add_urdf(p, reads_result=True)
    p.add_argument("--html", metavar="OUT.html", help="write a page that opens offline and replays the run")
    p.add_argument("--open", action="store_true", help="serve the scene live on 127.0.0.1 and print the URL")
    p.add_argument("--seconds", type=float, help="with --open: stop serving after this many seconds (default: Ctrl-C)")
    p.add_argument("--screenshot", metavar="PNG", help="save a headless-Chromium screenshot of the page")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), help="only the samples with T0 <= t <= T1 (s)")
    p.add_argument(
        "--cut",
        metavar="CUT.npz",
        help="also draw this simulated cut of the run's cavity (robosculpt simulate): removed, residual",
    )
    add_formulation(p)
    _add_scene_options(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("report", help="task -> IK -> collisions -> figures -> scene, as DIR/index.html")
    p.add_argument("source", metavar="FILE_OR_PRESET", help="task file or preset")
    add_urdf(p)
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder (created)")
    p.add_argument("--screenshot", action="store_true", help="also save scene.png (needs Chromium)")
    p.add_argument("--no-cut", action="store_true", help="a mesh task: do not simulate the cut (its checks are then not run)")
    add_formulation(p)
    _add_scene_options(p)
    p.set_defaults(func=cmd_report, output_kind="dir")
