"""The robot model (chapter 3, appendix D): DH tables, their URDF, design edits, Pinocchio.

Data flows DH table (:class:`DHTable`) -> URDF (:func:`dh_to_urdf`, edited by
:func:`edit_urdf`) -> :class:`Robot` (Pinocchio model, FK, Jacobians, limits) ->
J_aug and the manipulability measures (:func:`augment`, :func:`measures_batch`); the joints as
arrays for the maps' batched kernels (:class:`KinematicChain`).
Nothing here imports meshcat or matplotlib.
"""

from .chain import KinematicChain
from .collision import DEFAULT_MARGIN, GROUPS, CollisionScene, Environment, Obstacle
from .dh import CONTINUOUS_LIMIT, CONVENTIONS, JOINT_TYPES, DHJoint, DHTable, Placement, dh_transform
from .measures import JACOBIANS, Measures, augment, measures_batch
from .robot import Q_MID, JointLimits, Robot
from .rotations import (
    check_rotation,
    matrix_to_rpy,
    orientation_error,
    orientation_error_matrix_L,
    rot_x,
    rot_x_batch,
    rot_y,
    rot_z,
    rot_z_batch,
    rotation_angle,
    rotation_from_spec,
    rpy_to_matrix,
    skew,
)
from .urdf_edit import (
    GeometryNotMovedWarning,
    edit_urdf,
    is_generated,
    joint_origin,
    load_urdf,
    origin_xyz_rpy,
    save_urdf,
    set_base_placement,
    set_joint_limits,
    set_joint_origin,
    urdf_to_string,
)
from .urdf_gen import GENERATED_MARK, dh_to_urdf, write_urdf

__all__ = [
    "CollisionScene",
    "Environment",
    "Obstacle",
    "GROUPS",
    "DEFAULT_MARGIN",
    "CONVENTIONS",
    "CONTINUOUS_LIMIT",
    "JOINT_TYPES",
    "JACOBIANS",
    "Q_MID",
    "DHJoint",
    "DHTable",
    "Placement",
    "dh_transform",
    "dh_to_urdf",
    "write_urdf",
    "GENERATED_MARK",
    "Robot",
    "JointLimits",
    "KinematicChain",
    "Measures",
    "augment",
    "measures_batch",
    "edit_urdf",
    "is_generated",
    "GeometryNotMovedWarning",
    "load_urdf",
    "save_urdf",
    "urdf_to_string",
    "set_joint_origin",
    "set_joint_limits",
    "set_base_placement",
    "joint_origin",
    "origin_xyz_rpy",
    "rot_x",
    "rot_y",
    "rot_z",
    "rot_x_batch",
    "rot_z_batch",
    "rpy_to_matrix",
    "matrix_to_rpy",
    "skew",
    "orientation_error",
    "orientation_error_matrix_L",
    "rotation_angle",
    "check_rotation",
    "rotation_from_spec",
]
