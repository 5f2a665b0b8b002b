"""``robosculpt optimize STUDY.toml -o DIR``: a design study on Dask (a LocalCluster, or ``--scheduler``)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any

from ..errors import InvalidInput
from ._common import EXIT_OK, EXIT_RUN_FAILED, Parser, SubParsers, add_quiet, flags, print_table, progress_bar

if TYPE_CHECKING:
    from ..analysis.study.evaluate import Evaluation
    from ..analysis.study.run import StudyResult
    from ..analysis.study.study import Study


#: The library's arguments and this command's options.
_FLAGS = {"folder": "--output", "resume": "--resume", "scheduler": "--scheduler", "workers": "--workers"}


def _value(ev: Evaluation | None, study: Study) -> str:
    if ev is None:
        return "none feasible yet"
    return f"{study.objective.metric.name} {ev.metrics[study.objective.metric.name]:.4g} (#{ev.index})"


def cmd_optimize(args: argparse.Namespace) -> int:
    """Run (or resume) a study; write DIR/evaluations.csv, summary.json, best/ and figures/ (several objectives:
    front.csv and front/ too); 0 when a candidate is feasible (then the front is not empty), 3 when none is."""
    from ..analysis.executor import open_executor
    from ..analysis.study.run import StudyFolder, run_study
    from ..analysis.study.study import Study

    study = Study.load(args.study)
    if args.dry_run:
        return _dry_run(args, study)
    if args.output is None:
        raise InvalidInput("the study needs an output folder", field="--output", expected="-o DIR (or --dry-run)")
    with flags(**_FLAGS):
        folder = StudyFolder(args.output, study, resume=args.resume)  # checked before the cluster starts
        executor = open_executor(args.scheduler, args.workers)
    try:
        total = len(folder.done)
        from ..analysis.study.search import candidate_count

        bar, _ = progress_bar(args, candidate_count(study), f"study {study.name}")
        if bar is not None:
            bar.unit = "eval"
            bar.n = total
            bar.refresh()

        def on_evaluation(ev: Evaluation, best: Evaluation | None, done: int, count: int) -> None:
            if bar is not None:
                bar.n = done
                bar.set_postfix_str("best " + _value(best, study), refresh=True)

        try:
            result = run_study(folder, executor, on_evaluation)
        finally:
            if bar is not None:
                bar.close()
    finally:
        executor.close()
    return _finish(args, result)


def _finish(args: argparse.Namespace, result: StudyResult) -> int:
    from pathlib import Path

    from ..view.optimize_plots import plot_study

    study, best = result.study, result.best
    out = Path(args.output)
    rows = [
        ("study", f"{study.source} ({study.search.method}, budget {study.search.budget}, seed {study.search.seed})"),
        ("executor", result.executor),
        ("evaluations", f"{len(result.evaluations)} ({result.resumed} read back, {result.feasible} feasible)"),
        ("time", f"{result.seconds:.1f} s"),
    ]
    if best is not None:
        rows.append(("best", f"candidate {best.index}: {_value(best, study)}"))
        for p, v in zip(study.parameters, best.values, strict=True):
            rows.append((f"  {p.name}", f"{v:.6g}"))
        for c in study.constraints:
            rows.append((f"  {c.metric.name}", f"{best.metrics[c.metric.name]:.6g} ({'>=' if c.at_least else '<='} {c.bound:g})"))
        rows += _write_best(args, study, best, out / "best")
    if len(study.objectives) > 1:
        rows += _front_rows(result, out)
    figures = plot_study(result, out / "figures")
    rows.append(("figures", f"{len(figures) // 2} in {out / 'figures'}"))
    print_table(rows)
    print(f"wrote {out}")
    if best is None:  # last, so that a script sees it after the table, and the status says it
        sys.stderr.write("robosculpt: no candidate meets the constraints; no best/ written\n")
        return EXIT_RUN_FAILED
    return EXIT_OK


#: Front designs printed (all are in DIR/front.csv).
FRONT_ROWS = 8


def _front_rows(result: StudyResult, out: Any) -> list[tuple[str, str]]:
    """The Pareto front's size and its first designs (by the first objective), each objective's value."""
    study, front = result.study, result.front
    goals = study.objectives
    said = ", ".join(f"{'max' if o.maximize else 'min'} {o.metric.name}" for o in goals)
    rows = [("front", f"{len(front)} of {result.feasible} feasible ({said}): {out / 'front.csv'}, {out / 'front'}")]
    first = goals[0]
    shown = sorted(front, key=lambda e: (first.loss(e.metrics[first.metric.name]), e.index))[:FRONT_ROWS]
    for e in shown:
        rows.append((f"  #{e.index}", ", ".join(f"{o.metric.name} {e.metrics[o.metric.name]:.4g}" for o in goals)))
    if len(front) > len(shown):
        rows.append(("  ...", f"{len(front) - len(shown)} more in front.csv"))
    return rows


def _write_best(args: argparse.Namespace, study: Study, best: Evaluation, folder: Any) -> list[tuple[str, str]]:
    """best/dh.toml, robot.urdf and (unless --no-report) a report of each task, rerun from the files."""
    from ..analysis.study.design import build_design
    from ..analysis.study.run import write_best_design
    from ..model.robot import Robot
    from ..report import write_report

    write_best_design(study, best, folder)
    if args.no_report:
        return [("best design", str(folder))]
    robot = Robot.from_urdf(folder / "robot.urdf", study.robot.tool_frame)
    rows = []
    for task, spec in zip(study.tasks, build_design(study, best.values).specs, strict=True):
        report = write_report(robot, spec, folder / task.label)
        summary = report.result.summary()
        head = [s for s in (report.collisions.summaries() if report.collisions else []) if s.group == "arm_head"]
        said = f"min mu1 {summary['min_mu1']:.4g}, max |e_p| {summary['max_err_pos_m']:.2e} m"
        if head:
            said += f", arm-head {head[0].distance * 1e3:.2f} mm"
        if report.verdict is not None:  # one verdict per task: per anatomy over a cohort
            said = f"{report.verdict.status}; " + said
        rows.append((f"  report {task.label}", f"{report.index} ({said})"))
    return rows


def _dry_run(args: argparse.Namespace, study: Study) -> int:
    """Count the candidates, time candidate 0 here, estimate the study's time."""
    from ..analysis.study.run import time_one_evaluation
    from ..analysis.study.search import candidate_count

    if args.resume:
        raise InvalidInput("a dry run writes nothing to resume", field="--resume", expected="no --resume with --dry-run")
    count = candidate_count(study)
    workers = args.workers or (os.cpu_count() or 1)
    if args.scheduler is not None:
        from ..analysis.executor import open_executor

        with flags(**_FLAGS):
            executor = open_executor(args.scheduler, args.workers)
        workers = executor.workers
        executor.close()
    ev = time_one_evaluation(study)
    rows = [
        ("candidates", f"{count} ({study.search.method}, {len(study.parameters)} parameters, {len(study.tasks)} tasks)"),
        ("one evaluation", f"{ev.seconds:.2f} s here (candidate 0: {ev.status}{', ' + ev.reason if ev.reason else ''})"),
        ("estimated time", f"{count * ev.seconds / workers:.0f} s on {workers} workers (without the cluster's start)"),
    ]
    print_table(rows)
    return EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``optimize``."""
    p = sub.add_parser("optimize", help="a design study: search DH parameters, base and placement over tasks, on Dask")
    p.add_argument("study", help="STUDY.toml (robosculpt formats: 'Design studies')")
    p.add_argument("-o", "--output", help="study folder: evaluations.csv, summary.json, best/, figures/ (and front.csv, front/)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a running Dask scheduler: tcp://HOST:PORT or its --scheduler-file (default: a LocalCluster)",
    )
    p.add_argument("--workers", type=int, help="LocalCluster worker processes, one thread each (default: all cores)")
    p.add_argument("--resume", action="store_true", help="finish the study in DIR without redoing its evaluations")
    p.add_argument(
        "--dry-run", action="store_true", help="print the candidates' count and the time estimated from one evaluation"
    )
    p.add_argument("--no-report", action="store_true", help="best/: only the DH table and URDF, no report of each task")
    add_quiet(p)
    p.set_defaults(func=cmd_optimize, output_kind="dir")
