"""The report's summary figures (``summary.json``): the simulated cut's, a mesh task's, a constrained run's freed
degrees of freedom, and what the verdict reads from a run (:mod:`robosculpt.report.write`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import schema
from ..analysis.verdict import OVERCUT_TOLERANCE
from ..ik import ConstrainedSettings
from ..ik.result import IKResult

__all__ = [
    "jsonable",
    "finite_or_none",
    "cut_summary",
    "task_arrays",
    "reached_time",
    "stop_reason",
    "drop_freed_errors",
    "mesh_summary",
]


def jsonable(value: Any) -> Any:
    """NumPy arrays and scalars as JSON's lists and numbers; anything else as it is."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def finite_or_none(x: Any) -> float | None:
    """x as a float, None where it is not finite (JSON has no inf)."""
    x = float(x)
    return x if np.isfinite(x) else None


def cut_summary(cut: dict[str, np.ndarray]) -> dict[str, Any]:
    """The simulated cut's figures (m, m^3, s; None where infinite: never, or nothing near)."""
    rate = np.asarray(cut[schema.ENGAGEMENT], dtype=float)
    cutting = rate[rate > 0]
    names = [str(n) for n in np.asarray(cut[schema.CRITICAL_NAMES]).ravel()]
    return {
        "voxel_m": float(cut[schema.CUT_VOXEL]),
        "cavity_volume_m3": float(cut[schema.CAVITY_VOLUME]),
        "reachable_volume_m3": float(cut[schema.REACHABLE_VOLUME]),
        "uncut_fraction": float(cut[schema.UNCUT_FRACTION]),
        "uncut_reachable_fraction": float(cut[schema.UNCUT_REACHABLE_FRACTION]),
        "layer_uncut_fraction": np.asarray(cut[schema.LAYER_UNCUT_FRACTION], dtype=float).tolist(),
        "overcut_volume_m3": float(cut[schema.OVERCUT_VOLUME]),
        "max_overcut_m": float(cut[schema.MAX_OVERCUT]),
        "max_overcut_point_m": np.asarray(cut[schema.MAX_OVERCUT_POINT], dtype=float).tolist(),
        "max_overcut_time_s": finite_or_none(cut[schema.MAX_OVERCUT_TIME]),
        "overcut_tolerance_m": OVERCUT_TOLERANCE,
        "critical": {
            name: {"min_distance_m": finite_or_none(d), "margin_m": float(m), "time_s": finite_or_none(t)}
            for name, d, m, t in zip(
                names, cut[schema.MIN_CRITICAL_DISTANCE], cut[schema.CRITICAL_MARGINS], cut[schema.MIN_CRITICAL_TIME], strict=True
            )
        },
        "shaft_cut_volume_m3": float(cut[schema.SHAFT_CUT_VOLUME]),
        "max_shaft_depth_m": float(cut[schema.MAX_SHAFT_DEPTH]),
        "shaft_first_time_s": finite_or_none(cut[schema.SHAFT_FIRST_TIME]),
        "peak_engagement_m3_s": float(rate.max()) if rate.size else 0.0,
        "median_engagement_m3_s": float(np.median(cutting)) if cutting.size else 0.0,
        "seconds": float(cut[schema.CUT_SECONDS]),
    }


def task_arrays(result: IKResult) -> dict[str, np.ndarray]:
    """The task's times and clearances, for :func:`robosculpt.analysis.verdict.judge`."""
    task = result.task
    return {schema.T: task.t, schema.EDGE_CLEARANCE: task.edge_clearance, **task.extras}


def reached_time(result: IKResult) -> float:
    """The last path time (s) the run reached (the constrained run's path time, else its last time)."""
    return float(result.extras[schema.PATH_TIME][-1]) if schema.PATH_TIME in result.extras else float(result.t[-1])


def stop_reason(result: IKResult) -> str | None:
    from ..view.text import failure_text

    return None if result.failure is None else failure_text(result.failure)


def drop_freed_errors(
    summary: dict[str, Any], settings: ConstrainedSettings, result: IKResult, sphere: np.ndarray | None
) -> None:
    """A constrained run's freed degrees of freedom are not errors: their error keys are replaced by the
    tool-axis error (rows axis) and the distance outside the clearance sphere (clearance inequality)."""
    summary["free"] = settings.freed()
    if settings.rows != "full":
        summary.pop("max_err_ori_rad", None)
        summary.pop("t_max_err_ori_s", None)
    if settings.rows == "axis" and "err_axis" in result.extras:
        summary["max_err_axis_rad"] = float(result.extras[schema.ERR_AXIS].max())
    if settings.clearance != "equality":
        summary.pop("max_err_prismatic_m", None)
    if sphere is not None:
        summary["min_sphere_clearance_m"] = float(sphere.min())


def mesh_summary(result: IKResult) -> dict[str, Any]:
    """A mesh task's clearances and coverage (the figures ``robosculpt task`` prints), {} for a cone task."""
    task = result.task
    e = task.extras
    if schema.LAYER not in e:
        return {}
    crit = np.asarray(e[schema.CRITICAL_CLEARANCE])
    out: dict[str, Any] = {
        "layers": int(e[schema.LAYER].max()),
        "min_shaft_clearance_m": float(e[schema.SHAFT_CLEARANCE].min()),
        "min_critical_clearance_m": float(crit.min()) if np.isfinite(crit).any() else None,
        "min_rim_clearance_m": float(task.edge_clearance.min()),
    }
    coverage = getattr(task.spec, "coverage", None)
    if coverage is not None:
        out["coverage"] = float(coverage(task.p))
    return {"mesh_task": out}
