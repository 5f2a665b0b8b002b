"""``robosculpt manipulability``, ``placement`` and ``collisions`` (chapter 6, beyond 7.2)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

from .._validate import bounded_int, finite_number
from ..errors import InvalidInput
from ._common import (
    EXIT_OK,
    EXIT_SAFETY,
    Parser,
    SubParsers,
    add_quiet,
    add_urdf,
    flags,
    load_robot,
    print_table,
    progress_bar,
    robot_for_result,
)

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import ArrayLike

    from ..analysis.placement import PlacementRun
    from ..model.robot import Robot
    from ..task.arrays import AnyTaskSpec

#: Most configurations ``manipulability --samples`` may draw (1e6 take about 2 s and 256 MB here).
MAX_SAMPLES = 20_000_000


def cmd_manipulability(args: argparse.Namespace) -> int:
    """Sample the workspace, print mu1 quantiles (and the grid), write MAP.npz."""
    import numpy as np

    from ..analysis.grid import grid_measure
    from ..analysis.workspace import THESIS_FILTER, Filter, sample_workspace, save_map
    from ..model.rotations import rpy_to_matrix
    from ..npz_file import npz_writer

    bounded_int(args.samples, "--samples", MAX_SAMPLES)
    bounded_int(args.seed, "--seed", 2**63 - 1, lower=0)
    if args.grid is not None:
        finite_number(args.grid, "--grid", positive=True)
    if args.thesis_filter and (args.box is not None or args.ref_rpy is not None or args.max_angle is not None):
        raise InvalidInput(
            "--thesis-filter is its own box and orientation filter",
            field="--thesis-filter",
            expected="no --box, --ref-rpy or --max-angle with it",
        )
    box_min = box_max = ref = None
    if args.box is not None:
        box_min, box_max = np.array(args.box[:3]), np.array(args.box[3:])
    if args.ref_rpy is not None or args.max_angle is not None:
        if args.ref_rpy is None or args.max_angle is None:
            raise InvalidInput("--ref-rpy and --max-angle go together", field="--ref-rpy")
        ref = rpy_to_matrix(args.ref_rpy)
    filt = THESIS_FILTER if args.thesis_filter else Filter(box_min, box_max, ref, args.max_angle)
    robot = load_robot(args)
    executor = None
    if args.scheduler is not None:
        from ..analysis.executor import open_executor

        with flags(scheduler="--scheduler", workers="--workers"):
            executor = open_executor(args.scheduler, args.workers)
    bar, progress = progress_bar(args, args.samples, "sampling")
    with npz_writer(args.output) as out:  # an unfiltered map is sampled into the file itself
        try:
            result = sample_workspace(
                args.samples,
                args.preset,
                robot=robot,
                jacobian=args.jacobian,
                space=args.space,
                filter=filt,
                seed=args.seed,
                chunk=args.chunk,
                workers=args.workers,
                progress=progress,
                executor=executor,
                engine=args.engine,
                into=out,
            )
        finally:
            if bar is not None:
                bar.close()
            if executor is not None:
                executor.close()
        if filt.active and not result.kept:
            sys.stderr.write(f"robosculpt: warning: the filter kept none of the {result.drawn} samples; the map is empty\n")
        grid = grid_measure(result.position, result.mu1, args.grid) if args.grid is not None and result.kept else None
        save_map(out, result, grid)
    rows = [
        ("samples drawn / kept", f"{result.drawn} / {result.kept}"),
        ("time", f"{result.seconds:.2f} s ({result.seconds / result.drawn * 1e6:.2f} us per sample)"),
        ("Jacobian", result.jacobian),
        ("engine", result.engine),
    ]
    if result.kept:
        qs = np.quantile(result.mu1, [0.0, 0.05, 0.5, 0.95, 1.0])
        rows.append(("mu1 quantiles 0/5/50/95/100 %", ", ".join(f"{v:.3g}" for v in qs)))
    if grid is not None:
        rows.append(("grid", f"{grid.count.shape} cells of {grid.resolution:g} m, {int((grid.count > 0).sum())} filled"))
    print_table(rows)
    print(f"wrote {args.output}")
    return EXIT_OK


def cmd_placement(args: argparse.Namespace) -> int:
    """Run the task at each placement, print mu1 and |qdot| (or why it was rejected)."""
    import numpy as np

    from ..analysis.collisions import collision_violation
    from ..analysis.placement import (
        CollisionCheck,
        compare_placements,
        placement_arrays,
        search_placements,
        thesis_placement_pair,
    )
    from ..ik.result import IKResult
    from ..ik.table import read_ik
    from ..model.rotations import rot_x
    from ..task.files import load_spec

    robot = load_robot(args)
    spec = load_spec(args.task)
    read_ik(spec.ik)  # the [ik] table checked before any work
    check: CollisionCheck | None = None
    if args.check_collisions:

        def check(result: IKResult) -> str | None:
            return collision_violation(robot, result)

    if args.origins:
        vals = np.array(args.origins, dtype=float)
        if vals.size % 3:
            raise InvalidInput("origins come in x y z triples", field="--origins", value=len(args.origins))
        origins = vals.reshape(-1, 3)
        rotations = [spec.cone.rotation]
        if args.tilts:
            rotations = [spec.cone.rotation @ rot_x(a) for a in args.tilts]
        grid = [(f"origin {i}, rotation {j}", o, R) for i, o in enumerate(origins) for j, R in enumerate(rotations)]
        runs = _placements(args, robot, spec, grid, check) if args.scheduler else None
        runs = search_placements(robot, spec, origins, rotations, collision_check=check) if runs is None else runs
    elif args.scheduler:
        runs = _placements(args, robot, spec, thesis_placement_pair(spec), check, rank=False)
    else:
        runs = compare_placements(robot, spec, thesis_placement_pair(spec), collision_check=check)
    print(f"{'placement':22s} {'origin (m)':28s} {'min mu1':>10s} {'mean mu1':>10s} {'mean |qdot|':>12s}")
    for r in runs:
        o = "(" + ", ".join(f"{v:.3f}" for v in r.origin) + ")"
        if r.feasible:
            print(f"{r.label:22s} {o:28s} {r.min_mu1:10.4g} {r.mean_mu1:10.4g} {r.mean_qdot:12.4g}")
        else:
            print(f"{r.label:22s} {o:28s} rejected: {r.reason}")
    ok = [r for r in runs if r.feasible]
    if len(ok) >= 2:
        best_mu = max(ok, key=lambda r: r.mean_mu1)
        best_q = min(ok, key=lambda r: r.mean_qdot)
        print(f"higher manipulability: {best_mu.label}; lower joint effort: {best_q.label}")
    if args.output:
        from .. import schema
        from ..model.provenance import RobotRecord

        arrays = placement_arrays(runs)
        record = RobotRecord.of(robot)
        if record is not None:
            arrays.update(record.arrays())
        schema.save(args.output, arrays)
        print(f"wrote {args.output}")
    return EXIT_OK


def _placements(
    args: argparse.Namespace,
    robot: Robot,
    spec: AnyTaskSpec,
    placements: Iterable[tuple[str, ArrayLike, ArrayLike]],
    check: object,
    rank: bool = True,
) -> list[PlacementRun]:
    """The placements run on the Dask cluster of ``--scheduler`` (ranked as ``search_placements`` when ``rank``)."""
    from ..analysis.executor import open_executor
    from ..analysis.placement import map_placements, rank_placements

    with flags(scheduler="--scheduler"):
        executor = open_executor(args.scheduler)
    try:
        runs = map_placements(robot, spec, placements, executor, check_collisions=check is not None)
    finally:
        executor.close()
    return rank_placements(runs) if rank else runs


def add_scheduler(p: argparse.ArgumentParser) -> None:
    """``--scheduler ADDRESS``: run the work items on a running Dask cluster."""
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a running Dask scheduler: tcp://HOST:PORT or its --scheduler-file (dask worker processes)",
    )


def cmd_collisions(args: argparse.Namespace) -> int:
    """Distances along a saved run or trajectory, judged with the named robot and patient; exit 4 when a margin
    is violated."""
    from .. import schema
    from ..analysis.collisions import distances_along
    from ..analysis.verdict import judge
    from ..io import load_npz
    from ..model.collision import CollisionScene
    from ..view.text import collision_text, verdict_lines
    from .judged import patient_for_result

    data = load_npz(args.file, (schema.T, schema.Q))
    schema.validate(data, args.file)
    robot = robot_for_result(args, data, args.file)
    patient = patient_for_result(args, data, args.file)
    scene = CollisionScene(robot, patient.model)
    report = distances_along(scene, data[schema.T], data[schema.Q], args.stride)
    if patient.overridden:
        print(f"patient overridden: judged with {patient.origin}, not the recorded patient")
    print(f"patient: {patient.origin}" if patient.model is not None else f"patient: NOT CHECKED ({patient.origin})")
    print(collision_text(report))
    stopped = str(data[schema.FAILURE_MESSAGE]) if schema.FAILURE_MESSAGE in data else None
    from ..analysis.registration import run_registration_check

    registration = run_registration_check(robot, data, source=str(args.file))
    if registration is not None:
        weakest = registration.weakest
        print(f"registration: {weakest.line()}" if weakest is not None else "registration: no critical structure")
    verdict = judge(
        report, _task_arrays(data), reached=_reached(data), stopped=stopped, no_patient=patient.origin, registration=registration
    )
    for line in verdict_lines(verdict):
        print(line)
    return EXIT_SAFETY if verdict.status == "unsafe" else EXIT_OK


def _task_arrays(data: Mapping[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    """The task's times and clearances in a run file (None for a bare trajectory)."""
    from .. import schema

    if schema.TASK_T not in data:
        return None
    keys: tuple[str, ...] = (schema.EDGE_CLEARANCE, schema.SHAFT_CLEARANCE, schema.CRITICAL_CLEARANCE, schema.LAYER)
    keys += (schema.REGISTRATION_IMAGE_POINTS,)  # a registered run: the verdict says when its check did not run
    return {schema.T: data[schema.TASK_T], **{k: data[k] for k in keys if k in data}}


def _reached(data: Mapping[str, np.ndarray]) -> float:
    """The last path time (s) a run reached: its last time, or the constrained run's last path time."""
    from .. import schema

    return float(data[schema.PATH_TIME][-1]) if schema.PATH_TIME in data else float(data[schema.T][-1])


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``manipulability``, ``placement`` and ``collisions``."""
    p = sub.add_parser("manipulability", help="sample the workspace: mu1, mu2, mu3 maps, filters and grids")
    add_urdf(p)
    p.add_argument("--samples", type=int, default=100000, help="configurations drawn (default 1e5)")
    p.add_argument("--preset", help="sampling box: wide (6.4, RoBoSculpt's default) or narrow (6.3); other robots: their limits")
    p.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
        help="keep tool positions inside this box (m)",
    )
    p.add_argument("--ref-rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="reference orientation (rad)")
    p.add_argument("--max-angle", type=float, help="keep orientations within this angle of the reference (rad)")
    p.add_argument("--thesis-filter", action="store_true", help="the filter of (6.5)-(6.6) (not with --box, --ref-rpy)")
    p.add_argument("--grid", type=float, metavar="RES", help="also grid mu1 at this resolution (m)")
    p.add_argument("--jacobian", help="geometric (6xN) or augmented (J_aug; the default for RoBoSculpt's layout, else geometric)")
    p.add_argument(
        "--space", default="full", help="task rows of J: full (default), position or orientation (as the Robotics Toolbox)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--chunk", type=int, default=65536, help="samples per work item (memory bound)")
    p.add_argument(
        "--workers", type=int, default=None, help="threads (the kernel engine) or worker processes (default: all cores)"
    )
    p.add_argument(
        "--engine",
        choices=("kernel", "pinocchio"),
        help="kernel: the robot's kinematic chain and Jacobi singular values in numba (the default where its joints "
        "allow it); pinocchio: Pinocchio's Jacobian and LAPACK's SVD, one sample at a time (the reference)",
    )
    add_scheduler(p)
    add_quiet(p)
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.set_defaults(func=cmd_manipulability, output_kind="file")

    p = sub.add_parser("placement", help="compare task placements (Test 1 / Test 2) or search a grid of cone poses")
    add_urdf(p)
    p.add_argument("--task", default="task1", help="task file or preset (default task1)")
    p.add_argument("--origins", type=float, nargs="+", metavar="XYZ", help="cone origins as x y z triples (m)")
    p.add_argument("--tilts", type=float, nargs="+", metavar="A", help="cone tilts about x_s (rad) to combine")
    p.add_argument(
        "--check-collisions",
        action="store_true",
        help="reject placements whose run violates the collision margin (arm-head, arm-table, self)",
    )
    add_scheduler(p)
    p.add_argument("-o", "--output", help=".npz file to write")
    p.set_defaults(func=cmd_placement, output_kind="file")

    p = sub.add_parser("collisions", help="arm-head, arm-table and self distances along a saved IK run")
    p.add_argument("file", help="RUN.npz written by robosculpt ik, or a trajectory (result_kind = trajectory)")
    add_urdf(p, reads_result=True)
    p.add_argument(
        "--task",
        metavar="FILE_OR_PRESET",
        help="place this task's patient (default: the default [patient] at the file's cavity; a bare trajectory has none)",
    )
    p.add_argument("--stride", type=int, default=1, help="check every k-th sample (default 1)")
    p.add_argument("--margin", type=float, help="safety margin (m), default: as recorded, else 0.005")
    p.add_argument(
        "--table", action="store_true", help="add the operating table (with --margin or --table the head is placed anew)"
    )
    p.set_defaults(func=cmd_collisions)
