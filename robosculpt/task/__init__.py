"""The task (chapter 4): cavity (a cone or a segmented mesh), milling path, orientation, clearances, task files, sampling.

A task file (or a preset) loads into a task specification (:func:`load_spec`: the cone's
:class:`TaskSpec` or a mesh's :class:`MeshTaskSpec`, both :class:`AnyTaskSpec`), which samples into a
:class:`Task` of arrays (``spec.sample()``). Layout: :mod:`~robosculpt.task.files` (the task file,
dispatching on ``[cavity] kind``), :mod:`~robosculpt.task.arrays` (the neutral arrays below every kind),
:mod:`~robosculpt.task.cone` (the thesis's cone), :mod:`~robosculpt.task.mesh` (mesh cavities),
:mod:`~robosculpt.task.patient` (the patient as obstacle). Uses :mod:`robosculpt.model` only for
rotations and limits; imports neither meshcat nor matplotlib.
"""

from .._resources import preset_names, preset_path
from .arrays import Angles, AnyTaskSpec, DesiredState, Task, forward_difference, forward_difference_omega
from .cone.cavity import Cone
from .cone.clearance import EdgeClearance, edge_clearance, prismatic_setpoint, prismatic_setpoint_rate, sphere_setpoint
from .cone.orientation import OrientationLaw
from .cone.paths import Path, Raster, SideToSide, Spiral, UpAndDown, smoothstep
from .cone.spec import DEFAULT_STROKE, TaskSpec, with_rate
from .cone.tables import PATH_KINDS
from .files import CAVITY_KINDS, load_spec, load_task, spec_from_dict
from .mesh.cavity import CriticalStructure, MeshCavity
from .mesh.spec import MeshTaskSpec
from .mesh.tool import Tool
from .patient import BASE_PLANE_Z, PATIENT_KEYS, PatientModel

__all__ = [
    "Cone",
    "MeshCavity",
    "CriticalStructure",
    "MeshTaskSpec",
    "AnyTaskSpec",
    "Tool",
    "EdgeClearance",
    "edge_clearance",
    "prismatic_setpoint",
    "prismatic_setpoint_rate",
    "sphere_setpoint",
    "Angles",
    "OrientationLaw",
    "Path",
    "SideToSide",
    "UpAndDown",
    "Spiral",
    "Raster",
    "smoothstep",
    "DesiredState",
    "Task",
    "TaskSpec",
    "forward_difference",
    "forward_difference_omega",
    "load_spec",
    "spec_from_dict",
    "load_task",
    "with_rate",
    "preset_names",
    "preset_path",
    "DEFAULT_STROKE",
    "PATH_KINDS",
    "CAVITY_KINDS",
    "PatientModel",
    "PATIENT_KEYS",
    "BASE_PLANE_Z",
]
