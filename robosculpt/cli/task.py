"""``robosculpt task``: a task file or preset sampled into arrays."""

from __future__ import annotations

import argparse
import contextlib
import time
from typing import IO, Any

from ._common import EXIT_OK, Parser, SubParsers, add_urdf, load_robot, load_task_spec, print_table


def cmd_task(args: argparse.Namespace) -> int:
    """Sample the task, print its clearances and q7_d range, write TASK.npz."""
    from .. import schema
    from ..io import atomic_writer
    from ..model.provenance import RobotRecord
    from ..view.text import task_summary_rows

    robot = load_robot(args)
    spec = load_task_spec(args.task, args.rate).for_robot(robot)
    t0 = time.perf_counter()
    task = spec.sample()
    elapsed = time.perf_counter() - t0
    arrays = task.arrays()
    record = RobotRecord.of(robot)
    if record is not None:
        arrays.update(record.arrays())
    with contextlib.ExitStack() as stack:  # both files or neither: the CSV is renamed into place after the npz
        if args.csv is not None:
            write_pose_csv(stack.enter_context(atomic_writer(args.csv, "w")), task)
        schema.save(args.output, arrays)
    s = task.summary()
    print(f"task {spec.name}: {s['samples']} samples over {s['duration_s']:g} s at {s['rate_hz']:g} Hz ({elapsed * 1e3:.1f} ms)")
    print_table(task_summary_rows(task))
    if args.csv is not None:
        print(f"wrote {args.csv} ({task.n} poses)")
    print(f"wrote {args.output}")
    return EXIT_OK


def write_pose_csv(fh: IO[str], task: Any) -> None:
    """The timed tool-pose stream for a controller: t (s), position (m), tool axis z_d (unit), q7_d (m), layer."""
    import numpy as np

    from .. import schema

    layer = task.extras.get(schema.LAYER, np.zeros(task.n, dtype=np.int64))
    table = np.column_stack([task.t, task.p, task.R[:, :, 2], task.q7, layer])
    fh.write("t_s,x_m,y_m,z_m,axis_x,axis_y,axis_z,q7_m,layer\n")
    np.savetxt(fh, table, delimiter=",", fmt=["%.6f"] + ["%.9g"] * 7 + ["%d"])


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``task``."""
    p = sub.add_parser("task", help="sample a task (file or preset task1, task2, mastoid) into arrays")
    p.add_argument("task", metavar="FILE_OR_PRESET")
    p.add_argument("--rate", type=float, help="override the sampling rate (Hz)")
    add_urdf(p)
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.add_argument("--csv", metavar="POSES.csv", help="also write the timed tool poses (t, position, axis, q7_d, layer) as CSV")
    p.set_defaults(func=cmd_task, output_kind="file")
