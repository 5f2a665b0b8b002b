"""Subcommands of later issues (manipulability, placement), registered into :mod:`robosculpt.cli`."""

from __future__ import annotations

import numpy as np

from .cli import _add_urdf, _progress, _robot, _table, register
from .errors import InvalidInput


def cmd_manipulability(args) -> int:
    from . import manipulability as M
    from .rotations import rpy_to_matrix

    box_min = box_max = ref = None
    if args.box is not None:
        box_min, box_max = np.array(args.box[:3]), np.array(args.box[3:])
    if args.ref_rpy is not None or args.max_angle is not None:
        if args.ref_rpy is None or args.max_angle is None:
            raise InvalidInput("--ref-rpy and --max-angle go together", field="--ref-rpy")
        ref = rpy_to_matrix(args.ref_rpy)
    filt = M.THESIS_FILTER if args.thesis_filter else M.Filter(box_min, box_max, ref, args.max_angle)
    bar, progress = _progress(args, args.samples, "sampling")
    result = M.sample_workspace(
        args.samples,
        args.preset,
        jacobian=args.jacobian,
        filter=filt,
        seed=args.seed,
        chunk=args.chunk,
        workers=args.workers,
        urdf=args.urdf,
        progress=progress,
    )
    if bar is not None:
        bar.close()
    grid = M.grid_measure(result.position, result.mu1, args.grid) if args.grid and result.kept else None
    M.save_map(args.output, result, grid)
    rows = [
        ("samples drawn / kept", f"{result.drawn} / {result.kept}"),
        ("time", f"{result.seconds:.2f} s ({result.seconds / result.drawn * 1e6:.2f} us per sample)"),
        ("Jacobian", result.jacobian),
    ]
    if result.kept:
        qs = np.quantile(result.mu1, [0.0, 0.05, 0.5, 0.95, 1.0])
        rows.append(("mu1 quantiles 0/5/50/95/100 %", ", ".join(f"{v:.3g}" for v in qs)))
    if grid is not None:
        rows.append(("grid", f"{grid.count.shape} cells of {grid.resolution:g} m, {int((grid.count > 0).sum())} filled"))
    print(_table(rows))
    print(f"wrote {args.output}")
    return 0


def cmd_placement(args) -> int:
    from . import manipulability as M
    from .tasks import TaskSpec

    robot = _robot(args)
    spec = TaskSpec.load(args.task)
    check = None
    if args.check_collisions:
        from .collisions import collision_violation

        def check(result):
            return collision_violation(robot, result)

    if args.origins:
        vals = np.array(args.origins, dtype=float)
        if vals.size % 3:
            raise InvalidInput("origins come in x y z triples", field="--origins", value=len(args.origins))
        origins = vals.reshape(-1, 3)
        rotations = [spec.cone.rotation]
        if args.tilts:
            from .rotations import rot_x

            rotations = [spec.cone.rotation @ rot_x(a) for a in args.tilts]
        runs = M.search_placements(robot, spec, origins, rotations, collision_check=check)
    else:
        runs = M.compare_placements(robot, spec, M.thesis_placement_pair(spec), collision_check=check)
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
        from .io import save_npz

        arrays = {}
        for i, r in enumerate(runs):
            arrays[f"origin_{i}"] = r.origin
            if r.feasible:
                arrays[f"t_{i}"], arrays[f"mu1_{i}"], arrays[f"qdot_norm_{i}"] = r.t, r.mu1, r.qdot_norm
        arrays["labels"] = np.array([r.label for r in runs])
        save_npz(args.output, arrays)
        print(f"wrote {args.output}")
    return 0


def cmd_collisions(args) -> int:
    from .cavity import Cone
    from .collisions import CollisionScene, PatientModel, distances_along
    from .io import load_npz

    data = load_npz(args.file, ("t", "q", "cone_origin", "cone_rotation", "cone_dims"))
    cone = Cone.from_arrays(data, args.file)
    patient = {"margin": args.margin} if args.margin is not None else {}
    if args.table:
        patient["table"] = True
    robot = _robot(args)
    scene = CollisionScene(robot, PatientModel.for_cone(cone, patient))
    report = distances_along(scene, data["t"], data["q"], args.stride)
    print(report.text())
    return 0 if report.ok else 3


def cmd_plot(args) -> int:
    from pathlib import Path

    from .io import load_npz
    from .plots import plot_run

    data = load_npz(args.file)
    Path(args.output).mkdir(parents=True, exist_ok=True)
    for path in plot_run(data, args.output):
        print(f"wrote {path}")
    return 0


@register
def _register(sub) -> None:
    p = sub.add_parser("collisions", help="arm-head, arm-table and self distances along a saved IK run")
    p.add_argument("file", help="RUN.npz written by robosculpt ik")
    _add_urdf(p)
    p.add_argument("--stride", type=int, default=1, help="check every k-th sample (default 1)")
    p.add_argument("--margin", type=float, help="safety margin (m), default 0.005")
    p.add_argument("--table", action="store_true", help="add the operating table")
    p.set_defaults(func=cmd_collisions)

    p = sub.add_parser("plot", help="the thesis's figures (PNG and PDF) from a task, IK or manipulability file")
    p.add_argument("file", help="RUN.npz, TASK.npz or MAP.npz")
    p.add_argument("-o", "--output", required=True, help="folder for the figures (created)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("manipulability", help="sample the workspace: mu1, mu2, mu3 maps, filters and grids")
    _add_urdf(p)
    p.add_argument("--samples", type=int, default=100000, help="configurations drawn (default 1e5)")
    p.add_argument("--preset", default="wide", help="sampling box: wide (6.4, default) or narrow (6.3)")
    p.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("XMIN", "YMIN", "ZMIN", "XMAX", "YMAX", "ZMAX"),
        help="keep tool positions inside this box (m)",
    )
    p.add_argument("--ref-rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="reference orientation (rad)")
    p.add_argument("--max-angle", type=float, help="keep orientations within this angle of the reference (rad)")
    p.add_argument("--thesis-filter", action="store_true", help="the filter of (6.5)-(6.6)")
    p.add_argument("--grid", type=float, metavar="RES", help="also grid mu1 at this resolution (m)")
    p.add_argument("--jacobian", default="augmented", help="geometric (6x7) or augmented (7x7, default)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--chunk", type=int, default=65536, help="samples per work item (memory bound)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.set_defaults(func=cmd_manipulability)

    p = sub.add_parser("placement", help="compare task placements (Test 1 / Test 2) or search a grid of cone poses")
    _add_urdf(p)
    p.add_argument("--task", default="task1", help="task file or preset (default task1)")
    p.add_argument("--origins", type=float, nargs="+", metavar="XYZ", help="cone origins as x y z triples (m)")
    p.add_argument("--tilts", type=float, nargs="+", metavar="A", help="cone tilts about x_s (rad) to combine")
    p.add_argument(
        "--check-collisions",
        action="store_true",
        help="reject placements whose run violates the collision margin (arm-head, arm-table, self)",
    )
    p.add_argument("-o", "--output", help=".npz file to write")
    p.set_defaults(func=cmd_placement)
