"""robosculpt: kinematics of RoBoSculpt, a redundant 7-DOF bone-milling robot.

The package follows the pipeline of the thesis, one subpackage per stage of the data:
:mod:`robosculpt.model` (DH table -> URDF -> Pinocchio), :mod:`robosculpt.task`
(cavity, path, orientation, clearances), :mod:`robosculpt.ik` (the closed-loop IK of
chapter 5), :mod:`robosculpt.analysis` (maps, placement, collisions),
:mod:`robosculpt.view` (text, figures, the 3-D scene: results only), and the
front-ends :mod:`robosculpt.report`, :mod:`robosculpt.studio` and :mod:`robosculpt.cli`.

The facade names below (``Robot``, ``TaskSpec``, ``solve``, ``OnlineIK``) are imported
on first use, so ``import robosculpt`` stays fast.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import (
    CollisionError,
    ConstraintError,
    ConvergenceError,
    DivergenceError,
    InfeasibleTask,
    InvalidInput,
    JointLimitViolation,
    ModelError,
    RobosculptError,
    SingularConfiguration,
    ViewerError,
)

if TYPE_CHECKING:
    from .ik import OnlineIK, solve
    from .model import Robot
    from .task import TaskSpec

from ._version import __version__

_FACADE = {"Robot": "model", "TaskSpec": "task", "solve": "ik", "OnlineIK": "ik"}

__all__ = [
    "Robot",
    "TaskSpec",
    "solve",
    "OnlineIK",
    "RobosculptError",
    "InvalidInput",
    "ModelError",
    "InfeasibleTask",
    "SingularConfiguration",
    "JointLimitViolation",
    "ConvergenceError",
    "DivergenceError",
    "CollisionError",
    "ConstraintError",
    "ViewerError",
    "__version__",
]


def __getattr__(name: str) -> Any:
    if name in _FACADE:
        import importlib

        return getattr(importlib.import_module(f".{_FACADE[name]}", __name__), name)
    raise AttributeError(f"module 'robosculpt' has no attribute {name!r}")
