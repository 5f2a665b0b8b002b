"""The registration's Monte Carlo check of a run: does the *achieved* burr path keep each critical margin when
the image is re-registered under fiducial noise (issue 24, item 4)?

:func:`run_registration_check` reads what a run records of its task's ``[registration]``
(:func:`~robosculpt.task.mesh.registered.registration_from_arrays`: the fiducials, the cavity and the structures
with their margins as given, back in image coordinates through ``image_frame``), takes the burr centres of
the run's q(t) by forward kinematics (:func:`~robosculpt.analysis.cut.simulate.achieved_poses`) and runs
:func:`~robosculpt.task.registration.registration_check` on them with the task's burr radius.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import schema
from ..errors import InvalidInput
from ..model.robot import Robot
from ..task.mesh.registered import registration_from_arrays
from ..task.registration import DEFAULT_DRAWS, RegistrationCheck, registration_check

__all__ = ["run_registration_check", "has_registration", "registration_summary"]


def has_registration(data: Mapping[str, Any] | None) -> bool:
    """Whether a run's (or task's) arrays record a ``[registration]``."""
    return data is not None and schema.REGISTRATION_IMAGE_POINTS in data


def run_registration_check(
    robot: Robot, data: Mapping[str, Any], *, draws: int = DEFAULT_DRAWS, seed: int = 0, source: str = "run"
) -> RegistrationCheck | None:
    """The registration check of a run's achieved path (module docstring); None when its task had no registration.

    Args:
        robot: The run's robot (its forward kinematics gives the burr's centres).
        data: The run's arrays (``t``, ``q`` and the task's, as ``robosculpt ik -o`` writes them).
        draws: Of fiducial noise (>= 10^4 for a report).
        seed: Of the draws.
        source: For messages.

    Raises:
        InvalidInput: the registration arrays are incomplete, the run has no tool dimensions, or its q does not
            fit the robot.
    """
    run = registration_from_arrays(data, source)
    if run is None:
        return None
    if schema.TOOL_DIMS not in data:
        raise InvalidInput("the run records no tool", field=f"{source}: {schema.TOOL_DIMS}", expected="a mesh task's run")
    from .cut.simulate import achieved_poses

    burr = float(np.asarray(data[schema.TOOL_DIMS], dtype=float)[schema.TOOL_DIM_NAMES.index("burr_radius")])
    _, centres, _ = achieved_poses(robot, data)
    return registration_check(run.fiducials, run.structures, run.cavity_mm, centres, burr, draws=draws, seed=seed)


def registration_summary(check: RegistrationCheck) -> dict[str, Any]:
    """The check's figures for a report's ``summary.json`` (m; probabilities in [0, 1])."""
    r = check.record
    return {
        "fiducials": len(r.registration.residuals),
        "fle_m": r.fle,
        "fre_m": r.fre,
        "expected_fre_m": r.expected_fre,
        "confidence": r.confidence,
        "tre_cavity_m": r.tre_cavity,
        "tre_cavity_largest_m": r.tre_cavity_largest,
        "sampled_tre_cavity_m": check.sampled_tre_cavity,
        "prediction_error": check.prediction_error,
        "draws": check.draws,
        "seed": check.seed,
        "critical": {
            m.name: {
                "margin_m": m.margin,
                "tre_m": m.tre,
                "sampled_tre_m": s,
                "k": m.k,
                "inflated_margin_m": m.inflated,
                "probability": c.probability,
                "stderr": c.stderr,
                "nominal_clearance_m": c.nominal_clearance,
            }
            for m, s, c in zip(r.margins, check.sampled_tre, check.checks, strict=True)
        },
    }
