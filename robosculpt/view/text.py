"""Every table and message the CLI and the report print, in one place.

Rows are ``(label, value)`` pairs; :func:`table` lays them out for a terminal,
:mod:`robosculpt.report` as HTML. Numbers keep the digits the thesis's
figures are compared at (``.4g`` vectors, ``.3e`` errors).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import schema
from .._validate import instance_of, numeric_array, shown_value
from ..errors import InvalidInput
from ..task.mesh.distance_field import CRITICAL_REACH

if TYPE_CHECKING:
    from ..analysis.collisions import CollisionReport
    from ..analysis.verdict import Check, Verdict
    from ..ik import ConstrainedSettings
    from ..ik.failure import Failure
    from ..ik.result import IKResult
    from ..task.arrays import Task

__all__ = [
    "format_vector",
    "table",
    "failure_text",
    "ik_summary_rows",
    "collision_rows",
    "collision_text",
    "violation_lines",
    "task_summary_rows",
    "verdict_lines",
    "verdict_rows",
    "cut_rows",
]

Rows = list[tuple[str, str]]


def format_vector(a: npt.ArrayLike, fmt: str = "{: .4g}") -> str:
    """``[ 1, 0.5, ...]`` with 4 significant digits: the summary tables' vectors."""
    a = numeric_array(a, "a", "must be numbers (a scalar, a vector or an array)")
    return "[" + ", ".join(fmt.format(x) for x in np.ravel(a)) + "]"


def table(rows: Sequence[tuple[str, str]]) -> str:
    """Rows as an indented two-column text table."""
    instance_of(rows, (list, tuple), "rows", "a list of (label, value) pairs")
    for i, row in enumerate(rows):
        if not (isinstance(row, tuple) and len(row) == 2 and all(isinstance(x, str) for x in row)):
            raise InvalidInput("must be a (label, value) pair of strings", field=f"rows[{i}]", value=shown_value(row))
    if not rows:
        return ""
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def failure_text(failure: Failure) -> str:
    """The one wording of a stopped run: ``<why> at t = <time> s (sample <index>)``."""
    return f"{failure.message} at t = {failure.time:.6g} s (sample {failure.index})"


def ik_summary_rows(result: IKResult, settings: ConstrainedSettings | None = None, sphere: np.ndarray | None = None) -> Rows:
    """(label, value) rows of an IK result's summary table (CLI and report).

    A constrained run's freed degrees of freedom (``settings``) are not reported as errors: with
    ``rows = axis`` the tool axis's error replaces the orientation error (the burr's spin is free), with
    ``rows = position`` the orientation is free; with a clearance other than ``equality`` the distance of
    frame 6 outside the clearance sphere (``sphere``, m per sample) replaces the prismatic error.
    """
    s = result.summary()
    x = result.extras
    rows_kind = settings.rows if settings is not None else "full"
    clearance = settings.clearance if settings is not None else "equality"
    if rows_kind == "axis" and schema.ERR_AXIS in x:
        k = int(np.argmax(x[schema.ERR_AXIS]))
        ori = ("max tool-axis error", f"{x[schema.ERR_AXIS][k]:.3e} rad at t = {result.t[k]:.4g} s (rows axis: the spin is free)")
    elif rows_kind == "position":
        ori = ("orientation", "free (rows position: not tracked)")
    else:
        ori = ("max orientation error", f"{s['max_err_ori_rad']:.3e} rad at t = {s['t_max_err_ori_s']:.4g} s")
    if clearance == "equality":
        prismatic = ("max prismatic error", f"{s['max_err_prismatic_m']:.3e} m")
    elif sphere is not None and clearance == "inequality":
        k = int(np.argmin(sphere))
        prismatic = (
            "min distance outside s_cl",
            f"{sphere[k]:.3e} m at t = {result.t[k]:.4g} s (frame 6 beyond the clearance sphere; the set-point is free)",
        )
    else:
        prismatic = ("prismatic set-point", f"free (clearance {clearance})")
    rows = [
        ("task / integrator", f"{s['task']} / {s['integrator']} at {s['rate_hz']:g} Hz, {s['samples']} samples"),
        (
            "gains Kp, Ko, Kq",
            f"{format_vector(result.gains.position)}, {format_vector(result.gains.orientation)}, {result.gains.prismatic:g}",
        ),
        ("max position error", f"{s['max_err_pos_m']:.3e} m at t = {s['t_max_err_pos_s']:.4g} s"),
        ori,
        prismatic,
        ("joint min", format_vector(s["q_min"])),
        ("joint max", format_vector(s["q_max"])),
        ("max |qdot|", format_vector(s["max_abs_qdot"])),
        ("max |qddot|", format_vector(s["max_abs_qddot"])),
        ("min sigma(J_aug), min mu1", f"{s['min_sigma']:.4g}, {s['min_mu1']:.4g}"),
        ("time per step", f"{s['step_time_us']:.2f} us (loop {s['total_time_s']:.3f} s)"),
    ]
    if settings is not None:
        rows.insert(1, ("formulation", formulation_text(settings)))
    if "alpha" in x:  # a constrained run (a thesis run may record only its mesh head)
        rows.append(("path speed alpha (min), path end", f"{x['alpha'].min():.4g}, {x['path_time'][-1]:.6g} s"))
        if rows_kind != "axis":
            rows.append(("max tool-axis error", f"{x['err_axis'].max():.3e} rad"))
        rows.append(("max task-row residual", f"{x['task_residual'].max():.3e} (m/s, rad/s; least squares)"))
        dists = [(g, float(x[f"min_distance_{g}"].min())) for g in ("arm_head", "arm_table", "self")]
        text = ", ".join(f"{g} {d * 1e3:.2f} mm" for g, d in dists if np.isfinite(d))
        rows.append(("min distance, dampers (lower bounds)", text or "no pair within the influence distance"))
    if s["dls_samples"]:
        rows.append(("DLS fallback used", f"{s['dls_samples']} samples"))
    if result.failure is not None:
        rows.append(("RUN STOPPED", failure_text(result.failure)))
    return rows


def formulation_text(settings: ConstrainedSettings) -> str:
    """``constrained: rows axis, clearance inequality, collisions on[, locked ...]`` of a run's settings."""
    locks = ", ".join(k if v is None else f"{k}={v:g}" for k, v in settings.locked.items())
    return (
        f"constrained: rows {settings.rows}, clearance {settings.clearance}, collisions {'on' if settings.collisions else 'off'}"
        + (f", locked {locks}" if locks else "")
        + (f"; free: {', '.join(settings.freed())}" if settings.freed() else "")
    )


def collision_rows(report: CollisionReport, unit: str = "mm") -> Rows:
    """(label, value) rows of a :class:`~robosculpt.analysis.CollisionReport`, distances in m or mm."""
    margin = f"{report.margin * 1e3:g} mm" if unit == "mm" else f"{report.margin:g} m"
    rows = [("collision checks", f"every {report.stride} samples, margin {margin}")]
    rows += [(f"min distance {s.group}", s.describe(unit)) for s in report.summaries()]
    return rows


def collision_text(report: CollisionReport) -> str:
    """What ``robosculpt collisions`` and ``ik --check-collisions`` print (distances in m)."""
    lines = [
        f"collisions (every {report.stride} samples, margin {report.margin:g} m, "
        f"{report.seconds_per_config * 1e6:.1f} us per configuration):"
    ]
    lines += [f"  {s.group:10s} min {s.describe('m')}" for s in report.summaries()]
    return "\n".join(lines)


def violation_lines(report: CollisionReport, unit: str = "mm") -> list[str]:
    """One line per pair group below the margin (the report's warnings on stderr)."""
    return [f"collision margin violated ({s.group}): {s.describe(unit)}" for s in report.summaries() if not s.ok]


def verdict_lines(verdict: Verdict) -> list[str]:
    """``verdict: <status>: <reason>`` and one ``not checked`` line per check that did not run."""
    return [f"verdict: {verdict.line()}"] + [f"  not checked: {c.name} ({c.reason})" for c in verdict.not_run]


def verdict_rows(verdict: Verdict) -> Rows:
    """The verdict as the first rows of a report: the verdict, every check that ran, those that did not."""
    rows = [("VERDICT", verdict.line())]
    for c in verdict.checks:
        if c.ran and c.probability:
            rows.append((f"check {c.name}", f"{c.detail}; {'ok' if c.ok else 'BELOW the confidence'}"))
        elif c.ran and c.goal:
            state = "met" if c.ok else f"MISSED, first at t = {c.first_violation:.6g} s"
            rows.append(
                (f"check {c.name}", f"max {c.value or 0.0:.3g} at t = {c.time:.6g} s ({c.detail}), goal {c.limit:g}; {state}")
            )
        elif c.ran and (c.worst_only or not np.isfinite(c.value or 0.0)):
            rows.append((f"check {c.name}", _cut_check_text(c)))
        elif c.ran:
            state = "ok" if c.ok else f"VIOLATED, first at t = {c.first_violation:.6g} s"
            rows.append(
                (
                    f"check {c.name}",
                    f"min {(c.value or 0.0) * 1e3:.3f} mm at t = {c.time:.6g} s ({c.detail}), limit "
                    f"{(c.limit or 0.0) * 1e3:g} mm; {state}",
                )
            )
    not_run = "; ".join(f"{c.name} ({c.reason})" for c in verdict.not_run)
    if not_run:
        rows.append(("checks not run", not_run))
    return rows


def _cut_check_text(c: Check) -> str:
    """A cut's check (only its worst time known): its worst value, or that no removed bone came near a structure."""
    state = "ok" if c.ok else "VIOLATED"
    if not np.isfinite(c.value or 0.0):
        return f"no removed bone within reach ({c.detail}), limit {(c.limit or 0.0) * 1e3:g} mm; {state}"
    at = f" at t = {c.time:.6g} s" if c.time is not None else ""
    which = "max" if c.upper else "min"
    return f"{which} {(c.value or 0.0) * 1e3:.3f} mm{at} ({c.detail}), limit {(c.limit or 0.0) * 1e3:g} mm; {state}"


def task_summary_rows(task: Task) -> Rows:
    """(label, value) rows of a sampled task (``robosculpt task``)."""
    s = task.summary()
    return [
        ("min edge clearance d_cl", f"{s['min_edge_clearance_m']:.6g} m"),
        ("min crossing depth k_cl", f"{s['min_crossing_depth_m']:.6g} m"),
        ("q7_d range", f"{s['q7_min_m']:.6g} .. {s['q7_max_m']:.6g} m"),
        ("sphere radius s_cl", f"{s['sphere_radius_m']:.6g} m"),
    ] + mesh_task_rows(task)


def critical_text(clearance: np.ndarray) -> str:
    """The smallest critical clearance, or that no critical structure is within the distance field's reach."""
    if not np.isfinite(clearance).any():
        return f"none: no critical structure within {CRITICAL_REACH * 1e3:g} mm of the cavity's grid"
    return f"{float(clearance.min()):.6g} m (burr and shaft surfaces, beyond the margin)"


def registration_line(e: Mapping[str, Any]) -> str | None:
    """FRE and the predicted TRE (cavity, each structure; mm) of a task placed by ``[registration]``, else None."""
    if schema.REGISTRATION_FIGURES not in e:
        return None
    fig = dict(zip(schema.REGISTRATION_FIGURE_NAMES, np.asarray(e[schema.REGISTRATION_FIGURES], dtype=float), strict=True))
    parts = [
        f"{len(np.asarray(e[schema.REGISTRATION_IMAGE_POINTS]))} fiducials, FRE {fig['fre'] * 1e3:.3f} mm "
        f"(expected {fig['expected_fre'] * 1e3:.3f} mm), TRE {fig['tre_cavity'] * 1e3:.3f} mm at the cavity"
    ]
    if schema.CRITICAL_REGISTRATION in e:
        cols = schema.CRITICAL_REGISTRATION_NAMES
        names = [str(n) for n in np.asarray(e[schema.CRITICAL_NAMES]).ravel()]
        inflated = np.asarray(e[schema.CRITICAL_MARGINS], dtype=float).ravel()
        for name, row, m in zip(names, np.asarray(e[schema.CRITICAL_REGISTRATION], dtype=float), inflated, strict=True):
            parts.append(
                f"{row[cols.index('tre')] * 1e3:.3f} mm at {name} (margin {row[cols.index('margin')] * 1e3:.3f} mm + "
                f"{row[cols.index('k')]:.3f} TRE = {m * 1e3:.3f} mm)"
            )
    return ", ".join(parts)


def mesh_task_rows(task: Task) -> Rows:
    """The rows of a mesh task (issue 14): layers, shaft and critical clearances, coverage; [] for a cone task."""
    e = task.extras
    if schema.LAYER not in e:
        return []
    rows = [
        ("layers", f"{int(e[schema.LAYER].max())}, path {float(np.linalg.norm(np.diff(task.p, axis=0), axis=1).sum()):.4g} m"),
        ("min shaft clearance", f"{float(e[schema.SHAFT_CLEARANCE].min()):.6g} m (the shaft's surface to the bone)"),
        ("min critical clearance", critical_text(np.asarray(e[schema.CRITICAL_CLEARANCE]))),
    ]
    coverage = getattr(task.spec, "coverage", None)
    if coverage is not None:
        rows.append(("volume within the burr's reach", f"{coverage(task.p):.1%}"))
    from ..task.mesh.spec import MeshTaskSpec

    if isinstance(task.spec, MeshTaskSpec) and task.spec.engagement is not None:
        from ..task.mesh.feed_report import feed_report

        report = feed_report(task.spec)
        rows += report.rows() if report is not None else []
    line = registration_line(e)
    return rows + ([("registration", line)] if line is not None else []) + left_rows(e)


def left_rows(e: Any) -> Rows:
    """What a mesh task left (rest machining): per layer the burr region's area left out and why, and the volume
    below the deepest layer; one row "nothing" when it left nothing."""
    if schema.LAYER_LEFT not in e:
        return []
    left = np.asarray(e[schema.LAYER_LEFT], dtype=float).reshape(-1, len(schema.LEFT_CAUSES))
    rows: Rows = []
    for k, row in enumerate(left, start=1):
        parts = [f"{a * 1e6:.3g} mm^2 {c}" for a, c in zip(row, schema.LEFT_CAUSES, strict=True) if a > 1e-12]
        if parts:
            rows.append((f"left in layer {k}", ", ".join(parts) + " (of the burr centre's region)"))
    below = float(np.asarray(e.get(schema.UNREACHED_VOLUME, 0.0)))
    if below > 0:
        rows.append(("left below the deepest layer", f"{below * 1e9:.3g} mm^3 (below the burr's deepest reach)"))
    return rows or [("left", "nothing: every layer's burr region is milled")]


def _mm3(volume: float) -> str:
    return f"{volume * 1e9:.4g} mm^3"


def cut_rows(cut: Mapping[str, Any], tolerance: float) -> Rows:
    """The rows of a simulated cut (a ``cut`` file's arrays, ``robosculpt simulate`` and the report): what is
    left uncut, the overcut (``tolerance`` m), each critical structure, the shaft, the engagement, the time."""
    f = {k: np.asarray(v) for k, v in cut.items()}
    t, rate = f[schema.T].astype(float), f[schema.ENGAGEMENT].astype(float) * 1e9
    point = ", ".join(f"{1e3 * v:.2f}" for v in f[schema.MAX_OVERCUT_POINT])
    g = float(f[schema.MAX_OVERCUT])
    rows = [
        (
            "cavity left uncut",
            f"{float(f[schema.UNCUT_FRACTION]):.2%} of the cavity ({_mm3(float(f[schema.CAVITY_VOLUME]))}), "
            f"{float(f[schema.UNCUT_REACHABLE_FRACTION]):.2%} of the part the burr reaches "
            f"({_mm3(float(f[schema.REACHABLE_VOLUME]))})",
        ),
        (
            "overcut",
            f"{_mm3(float(f[schema.OVERCUT_VOLUME]))}, max {g * 1e3:.3f} mm at ({point}) mm, t = "
            f"{float(f[schema.MAX_OVERCUT_TIME]):.6g} s (tolerance {tolerance * 1e3:g} mm)"
            if g > 0
            else f"none (tolerance {tolerance * 1e3:g} mm)",
        ),
    ]
    margins = f[schema.CRITICAL_MARGINS].astype(float).ravel()
    for name, margin, d, at in zip(
        f[schema.CRITICAL_NAMES].ravel(),
        margins,
        f[schema.MIN_CRITICAL_DISTANCE].ravel(),
        f[schema.MIN_CRITICAL_TIME].ravel(),
        strict=True,
    ):
        text = f"{float(d) * 1e3:.3f} mm at t = {float(at):.6g} s" if np.isfinite(d) else "no removed bone within reach"
        rows.append((f"removed bone to {name}", f"{text} (margin {margin * 1e3:g} mm)"))
    first = float(f[schema.SHAFT_FIRST_TIME])
    depth, volume = float(f[schema.MAX_SHAFT_DEPTH]), float(f[schema.SHAFT_CUT_VOLUME])
    shaft = (
        "never cuts bone"
        if depth <= 0 and volume <= 0
        else f"cuts {_mm3(volume)}, {depth * 1e3:.3f} mm deep, first at t = {first:.6g} s"
    )
    rows.append(("shaft", shaft))
    # the first sample's rate is the ball already in the bone where the path starts (a plunge): said apart
    plunge = float(rate[0] * (t[1] - t[0])) if t.size > 1 else 0.0
    body = rate[1:]
    cutting = body[body > 0]
    if plunge > 0:
        rows.append(("engagement at the start", f"{plunge:.4g} mm^3 in the first step (the burr starts in the bone)"))
    if cutting.size:
        k = 1 + int(np.argmax(body))
        rows.append(
            (
                "engagement",
                f"peak {rate[k]:.4g} mm^3/s at t = {t[k]:.6g} s, median {float(np.median(cutting)):.4g} mm^3/s "
                f"(over the {cutting.size} of {body.size} later samples that cut)",
            )
        )
    else:
        rows.append(("engagement", "the burr removes nothing"))
    rows.append(
        (
            "simulation",
            f"{t.size} samples at {float(f[schema.CUT_VOXEL]) * 1e3:g} mm voxels in {float(f[schema.CUT_SECONDS]):.2f} s",
        )
    )
    return rows
