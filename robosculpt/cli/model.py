"""``robosculpt model``, ``dh2urdf`` and ``urdf edit``: the robot and its design."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import EXIT_OK, Parser, add_urdf, load_robot, vector


def cmd_model(args: argparse.Namespace) -> int:
    """Print the robot's joints and limits and the tool position at q_mid (the limits' middle for other robots)."""
    robot = load_robot(args)
    print(robot.summary())
    T = robot.fk(robot.q_mid)
    print(f"tool position at q_mid: {vector(T[:3, 3])} m")
    return EXIT_OK


def cmd_dh2urdf(args: argparse.Namespace) -> int:
    """Write the URDF of a DH table and check that Pinocchio loads it."""
    from ..model.dh import DHTable
    from ..model.robot import Robot
    from ..model.urdf_gen import write_urdf

    table = DHTable.load(args.table)
    out = write_urdf(table, args.output)
    robot = Robot.from_urdf(out)  # the file we wrote loads
    print(f"wrote {out} ({robot.nq} joints, {table.convention} DH)")
    return EXIT_OK


def cmd_urdf_edit(args: argparse.Namespace) -> int:
    """Change a joint's origin or limits, or the base placement, and save."""
    from ..model.robot import Robot
    from ..model.urdf_edit import edit_urdf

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
    return EXIT_OK


def add_commands(sub: Any) -> None:
    """Register ``model``, ``dh2urdf`` and ``urdf edit``."""
    p = sub.add_parser("model", help="print the robot model (joints, limits, tool pose at q_mid)")
    add_urdf(p)
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("dh2urdf", help="write a URDF from a DH table TOML (either DH convention)")
    p.add_argument("table", help="DH table TOML (e.g. urdf/robosculpt_dh.toml)")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")
    p.set_defaults(func=cmd_dh2urdf)

    p = sub.add_parser("urdf", help="edit an existing URDF (joint origin, limits, base placement)")
    usub = p.add_subparsers(dest="urdf_command", metavar="ACTION", parser_class=Parser, required=True)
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
