"""``robosculpt export``: a run's trajectory out, as CSV, a ROS 2 bag or 3D Slicer markups and models (issue 24)."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ..errors import InvalidInput
from ._common import EXIT_OK, Parser, SubParsers, add_urdf, flags, robot_for_result

if TYPE_CHECKING:
    from ..export import ImageFrame

#: What each format writes at ``-o``.
WRITES = {
    "csv": "a CSV file",
    "ros2": "a ROS 2 bag folder (MCAP)",
    "slicer": "a folder: burr_path.mrk.json, *.ply, provenance.json",
}
#: The options only ``--format slicer`` takes.
SLICER_ONLY = {"every": "--every", "cut": "--cut", "image_frame": "--image-frame", "robot_frame": "--robot-frame"}


def _check_options(args: argparse.Namespace) -> None:
    """Refuse the Slicer options with another format, and ``--image-frame`` with ``--robot-frame``."""
    if args.format != "slicer":
        for attr, flag in SLICER_ONLY.items():
            if getattr(args, attr) not in (None, False):
                raise InvalidInput(f"{flag} is an option of --format slicer", field=flag, expected="--format slicer")
    if args.image_frame is not None and args.robot_frame:
        raise InvalidInput("--image-frame and --robot-frame exclude each other", field="--robot-frame")
    if args.every is not None and args.every < 1:
        raise InvalidInput("not a positive whole number", field="--every", value=args.every, expected="1, 2, ...")


def _frame(args: argparse.Namespace, data: Mapping[str, Any], source: str) -> ImageFrame | None:
    """The image frame of a Slicer export: the run's, or the task file's (``--image-frame``); None: the base frame."""
    import numpy as np

    from .. import schema
    from ..export import ImageFrame
    from ..export.image_frame import SAME_PLACEMENT

    recorded = ImageFrame.from_arrays(data, source)
    if args.robot_frame:
        return None
    if args.image_frame is not None:
        given = ImageFrame.from_task(args.image_frame, data, source)
        if recorded is None:
            return given
        off = max(float(np.abs(given.rotation - recorded.rotation).max()), float(np.abs(given.origin - recorded.origin).max()))
        if not off <= SAME_PLACEMENT:  # the same task gives the same frame (the same arithmetic)
            raise InvalidInput(
                "the run records its image frame, and --image-frame places the image elsewhere",
                field="--image-frame",
                value=args.image_frame,
                expected=f"no --image-frame ({source} has {schema.IMAGE_FRAME}), or the task it was planned from",
            )
        return recorded
    if recorded is None:
        raise InvalidInput(
            "the run records no image frame (a cone task, or a mesh task's run of an older release): give "
            "--image-frame TASK (the task file that placed the image) or --robot-frame (the robot's base frame, mm)",
            field=f"{source}: {schema.IMAGE_FRAME}",
            expected="present",
        )
    return recorded


def cmd_export(args: argparse.Namespace) -> int:
    """Write the run's trajectory in ``--format`` to ``-o`` (never over an existing path without ``--force``)."""
    with flags(force="--force", every="--every", output="--output", image_frame="--image-frame"):
        return _export(args)


def _export(args: argparse.Namespace) -> int:
    """:func:`cmd_export`'s work, its library errors named by their flags."""
    from .. import schema
    from ..export import ExportRun, check_cut, check_target, provenance, staged_output, write_bag, write_csv, write_slicer
    from ..io import load_npz

    _check_options(args)
    check_target(args.output, args.force, "--output")
    data = load_npz(args.file, (schema.T, schema.Q))
    kind = schema.validate(data, args.file)
    if kind is not schema.RUN:
        raise InvalidInput(
            f"not a run file (a {kind.name} file)", field=f"{args.file}: {schema.KIND}", value=kind.name, expected="run"
        )
    robot = robot_for_result(args, data, args.file)
    run = ExportRun.of(data, robot, args.file)
    prov = provenance(run, args.format)
    detail = f"{len(run.t)} samples, {robot.nq} joints"
    if args.format == "slicer":
        frame = _frame(args, data, args.file)
        cut = None
        if args.cut is not None:
            cut_data = load_npz(args.cut, (schema.T,))
            check_cut(cut_data, run, args.cut)
            cut = (cut_data, args.cut)
        with staged_output(args.output, args.force, "--output") as staged:
            files = write_slicer(run, staged, prov, frame, args.every, cut)
        where = "the robot's base frame" if frame is None else "image coordinates (LPS, mm)"
        detail = f"{', '.join(p.name for p in files)}; {where}"
    else:
        writer = write_csv if args.format == "csv" else write_bag
        with staged_output(args.output, args.force, "--output") as staged:
            writer(run, staged, prov)
    print(f"wrote {args.output} ({args.format}: {detail})")
    return EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``export``."""
    p = sub.add_parser("export", help="a run's trajectory out: CSV, a ROS 2 bag (MCAP), or 3D Slicer markups and models")
    p.add_argument("file", help="RUN.npz (robosculpt ik)")
    p.add_argument(
        "--format",
        required=True,
        choices=("csv", "ros2", "slicer"),
        help="; ".join(f"{k}: {v}" for k, v in WRITES.items()),
    )
    p.add_argument("-o", "--output", required=True, help="the file (csv) or folder (ros2, slicer) to write; it must not exist")
    p.add_argument(
        "--force", action="store_true", help="replace an existing output (the old one is removed once the new is whole)"
    )
    p.add_argument(
        "--every", type=int, metavar="K", help="slicer: a control point every K samples (default: at most 2000 points)"
    )
    p.add_argument(
        "--cut", metavar="CUT.npz", help="slicer: the removed volume of this cut file (robosculpt simulate) as the model"
    )
    p.add_argument(
        "--image-frame",
        metavar="TASK",
        help="slicer: the task file (or preset) whose [cavity] origin and rotation placed the image, for a run that "
        "does not record image_frame",
    )
    p.add_argument(
        "--robot-frame",
        action="store_true",
        help="slicer: write the robot's base frame (mm) instead of image coordinates (a run with no image, a cone task)",
    )
    add_urdf(p, reads_result=True)
    p.set_defaults(func=cmd_export)
