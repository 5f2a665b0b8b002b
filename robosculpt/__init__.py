"""robosculpt: kinematics of RoBoSculpt, a redundant 7-DOF bone-milling robot.

The package follows the pipeline of the thesis: a DH table (:mod:`robosculpt.dh`)
becomes a URDF loaded by Pinocchio (:mod:`robosculpt.model`); a task
(:mod:`robosculpt.tasks`) is tracked by the closed-loop inverse kinematics of
chapter 5 (:mod:`robosculpt.ik`).
"""

from .errors import (
    CollisionError,
    ConvergenceError,
    DivergenceError,
    InfeasibleTask,
    InvalidInput,
    JointLimitViolation,
    ModelError,
    RobosculptError,
    SingularConfiguration,
)

__version__ = "0.1.0"

__all__ = [
    "RobosculptError",
    "InvalidInput",
    "ModelError",
    "InfeasibleTask",
    "SingularConfiguration",
    "JointLimitViolation",
    "ConvergenceError",
    "DivergenceError",
    "CollisionError",
    "__version__",
]
