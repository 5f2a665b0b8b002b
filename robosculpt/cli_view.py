"""The ``view`` and ``report`` subcommands (issue 6), registered into :mod:`robosculpt.cli`."""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager
from pathlib import Path

from .cli import EXIT_RUN_FAILED, _add_urdf, _progress, _robot, _run_spec, _table, register
from .errors import InvalidInput


@contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt, so that ``finally`` blocks stop the meshcat server."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _scene_options(args):
    from .viz import SceneOptions

    return SceneOptions(
        path_points=args.path_points,
        tool_axes=args.tool_axes,
        fps=args.fps,
        speed=args.speed,
        show_sphere=not args.no_sphere,
        show_head=not args.no_head,
        collisions=not args.no_collisions,
    )


def _run_view(args, robot):
    """(RunView, failure message or None) of a RUN.npz or a task file / preset (run through the IK)."""
    from .viz import RunView

    if args.source.endswith(".npz"):
        from .io import load_npz

        return RunView.from_arrays(load_npz(args.source), args.source), None
    from .tasks import TaskSpec

    result = _run_spec(args, robot, TaskSpec.load(args.source)).result
    failure = None
    if result.failure is not None:
        failure = f"{result.failure.message} at t = {result.failure.time:.6g} s; showing the {result.n} samples kept"
    return RunView.from_result(result), failure


def cmd_view(args) -> int:
    from .viz import export_html, serve

    if not (args.html or args.open or args.screenshot):
        raise InvalidInput("nothing to do", field="view", expected="--html OUT.html, --open and/or --screenshot PNG")
    if args.seconds is not None and not args.open:
        raise InvalidInput("--seconds only applies to --open", field="--seconds", value=args.seconds)
    robot = _robot(args)
    options = _scene_options(args)
    view, failure = _run_view(args, robot)
    if args.window is not None:
        view = view.between(*args.window)
    if failure:
        sys.stderr.write(f"robosculpt: run stopped: {failure}\n")
    html = args.html
    if args.screenshot and not html:
        html = str(Path(args.screenshot).with_suffix(".html"))
    if html:
        out = export_html(robot, view, html, options)
        print(
            f"wrote {out.path} ({out.bytes / 1e6:.1f} MB: {out.frames} frames at {options.fps:g} fps over "
            f"{out.duration_s:.1f} s, {out.path_vertices} path vertices)"
        )
    if args.screenshot:
        from .browser import screenshot

        shot = screenshot(html, args.screenshot)
        print(f"wrote {shot.path}")
    if args.open:

        def ready(server, scene):
            print(
                f"serving {server.page_url} (meshcat server pid {server.pid}, 127.0.0.1 only; the bare viewer is at "
                f"{server.web_url}); Ctrl-C to stop",
                flush=True,
            )

        with _sigterm_as_interrupt():
            try:
                serve(robot, view, options, seconds=args.seconds, on_ready=ready)
            except KeyboardInterrupt:
                pass
        print("meshcat server stopped", flush=True)
    return EXIT_RUN_FAILED if failure else 0


def cmd_report(args) -> int:
    from .report import write_report
    from .tasks import TaskSpec

    if args.source.endswith(".npz"):
        raise InvalidInput(
            "a report runs a task file or preset", field="FILE_OR_PRESET", value=args.source, expected="task1, task2 or a .toml"
        )
    robot = _robot(args)
    spec = TaskSpec.load(args.source)
    bar, progress = _progress(args, spec.samples, f"IK {spec.name}")
    stages = None
    if bar is not None:

        def stages(name):
            bar.set_description(f"report: {name}")

    report = write_report(
        robot,
        spec,
        args.output,
        collisions=not args.no_collisions,
        scene_options=_scene_options(args),
        screenshot=args.screenshot,
        progress=progress,
        stage=stages,
    )
    if bar is not None:
        bar.close()
    print(_table(report.rows))
    print(f"wrote {report.index} and {len(report.files)} files beside it in {report.seconds:.1f} s")
    if report.collisions is not None:
        for g, first in report.collisions.first_violation.items():
            if first is not None:
                d = report.collisions.min_distance[g].min()
                sys.stderr.write(
                    f"robosculpt: collision margin violated ({g}): min {d * 1e3:.2f} mm, first at t = {first:.6g} s\n"
                )
    if report.result.failure is not None:
        f = report.result.failure
        sys.stderr.write(f"robosculpt: run stopped: {f.message} at t = {f.time:.6g} s (sample {f.index})\n")
        return EXIT_RUN_FAILED
    return 0


def _add_scene_options(p) -> None:
    p.add_argument("--fps", type=float, default=20.0, help="animation frames per second (default 20)")
    p.add_argument("--speed", type=float, default=1.0, help="run seconds per playback second (default 1)")
    p.add_argument("--path-points", type=int, default=4000, help="most vertices per path line (default 4000)")
    p.add_argument("--tool-axes", type=int, default=40, help="number of tool-axis traces (default 40)")
    p.add_argument("--no-sphere", action="store_true", help="hide the clearance sphere at start")
    p.add_argument("--no-head", action="store_true", help="hide the head at start")
    p.add_argument("--no-collisions", action="store_true", help="no witness segment, red links or collision summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


@register
def _register(sub) -> None:
    p = sub.add_parser("view", help="meshcat scene of a run: self-contained HTML, live on 127.0.0.1, or a screenshot")
    p.add_argument("source", metavar="FILE_OR_PRESET|RUN.npz", help="task file or preset (run through the IK), or RUN.npz")
    _add_urdf(p)
    p.add_argument("--html", metavar="OUT.html", help="write a page that opens offline and replays the run")
    p.add_argument("--open", action="store_true", help="serve the scene live on 127.0.0.1 and print the URL")
    p.add_argument("--seconds", type=float, help="with --open: stop serving after this many seconds (default: Ctrl-C)")
    p.add_argument("--screenshot", metavar="PNG", help="save a headless-Chromium screenshot of the page")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), help="only the samples with T0 <= t <= T1 (s)")
    _add_scene_options(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("report", help="task -> IK -> collisions -> figures -> scene, as DIR/index.html")
    p.add_argument("source", metavar="FILE_OR_PRESET", help="task file or preset")
    _add_urdf(p)
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder (created)")
    p.add_argument("--screenshot", action="store_true", help="also save scene.png (needs Chromium)")
    _add_scene_options(p)
    p.set_defaults(func=cmd_report)
