"""The task (chapter 4): cavity (a cone or a segmented mesh), milling path, orientation, clearances, task files, sampling.

A :class:`TaskSpec` (from a TOML file or a preset, :meth:`TaskSpec.load`) samples
into a :class:`Task` of arrays (:meth:`TaskSpec.sample`). Uses :mod:`robosculpt.model`
only for rotations; imports neither meshcat nor matplotlib.
"""

from .._resources import preset_names, preset_path
from .cavity import Cone
from .cavity_mesh import CriticalStructure, MeshCavity
from .clearance import EdgeClearance, edge_clearance, prismatic_setpoint, prismatic_setpoint_rate
from .mesh_task import MeshTaskSpec
from .orientation import Angles, OrientationLaw
from .paths import Path, Raster, SideToSide, Spiral, UpAndDown, smoothstep
from .patient import BASE_PLANE_Z, PATIENT_KEYS, PatientModel
from .sampling import DesiredState, Task, forward_difference, forward_difference_omega
from .spec import DEFAULT_STROKE, PATH_KINDS, TaskSpec, load_task, with_rate
from .spec_protocol import AnyTaskSpec
from .tool import Tool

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
    "load_task",
    "with_rate",
    "preset_names",
    "preset_path",
    "DEFAULT_STROKE",
    "PATH_KINDS",
    "PatientModel",
    "PATIENT_KEYS",
    "BASE_PLANE_Z",
]
