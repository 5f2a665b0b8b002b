"""``robosculpt ik``: a task tracked by the closed-loop IK (chapter 5)."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from .._validate import bounded_int
from ..errors import InvalidInput
from ._common import (
    EXIT_OK,
    EXIT_RUN_FAILED,
    EXIT_SAFETY,
    Parser,
    SubParsers,
    add_formulation,
    add_quiet,
    add_urdf,
    formulation_settings,
    load_robot,
    load_task_spec,
    print_table,
    run_spec_with_progress,
    stopped,
    vector,
)

#: Most initial guesses ``--starts`` may try (each is a damped-least-squares solve).
MAX_STARTS = 1000

if TYPE_CHECKING:
    import numpy as np

    from ..ik.qp import ConstrainedSettings
    from ..ik.result import IKResult
    from ..ik.settings import Gains
    from ..model.robot import Robot
    from ..task.arrays import AnyTaskSpec


def gains_of(args: argparse.Namespace, spec: AnyTaskSpec) -> Gains:
    """``--gains KP KO KQ``, ``--gain K`` or the task's ``[ik]`` gains."""
    from ..ik.settings import Gains, gains_from_task

    if args.gains is not None:
        return Gains.of(*args.gains)
    if args.gain is not None:
        return Gains.uniform(args.gain)
    return gains_from_task(spec)


#: |e| (m, rad) of a start beyond which the CLI says it is off the task's first pose.
START_TOLERANCE = 1e-6


def free_sphere(robot: Robot, result: IKResult, settings: ConstrainedSettings | None) -> np.ndarray | None:
    """The distance of frame 6 outside s_cl along a run whose clearance row is an inequality (else None)."""
    if settings is None or settings.clearance != "inequality":
        return None
    from ..ik.qp import sphere_clearance

    cone = result.task.cone
    return sphere_clearance(robot, result.q, cone.origin, cone.sphere_radius)


def cmd_ik(args: argparse.Namespace) -> int:
    """Initial configuration, integration, summary; RUN.npz (also when the run stops early: exit 3)."""
    from .. import schema
    from ..view.text import collision_text, failure_text, ik_summary_rows, registration_line, violation_lines

    robot = load_robot(args)
    spec = load_task_spec(args.task, args.rate)
    if args.q0 is not None and len(args.q0) != robot.nq:
        raise InvalidInput("needs one value per joint", field="--q0", value=len(args.q0), expected=str(robot.nq))
    if args.q0 is not None:
        robot.check_q(args.q0, field="--q0")
    if args.integrator is not None and not args.integrator.strip():
        raise InvalidInput("must not be empty", field="--integrator", value=args.integrator, expected="thesis or accurate")
    bounded_int(args.starts, "--starts", MAX_STARTS)
    formulation = formulation_settings(args, spec)
    run = run_spec_with_progress(
        args,
        robot,
        spec,
        integrator=args.integrator,
        gains=gains_of(args, spec),
        guess=args.q0,
        starts=args.starts,
        fallback="dls" if args.dls else None,
        **formulation,
    )
    init, result = run.initial, run.result
    arrays = result.arrays()
    arrays[schema.Q0] = init.q
    report = None
    if args.check_collisions:
        from ..analysis.collisions import collision_report

        report = collision_report(robot, result)
        arrays.update(report.arrays())
    schema.save(args.output, arrays)
    print(f"initial configuration: {vector(init.q)} (|e| = {init.residual:.1e}, {init.iterations} iterations)")
    if init.residual > START_TOLERANCE:
        sys.stderr.write(
            f"robosculpt: note: the start is |e| = {init.residual:.2g} (m, rad) off the task's first pose: a task is "
            "placed in the robot's base frame ([cone] or [cavity] origin and rotation; README, 'another robot')\n"
        )
    settings = formulation.get("constrained")
    print_table(ik_summary_rows(result, settings, free_sphere(robot, result, settings)))
    registered = registration_line(result.task.extras)
    if registered is not None:
        print(f"registration: {registered}")
    if report is not None:
        print(collision_text(report))
    print(f"wrote {args.output}")
    if result.failure is not None:
        stopped(f"{failure_text(result.failure)}; {result.n} samples kept in {args.output}")
        return EXIT_RUN_FAILED
    if report is not None and not report.ok:
        for line in violation_lines(report, "m"):
            sys.stderr.write(f"robosculpt: {line}\n")
        return EXIT_SAFETY
    return EXIT_OK


def add_commands(sub: SubParsers[Parser]) -> None:
    """Register ``ik``."""
    p = sub.add_parser("ik", help="closed-loop IK of a task (initial configuration, integration, summary)")
    p.add_argument("task", metavar="FILE_OR_PRESET")
    add_urdf(p)
    gains = p.add_mutually_exclusive_group()
    gains.add_argument("--gain", type=float, help="one gain K for Kp = Ko = Kq (0: open loop)")
    gains.add_argument("--gains", type=float, nargs=3, metavar=("KP", "KO", "KQ"), help="the three gains")
    p.add_argument("--integrator", help="thesis (forward Euler, (5.39)) or accurate (RK4, exact rates)")
    add_formulation(p)
    p.add_argument("--rate", type=float, help="override the task's rate (Hz), e.g. 100 for the accurate integrator")
    p.add_argument("--q0", type=float, nargs="+", metavar="Q", help="initial guess for the initial configuration")
    p.add_argument("--starts", type=int, default=1, help="multi-start count for the initial configuration")
    p.add_argument("--dls", action="store_true", help="continue through near-singularities with damped least squares")
    p.add_argument("--check-collisions", action="store_true", help="also compute arm-patient and self distances")
    add_quiet(p)
    p.add_argument("-o", "--output", required=True, help=".npz file to write")
    p.set_defaults(func=cmd_ik, output_kind="file")
