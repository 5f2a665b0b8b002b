"""Registration of the image to the robot, and its error in the plan's margins (issue 24, item 4).

* :mod:`~robosculpt.task.registration.table`: the task file's ``[registration]`` (fiducials in the image,
  LPS mm, and at the robot, m; FLE; confidence) parsed and checked;
* :mod:`~robosculpt.task.registration.rigid`: the closed-form point-based rigid registration (Horn /
  Umeyama by SVD, the reflection refused), FRE and residuals;
* :mod:`~robosculpt.task.registration.tre`: Fitzpatrick, West & Maurer's predicted TRE (and its covariance);
* :mod:`~robosculpt.task.registration.margins`: critical margins inflated to ``margin + k TRE_rms``;
* :mod:`~robosculpt.task.registration.monte_carlo`: re-registration under sampled fiducial noise: the TRE,
  and the probability the planned path keeps each margin;
* :mod:`~robosculpt.task.registration.placement`: the image frame's rotation and origin at the robot
  (in place of ``[cavity] origin`` / ``rotation``);
* :mod:`~robosculpt.task.registration.check`: the report's figures: predicted and sampled TRE, each margin's
  probability, the weakest structure for the verdict.
"""

from .check import RegistrationCheck, registration_check
from .margins import InflatedMargin, MarginRecord, directional_factor, inflate_margins, margin_factor
from .monte_carlo import (
    DEFAULT_DRAWS,
    Draws,
    MarginCheck,
    draw_registrations,
    margin_probabilities,
    margin_probability,
    monte_carlo_tre,
    target_errors,
)
from .placement import placement, registration_from_table
from .rigid import REFLECTION_FACTOR, RigidRegistration, batched_rotations, register, register_fiducials
from .table import (
    COLLINEAR_TOLERANCE,
    DUPLICATE_DISTANCE,
    MIN_FIDUCIALS,
    Fiducials,
    RegistrationTable,
    check_fiducials,
    fiducials_from_table,
)
from .tre import FiducialLayout, StructureTRE, expected_fre, fiducial_layout, predicted_tre, structure_tre, tre_covariance

__all__ = [
    "RegistrationTable",
    "Fiducials",
    "fiducials_from_table",
    "check_fiducials",
    "MIN_FIDUCIALS",
    "COLLINEAR_TOLERANCE",
    "DUPLICATE_DISTANCE",
    "RigidRegistration",
    "register",
    "register_fiducials",
    "batched_rotations",
    "REFLECTION_FACTOR",
    "FiducialLayout",
    "fiducial_layout",
    "predicted_tre",
    "tre_covariance",
    "expected_fre",
    "StructureTRE",
    "structure_tre",
    "margin_factor",
    "directional_factor",
    "InflatedMargin",
    "MarginRecord",
    "inflate_margins",
    "Draws",
    "draw_registrations",
    "target_errors",
    "monte_carlo_tre",
    "MarginCheck",
    "margin_probability",
    "margin_probabilities",
    "DEFAULT_DRAWS",
    "placement",
    "registration_from_table",
    "RegistrationCheck",
    "registration_check",
]
