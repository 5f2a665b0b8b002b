"""The ``robosculpt`` command line.

Every subcommand that takes a robot takes ``--urdf PATH`` (default: the
committed ``urdf/robosculpt.urdf``). A user's mistake prints one line,
``robosculpt: error: ...``, on stderr and exits with status 2; a run that
stops early (singular, joint limit, divergence) writes what it computed,
prints the reason and exits with status 3.
"""

from __future__ import annotations

import argparse
import sys
import time

from .errors import RobosculptError

EXIT_USAGE = 2
EXIT_RUN_FAILED = 3


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump)."""

    def error(self, message: str):  # noqa: D401
        sys.stderr.write(f"robosculpt: error: {message} (see robosculpt --help)\n")
        raise SystemExit(EXIT_USAGE)


def _robot(args):
    from .model import Robot

    return Robot.from_urdf(args.urdf) if args.urdf else Robot.default()


def _progress(args, total: int, desc: str):
    """(bar, callback): a tqdm bar on a terminal and its ``callback(done, total)``; (None, None) when
    output is not a terminal or with --quiet."""
    if getattr(args, "quiet", False) or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="step", leave=False, mininterval=0.2)

    def callback(done, _total):
        bar.n = done
        bar.refresh()

    return bar, callback


def _table(rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _vec(a) -> str:
    from .report import format_vector  # imported when used: the CLI starts without numpy or the model

    return format_vector(a)


def _run_spec(args, robot, spec, **settings):
    """:func:`robosculpt.ik.run_spec` with a progress bar on a terminal (see :func:`_progress`)."""
    from .ik import run_spec

    bar, progress = _progress(args, spec.samples, f"IK {spec.name}")
    try:
        return run_spec(robot, spec, progress=progress, **settings)
    finally:
        if bar is not None:
            bar.close()


# ---------------------------------------------------------------------------- commands
def cmd_model(args) -> int:
    robot = _robot(args)
    print(robot.summary())
    from .model import Q_MID

    T = robot.fk(Q_MID)
    print(f"tool position at q_mid: {_vec(T[:3, 3])} m")
    return 0


def cmd_dh2urdf(args) -> int:
    from .dh import DHTable, write_urdf

    table = DHTable.load(args.table)
    out = write_urdf(table, args.output)
    from .model import Robot

    robot = Robot.from_urdf(out)  # the file we wrote loads
    print(f"wrote {out} ({robot.nq} joints, {table.convention} DH)")
    return 0


def cmd_urdf_edit(args) -> int:
    from .model import Robot
    from .urdf_edit import edit_urdf

    edit_urdf(
        args.input,
        args.output,
        joint=args.joint,
        xyz=args.xyz,
        rpy=args.rpy,
        lower=args.lower,
        upper=args.upper,
        base_xyz=args.base_xyz,
        base_rpy=args.base_rpy,
    )
    Robot.from_urdf(args.output)
    print(f"wrote {args.output}")
    return 0


def _task_spec(args):
    from .tasks import TaskSpec

    spec = TaskSpec.load(args.task)
    if getattr(args, "rate", None) is not None:
        from .ik import with_rate

        spec = with_rate(spec, args.rate)
    return spec


def cmd_task(args) -> int:
    from .io import save_npz

    spec = _task_spec(args)
    t0 = time.perf_counter()
    task = spec.sample()
    elapsed = time.perf_counter() - t0
    save_npz(args.output, task.arrays())
    s = task.summary()
    print(f"task {spec.name}: {s['samples']} samples over {s['duration_s']:g} s at {s['rate_hz']:g} Hz ({elapsed * 1e3:.1f} ms)")
    print(
        _table(
            [
                ("min edge clearance d_cl", f"{s['min_edge_clearance_m']:.6g} m"),
                ("min crossing depth k_cl", f"{s['min_crossing_depth_m']:.6g} m"),
                ("q7_d range", f"{s['q7_min_m']:.6g} .. {s['q7_max_m']:.6g} m"),
                ("sphere radius s_cl", f"{s['sphere_radius_m']:.6g} m"),
            ]
        )
    )
    print(f"wrote {args.output}")
    return 0


def _gains(args, spec):
    from .ik import Gains, gains_from_task

    if args.gains is not None:
        return Gains.of(*args.gains)
    if args.gain is not None:
        return Gains.uniform(args.gain)
    return gains_from_task(spec)


def print_ik_summary(result) -> None:
    from .report import ik_summary_rows

    print(_table(ik_summary_rows(result)))


def cmd_ik(args) -> int:
    from .io import save_npz

    robot = _robot(args)
    spec = _task_spec(args)
    if args.q0 is not None and len(args.q0) != robot.nq:
        raise RobosculptError("needs one value per joint", field="--q0", value=len(args.q0), expected=str(robot.nq))
    run = _run_spec(
        args,
        robot,
        spec,
        integrator=args.integrator,
        gains=_gains(args, spec),
        guess=args.q0,
        starts=args.starts,
        fallback="dls" if args.dls else None,
    )
    init, result = run.initial, run.result
    arrays = result.arrays()
    arrays["q0"] = init.q
    if args.check_collisions:
        from .collisions import collision_report

        report = collision_report(robot, result)
        arrays.update(report.arrays())
    save_npz(args.output, arrays)
    print(f"initial configuration: {_vec(init.q)} (|e| = {init.residual:.1e}, {init.iterations} iterations)")
    print_ik_summary(result)
    if args.check_collisions:
        print(report.text())
    print(f"wrote {args.output}")
    if result.failure is not None:
        f = result.failure
        sys.stderr.write(
            f"robosculpt: run stopped: {f.message} at t = {f.time:.6g} s (sample {f.index}); "
            f"{result.n} samples kept in {args.output}\n"
        )
        return EXIT_RUN_FAILED
    return 0


# ---------------------------------------------------------------------------- parser
def _add_urdf(p):
    p.add_argument("--urdf", metavar="PATH", help="robot URDF (default: the committed urdf/robosculpt.urdf)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="robosculpt",
        description="Kinematics of RoBoSculpt: DH table -> URDF -> Pinocchio, task specification, "
        "closed-loop IK with the augmented Jacobian, manipulability, collisions and visualisation.",
    )
    parser.add_argument("--version", action="version", version="robosculpt " + __import__("robosculpt").__version__)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("model", help="print the robot model (joints, limits, tool pose at q_mid)")
    _add_urdf(p)
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("dh2urdf", help="write a URDF from a DH table TOML (either DH convention)")
    p.add_argument("table", help="DH table TOML (e.g. urdf/robosculpt_dh.toml)")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")
    p.set_defaults(func=cmd_dh2urdf)

    p = sub.add_parser("urdf", help="edit an existing URDF (joint origin, limits, base placement)")
    usub = p.add_subparsers(dest="urdf_command", metavar="ACTION", parser_class=_Parser, required=True)
    e = usub.add_parser("edit", help="change a joint's origin or limits, or the base placement, and save")
    e.add_argument("input", help="URDF to read")
    e.add_argument("--joint", help="joint to edit")
    e.add_argument("--xyz", type=float, nargs=3, metavar=("X", "Y", "Z"), help="new joint origin translation (m)")
    e.add_argument("--rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="new joint origin rotation (rad)")
    e.add_argument("--lower", type=float, help="new lower limit (rad or m)")
    e.add_argument("--upper", type=float, help="new upper limit (rad or m)")
    e.add_argument("--base-xyz", type=float, nargs=3, metavar=("X", "Y", "Z"), help="base placement (m)")
    e.add_argument("--base-rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="base rotation (rad)")
    e.add_argument("-o", "--output", required=True, help="URDF file to write")
    e.set_defaults(func=cmd_urdf_edit)

    p = sub.add_parser("task", help="sample a task (file or preset task1/task2) into arrays")
    p.add_argument("task", metavar="FILE_OR_PRESET")
    p.add_argument("--rate", type=float, help="override the sampling rate (Hz)")
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.set_defaults(func=cmd_task)

    p = sub.add_parser("ik", help="closed-loop IK of a task (initial configuration, integration, summary)")
    p.add_argument("task", metavar="FILE_OR_PRESET")
    _add_urdf(p)
    p.add_argument("--gain", type=float, help="one gain K for Kp = Ko = Kq (0: open loop)")
    p.add_argument("--gains", type=float, nargs=3, metavar=("KP", "KO", "KQ"), help="the three gains")
    p.add_argument("--integrator", help="thesis (forward Euler, (5.39)) or accurate (RK4, exact rates)")
    p.add_argument("--rate", type=float, help="override the task's rate (Hz), e.g. 100 for the accurate integrator")
    p.add_argument("--q0", type=float, nargs="+", metavar="Q", help="initial guess for the initial configuration")
    p.add_argument("--starts", type=int, default=1, help="multi-start count for the initial configuration")
    p.add_argument("--dls", action="store_true", help="continue through near-singularities with damped least squares")
    p.add_argument("--check-collisions", action="store_true", help="also compute arm-patient and self distances")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.set_defaults(func=cmd_ik)

    for register in _EXTRA:
        register(sub)
    return parser


_EXTRA: list = []


def register(fn):
    """Decorator for subcommand registrations from other modules' CLI parts."""
    _EXTRA.append(fn)
    return fn


def main(argv: list[str] | None = None) -> int:
    from . import cli_more, cli_view  # noqa: F401  (register the manipulability, plot, view and report commands)

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.func(args)
    except RobosculptError as exc:
        sys.stderr.write(f"robosculpt: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("robosculpt: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
