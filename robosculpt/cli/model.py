"""``robosculpt model``, ``dh2urdf``, ``dh edit`` and ``urdf edit``: the robot and its design."""

from __future__ import annotations

import argparse
import sys
import warnings

from ._common import EXIT_OK, Parser, SubParsers, add_urdf, load_robot, vector


def cmd_model(args: argparse.Namespace) -> int:
    """Print the robot's joints and limits and the tool position at q_mid (the limits' middle for other robots)."""
    robot = load_robot(args)
    print(robot.summary())
    T = robot.fk(robot.q_mid)
    print(f"tool position at q_mid: {vector(T[:3, 3])} m")
    return EXIT_OK


def cmd_dh2urdf(args: argparse.Namespace) -> int:
    """Write the URDF of a DH table and check that Pinocchio loads it."""
    from ..io import atomic_write_text
    from ..model.dh import DHTable
    from ..model.robot import Robot
    from ..model.urdf_gen import dh_to_urdf

    table = DHTable.load(args.table)
    text = dh_to_urdf(table)
    robot = Robot.from_urdf_string(text, source=args.output)  # what we write loads: checked before it is written
    atomic_write_text(args.output, text)
    print(f"wrote {args.output} ({robot.nq} joints, {table.convention} DH)")
    return EXIT_OK


#: The DH fields ``dh edit`` changes, with their units.
_DH_FIELDS = (("theta", "rad"), ("d", "m"), ("a", "m"), ("alpha", "rad"), ("lower", "rad or m"), ("upper", "rad or m"))


def cmd_dh_edit(args: argparse.Namespace) -> int:
    """Change fields of one row of a DH table, validate the result (and its URDF), and save it."""
    from ..errors import InvalidInput
    from ..model.dh import DHTable
    from ..model.robot import Robot

    table = DHTable.load(args.table)
    changes = {k: getattr(args, k) for k, _ in _DH_FIELDS if getattr(args, k) is not None}
    if not changes:
        raise InvalidInput("nothing to change", expected="one of --theta, --d, --a, --alpha, --lower, --upper")
    new = table.with_joint(args.joint, **changes)
    Robot.from_dh(new)  # the edited table makes a URDF Pinocchio loads
    new.save(args.output)
    old = table.joints[table.joint_names.index(args.joint)]
    said = ", ".join(f"{k} {getattr(old, k)!r} -> {v!r}" for k, v in changes.items())
    print(f"wrote {args.output} ({args.joint}: {said})")
    return EXIT_OK


def cmd_urdf_edit(args: argparse.Namespace) -> int:
    """Change a joint's origin or limits, or the base placement, and save."""
    from ..model.robot import Robot
    from ..model.urdf_edit import GeometryNotMovedWarning, edit_urdf

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GeometryNotMovedWarning)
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
            check=lambda text: Robot.from_urdf_string(text, source=args.output),  # it loads, before it is written
        )
    for w in caught:
        if issubclass(w.category, GeometryNotMovedWarning):
            sys.stderr.write(f"robosculpt: warning: {w.message}\n")
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    print(f"wrote {args.output}")
    return EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``model``, ``dh2urdf``, ``dh edit`` and ``urdf edit``."""
    p = sub.add_parser("model", help="print the robot model (joints, limits, tool pose at q_mid)")
    add_urdf(p)
    p.set_defaults(func=cmd_model)

    p = sub.add_parser("dh2urdf", help="write a URDF from a DH table TOML (either DH convention)")
    p.add_argument("table", help="DH table TOML (e.g. urdf/robosculpt_dh.toml)")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")
    p.set_defaults(func=cmd_dh2urdf, output_kind="file")

    p = sub.add_parser("dh", help="edit a DH table TOML (one row's parameters or limits)")
    dsub = p.add_subparsers(dest="dh_command", metavar="ACTION", parser_class=Parser, required=True)
    e = dsub.add_parser(
        "edit",
        help="change a row of a DH table and save it (then robosculpt dh2urdf)",
        description="Change fields of one [[joint]] row of a DH table and write the new table "
        "(atomically; the comments of TABLE are not kept). Fields not given keep their value.",
    )
    e.add_argument("table", help="DH table TOML to read (e.g. urdf/robosculpt_dh.toml)")
    e.add_argument("--joint", required=True, help="the row to change, by joint name (e.g. joint3)")
    for key, unit in _DH_FIELDS:
        e.add_argument(f"--{key}", type=float, metavar="V", help=f"new {key} ({unit})")
    e.add_argument("-o", "--output", required=True, help="DH table TOML to write")
    e.set_defaults(func=cmd_dh_edit, output_kind="file")

    p = sub.add_parser("urdf", help="edit an existing URDF (joint origin, limits, base placement)")
    usub = p.add_subparsers(dest="urdf_command", metavar="ACTION", parser_class=Parser, required=True)
    e = usub.add_parser(
        "edit",
        help="change a joint's origin or limits, or the base placement, and save",
        description="Change a joint's origin or limits, or the base placement, and save. In a URDF "
        "generated by robosculpt (dh2urdf) the link geometry, visual and collision, follows an edited "
        "joint origin: the segment of the link ending at the joint is recomputed as dh2urdf draws it, "
        "so the result equals the URDF regenerated from the edited DH table. Other geometry, meshes "
        "attached to a link included, stays attached to its link's frame. In a URDF from elsewhere "
        "only the joint origin changes (a warning says so).",
    )
    e.add_argument("input", help="URDF to read")
    e.add_argument("--joint", help="joint to edit")
    e.add_argument("--xyz", type=float, nargs=3, metavar=("X", "Y", "Z"), help="new joint origin translation (m)")
    e.add_argument("--rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="new joint origin rotation (rad)")
    e.add_argument("--lower", type=float, help="new lower limit (rad or m)")
    e.add_argument("--upper", type=float, help="new upper limit (rad or m)")
    e.add_argument("--base-xyz", type=float, nargs=3, metavar=("X", "Y", "Z"), help="base placement (m)")
    e.add_argument("--base-rpy", type=float, nargs=3, metavar=("R", "P", "Y"), help="base rotation (rad)")
    e.add_argument("-o", "--output", required=True, help="URDF file to write")
    e.set_defaults(func=cmd_urdf_edit, output_kind="file")
