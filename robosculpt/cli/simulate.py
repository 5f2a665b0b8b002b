"""``robosculpt simulate``: what the burr and the shaft cut along a mesh task's run (issue 23), and its verdict."""

from __future__ import annotations

import argparse

from .._validate import finite_number
from ..errors import InvalidInput
from ._common import EXIT_OK, EXIT_SAFETY, Parser, SubParsers, add_urdf, flags, print_table, robot_for_result

#: The default column pitch of the simulation (m): 0.05 mm.
DEFAULT_VOXEL = 5e-5
#: The finest and the coarsest pitch the command accepts (m): below 10 um the bone's grid outgrows memory.
VOXEL_RANGE = (1e-5, 1e-3)


def check_voxel(voxel: float, flag: str = "--voxel") -> float:
    """The simulation's pitch (m), within :data:`VOXEL_RANGE`."""
    finite_number(voxel, flag, positive=True)
    low, high = VOXEL_RANGE
    if not low <= voxel <= high:
        raise InvalidInput("the simulation's pitch is out of range", field=flag, value=voxel, expected=f"{low:g} to {high:g} m")
    return float(voxel)


def check_tolerance(tolerance: float, flag: str = "--overcut-tolerance") -> float:
    """The overcut's tolerance (m), >= 0."""
    return finite_number(tolerance, flag, nonneg=True)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Sweep the burr and the shaft along the run's achieved poses, write CUT.npz, print the cut and its verdict;
    exit 4 when it overcuts beyond the tolerance, the shaft cuts bone or a critical margin is broken."""
    from .. import schema
    from ..analysis.cut_file import check_mesh_run, cut_file_arrays
    from ..analysis.verdict import judge_cut
    from ..io import load_npz
    from ..view.text import cut_rows, verdict_lines

    voxel = check_voxel(args.voxel)
    tolerance = check_tolerance(args.overcut_tolerance)
    data = load_npz(args.file, (schema.T, schema.Q))
    kind = schema.validate(data, args.file)
    if kind is not schema.RUN:
        raise InvalidInput(
            f"not a run file (a {kind.name} file)", field=f"{args.file}: {schema.KIND}", value=kind.name, expected="run"
        )
    check_mesh_run(data, args.file)
    robot = robot_for_result(args, data, args.file)
    from ..analysis.cut.simulate import simulate_run  # the engine, once the run is known to be a mesh task's

    with flags(voxel="--voxel"):
        result = simulate_run(data, robot, voxel=voxel)
    arrays = cut_file_arrays(result, data, args.file, robot)
    schema.save(args.output, arrays)
    print_table(cut_rows(arrays, tolerance))
    print(f"wrote {args.output}")
    stopped = str(data[schema.FAILURE_MESSAGE]) if schema.FAILURE_MESSAGE in data else None
    verdict = judge_cut(arrays, tolerance, stopped)
    for line in verdict_lines(verdict):
        print(line)
    return EXIT_SAFETY if verdict.status == "unsafe" else EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``simulate``."""
    p = sub.add_parser("simulate", help="what the burr and the shaft cut along a mesh task's run (overcut, uncut, nerve)")
    p.add_argument("file", help="RUN.npz of a mesh task (robosculpt ik mastoid)")
    p.add_argument(
        "--voxel",
        type=float,
        default=DEFAULT_VOXEL,
        metavar="M",
        help=f"the bone model's column pitch (m, default {DEFAULT_VOXEL:g})",
    )
    p.add_argument(
        "--overcut-tolerance",
        type=float,
        default=1e-4,
        metavar="M",
        help="the deepest cut into the wall allowed (m, default 1e-4); beyond it the verdict is unsafe (exit 4)",
    )
    add_urdf(p, reads_result=True)
    p.add_argument("-o", "--output", required=True, help="CUT.npz to write")
    p.set_defaults(func=cmd_simulate, output_kind="file")
