"""The names of the arrays of every result file, so that no writer or reader spells a literal.

A name says nothing of an array's shape, unit or type: each kind declares those once, in
:mod:`robosculpt.schema.kinds`. Six kinds of ``.npz`` file come out of the CLI; each carries ``result_kind``:

* ``task`` (``robosculpt task``): the sampled desired task of chapter 4;
* ``run`` (``robosculpt ik``, ``report``'s ``run.npz``): the IK result of chapter 5, plus the
  task's arrays (those that clash are prefixed ``task_``), and the collision distances when
  they were computed;
* ``map`` (``robosculpt manipulability``): sampled configurations and their measures (chapter 6);
* ``placement`` (``robosculpt placement -o``): mu1 and |qdot| along the run at each placement;
* ``cut`` (``robosculpt simulate``, ``report``'s ``cut.npz``): what the burr and the shaft remove along a run's
  achieved tool poses, judged against the cavity, the bone and the critical structures (issue 23);
* ``trajectory``: a bare joint trajectory (``t``, ``q``, and the robot's record), of any robot, which
  ``view`` and ``collisions`` read like a run.

Files written before ``result_kind`` existed are recognised by their required arrays.
"""

from __future__ import annotations

from ..errors import InvalidInput

__all__ = [
    "KIND",
    "ROBOT_URDF",
    "ROBOT_SHA256",
    "ROBOT_TOOL_FRAME",
    "ROBOT_SOURCE",
    "ROBOT_PACKAGE_DIRS",
    "VERSION",
    "SOFTWARE_VERSIONS",
    "PROVENANCE",
    "PATIENT_CENTRE",
    "PATIENT_ROTATION",
    "PATIENT_SEMI_AXES",
    "PATIENT_MARGIN",
    "PATIENT_TABLE_CENTRE",
    "PATIENT_TABLE_SIZE",
    "PATIENT_HEAD_VERTICES",
    "PATIENT_HEAD_FACES",
    "PATIENT_HEAD_SHA256",
    "PATIENT_HEAD_SOURCE",
    "T",
    "P",
    "R",
    "V",
    "W",
    "Q7",
    "Q7DOT",
    "W_EXACT",
    "Q7DOT_EXACT",
    "EDGE_CLEARANCE",
    "CROSSING_DEPTH",
    "THETA",
    "PHI",
    "ALPHA",
    "TASK_NAME",
    "LAYER",
    "SHAFT_CLEARANCE",
    "CRITICAL_CLEARANCE",
    "SPHERE_CENTRE",
    "SPHERE_RADIUS",
    "CAVITY_VERTICES",
    "CAVITY_FACES",
    "CAVITY_FRAME",
    "IMAGE_FRAME",
    "TOOL_DIMS",
    "TOOL_DIM_NAMES",
    "LAYER_HEIGHTS",
    "CAVITY_SKULL",
    "CAVITY_BAND",
    "LAYER_LEFT",
    "LEFT_CAUSES",
    "UNREACHED_VOLUME",
    "CUT_VOXEL",
    "BURR_CENTRE",
    "TOOL_AXIS",
    "ENGAGEMENT",
    "CAVITY_VOLUME",
    "REACHABLE_VOLUME",
    "UNCUT_VOLUME",
    "UNCUT_FRACTION",
    "UNCUT_REACHABLE_FRACTION",
    "LAYER_UNCUT_FRACTION",
    "OVERCUT_VOLUME",
    "MAX_OVERCUT",
    "MAX_OVERCUT_POINT",
    "MAX_OVERCUT_TIME",
    "MIN_CRITICAL_DISTANCE",
    "MIN_CRITICAL_TIME",
    "SHAFT_CUT_VOLUME",
    "MAX_SHAFT_DEPTH",
    "SHAFT_FIRST_TIME",
    "WALL_THICKNESS",
    "REMOVED_VERTICES",
    "REMOVED_FACES",
    "RESIDUAL_VERTICES",
    "RESIDUAL_FACES",
    "RESIDUAL_THICKNESS",
    "CUT_SOURCE",
    "CUT_SECONDS",
    "CUT_KEEPS_OF_TASK",
    "CRITICAL_VERTICES",
    "CRITICAL_FACES",
    "CRITICAL_FACE_OWNER",
    "CRITICAL_MARGINS",
    "CRITICAL_NAMES",
    "SEGMENT_ROLES",
    "SEGMENT_NAMES",
    "SEGMENT_FILES",
    "SEGMENT_SHA256",
    "REGISTRATION_IMAGE_POINTS",
    "REGISTRATION_ROBOT_POINTS",
    "REGISTRATION_RESIDUALS",
    "REGISTRATION_FIGURES",
    "REGISTRATION_FIGURE_NAMES",
    "CRITICAL_REGISTRATION",
    "CRITICAL_REGISTRATION_NAMES",
    "CONE_ORIGIN",
    "CONE_ROTATION",
    "CONE_DIMS",
    "CONE",
    "Q",
    "QDOT",
    "QDDOT",
    "ERR_POS",
    "ERR_ORI",
    "ERR_PRISMATIC",
    "SIGMA",
    "MANIPULABILITY",
    "CONDITION",
    "DLS_ACTIVE",
    "TASK_T",
    "GAINS",
    "INTEGRATOR",
    "STEP_TIME",
    "Q0",
    "FAILURE_KIND",
    "FAILURE_INDEX",
    "FAILURE_TIME",
    "FAILURE_MESSAGE",
    "TASK_PREFIX",
    "SPEED_SCALE",
    "PATH_TIME",
    "ERR_AXIS",
    "TASK_RESIDUAL",
    "ACTIVE",
    "COLLISION_T",
    "COLLISION_MARGIN",
    "MIN_DISTANCE_PREFIX",
    "SPACE",
    "POSITION",
    "ROTATION",
    "Z_AXIS",
    "MU1",
    "MU2",
    "MU3",
    "INDEX",
    "JACOBIAN",
    "ENGINE",
    "DRAWN",
    "SECONDS",
    "Q_MID",
    "DQ",
    "GRID_MEAN",
    "GRID_MIN",
    "GRID_COUNT",
    "GRID_ORIGIN",
    "GRID_RESOLUTION",
    "LABELS",
    "ORIGIN_I",
    "T_I",
    "MU1_I",
    "QDOT_NORM_I",
    "PLACEMENT_STEMS",
    "min_distance",
    "placement_array",
]

# ---------------------------------------------------------------- the kind marker
KIND = "result_kind"

# ---------------------------------------------------------------- provenance (every file)
ROBOT_URDF = "robot_urdf"
ROBOT_SHA256 = "robot_sha256"
ROBOT_TOOL_FRAME = "robot_tool_frame"
ROBOT_SOURCE = "robot_source"
ROBOT_PACKAGE_DIRS = "robot_package_dirs"
VERSION = "robosculpt_version"
SOFTWARE_VERSIONS = "software_versions"  # "name version" of robosculpt and its numerical stack, one a row
PROVENANCE = (ROBOT_URDF, ROBOT_SHA256, ROBOT_TOOL_FRAME, ROBOT_SOURCE, ROBOT_PACKAGE_DIRS, VERSION, SOFTWARE_VERSIONS)

# ---------------------------------------------------------------- the patient a run was checked against
PATIENT_CENTRE = "patient_centre"
PATIENT_ROTATION = "patient_rotation"
PATIENT_SEMI_AXES = "patient_semi_axes"
PATIENT_MARGIN = "patient_margin"
PATIENT_TABLE_CENTRE = "patient_table_centre"
PATIENT_TABLE_SIZE = "patient_table_size"
PATIENT_HEAD_VERTICES = "patient_head_vertices"  # a mesh head (issue 24): its surface in the world, m
PATIENT_HEAD_FACES = "patient_head_faces"
PATIENT_HEAD_SHA256 = "patient_head_sha256"
PATIENT_HEAD_SOURCE = "patient_head_source"

# ---------------------------------------------------------------- task (chapter 4)
T = "t"
P = "p"
R = "R"
V = "v"
W = "w"
Q7 = "q7"
Q7DOT = "q7dot"
W_EXACT = "w_exact"
Q7DOT_EXACT = "q7dot_exact"
EDGE_CLEARANCE = "edge_clearance"
CROSSING_DEPTH = "crossing_depth"
THETA = "theta"
PHI = "phi"
ALPHA = "alpha"
TASK_NAME = "task_name"
# mesh cavities (issue 14): the layered path, the generalised clearances, the meshes
LAYER = "layer"
SHAFT_CLEARANCE = "shaft_clearance"
CRITICAL_CLEARANCE = "critical_clearance"
SPHERE_CENTRE = "sphere_centre"
SPHERE_RADIUS = "sphere_radius"
CAVITY_VERTICES = "cavity_vertices"
CAVITY_FACES = "cavity_faces"
CAVITY_FRAME = "cavity_frame"
#: Where the image (its LPS axes, mm) sits at the robot: [R | o], p_base = R (0.001 p_mm) + o (issue 24, `export`).
IMAGE_FRAME = "image_frame"
CRITICAL_VERTICES = "critical_vertices"
CRITICAL_FACES = "critical_faces"
CRITICAL_FACE_OWNER = "critical_face_owner"
CRITICAL_MARGINS = "critical_margins"
CRITICAL_NAMES = "critical_names"
# a task made of image segments (issue 24): which segment of which image (by its SHA-256) made each surface
SEGMENT_ROLES = "segment_roles"
SEGMENT_NAMES = "segment_names"
SEGMENT_FILES = "segment_files"
SEGMENT_SHA256 = "segment_sha256"
# a task placed by [registration] (issue 24, item 4): the fiducials, the fit and the inflated margins
REGISTRATION_IMAGE_POINTS = "registration_image_points"
REGISTRATION_ROBOT_POINTS = "registration_robot_points"
REGISTRATION_RESIDUALS = "registration_residuals"
REGISTRATION_FIGURES = "registration_figures"
#: The rows of ``registration_figures``, in order (m but confidence and k_isotropic, pure numbers).
REGISTRATION_FIGURE_NAMES = ("fle", "confidence", "fre", "expected_fre", "tre_cavity", "tre_cavity_largest", "k_isotropic")
CRITICAL_REGISTRATION = "critical_registration"
#: The columns of ``critical_registration``, in order (m but k): ``critical_margins`` holds margin + k tre.
CRITICAL_REGISTRATION_NAMES = ("margin", "tre", "tre_largest", "sigma_worst", "k")
# what a mesh task records of its tool and layers, for the cut simulation (issue 23)
TOOL_DIMS = "tool_dims"
#: The rows of ``tool_dims``, in order (m, m, m, 1, m, m/s, m/s^2).
TOOL_DIM_NAMES = ("burr_radius", "shaft_radius", "shaft_length", "step_over", "layer_depth", "feed_rate", "accel_limit")
LAYER_HEIGHTS = "layer_heights"
CAVITY_SKULL = "cavity_skull"
CAVITY_BAND = "cavity_band"
# what a mesh task left (rest machining, issue 23)
LAYER_LEFT = "layer_left"
#: The columns of ``layer_left``, in order: why part of a layer's burr region was left out.
LEFT_CAUSES = ("critical", "shaft", "rim", "access")
UNREACHED_VOLUME = "unreached_volume"
CONE_ORIGIN = "cone_origin"
CONE_ROTATION = "cone_rotation"
CONE_DIMS = "cone_dims"
CONE = (CONE_ORIGIN, CONE_ROTATION, CONE_DIMS)

# ---------------------------------------------------------------- run (chapter 5)
Q = "q"
QDOT = "qdot"
QDDOT = "qddot"
ERR_POS = "err_pos"
ERR_ORI = "err_ori"
ERR_PRISMATIC = "err_prismatic"
SIGMA = "sigma"
MANIPULABILITY = "manipulability"
CONDITION = "condition"
DLS_ACTIVE = "dls_active"
TASK_T = "task_t"
GAINS = "gains"
INTEGRATOR = "integrator"
STEP_TIME = "step_time"
Q0 = "q0"
FAILURE_KIND = "failure_kind"
FAILURE_INDEX = "failure_index"
FAILURE_TIME = "failure_time"
FAILURE_MESSAGE = "failure_message"
#: Prefix of a task array whose name a run array already takes (``t`` -> ``task_t``).
TASK_PREFIX = "task_"

# ---------------------------------------------------------------- the constrained formulation's run
SPEED_SCALE = "alpha"  # the path-speed scaling (the task's self-rotation is then task_alpha)
PATH_TIME = "path_time"
ERR_AXIS = "err_axis"
TASK_RESIDUAL = "task_residual"
ACTIVE = "active"

# ---------------------------------------------------------------- collisions along a run
COLLISION_T = "collision_t"
COLLISION_MARGIN = "collision_margin"
MIN_DISTANCE_PREFIX = "min_distance_"


def min_distance(group: str) -> str:
    """Array of a pair group's minimum distance along a run, e.g. ``min_distance_arm_head``."""
    return MIN_DISTANCE_PREFIX + group


# ---------------------------------------------------------------- map (chapter 6)
SPACE = "space"
POSITION = "position"
ROTATION = "rotation"
Z_AXIS = "z_axis"
MU1 = "mu1"
MU2 = "mu2"
MU3 = "mu3"
INDEX = "index"
JACOBIAN = "jacobian"
#: What computed a map: ``kernel`` (numba) or ``pinocchio``.
ENGINE = "engine"
DRAWN = "drawn"
SECONDS = "seconds"
Q_MID = "q_mid"
DQ = "dq"
GRID_MEAN = "grid_mean"
GRID_MIN = "grid_min"
GRID_COUNT = "grid_count"
GRID_ORIGIN = "grid_origin"
GRID_RESOLUTION = "grid_resolution"

# ---------------------------------------------------------------- placement (figure 6.7)
LABELS = "labels"
#: The per-placement arrays, ``{}`` the placement's index (``origin_0``, ``t_0``, ...).
ORIGIN_I = "origin_{}"
T_I = "t_{}"
MU1_I = "mu1_{}"
QDOT_NORM_I = "qdot_norm_{}"
PLACEMENT_STEMS = tuple(a[:-3] for a in (ORIGIN_I, T_I, MU1_I, QDOT_NORM_I))


def placement_array(name: str, i: int) -> str:
    """Per-placement array ``origin_i``, ``t_i``, ``mu1_i`` or ``qdot_norm_i``."""
    if name not in PLACEMENT_STEMS:
        raise InvalidInput("unknown placement array", field="name", value=name, expected="origin, t, mu1 or qdot_norm")
    return f"{name}_{i}"


# ---------------------------------------------------------------- cut (issue 23): what the burr removes along a run
CUT_VOXEL = "voxel"
BURR_CENTRE = "burr_centre"
TOOL_AXIS = "tool_axis"
ENGAGEMENT = "engagement"
CAVITY_VOLUME = "cavity_volume"
REACHABLE_VOLUME = "reachable_volume"
UNCUT_VOLUME = "uncut_volume"
UNCUT_FRACTION = "uncut_fraction"
UNCUT_REACHABLE_FRACTION = "uncut_reachable_fraction"
LAYER_UNCUT_FRACTION = "layer_uncut_fraction"
OVERCUT_VOLUME = "overcut_volume"
MAX_OVERCUT = "max_overcut"
MAX_OVERCUT_POINT = "max_overcut_point"
MAX_OVERCUT_TIME = "max_overcut_time"
MIN_CRITICAL_DISTANCE = "min_critical_distance"
MIN_CRITICAL_TIME = "min_critical_time"
SHAFT_CUT_VOLUME = "shaft_cut_volume"
MAX_SHAFT_DEPTH = "max_shaft_depth"
SHAFT_FIRST_TIME = "shaft_first_time"
WALL_THICKNESS = "wall_thickness"
REMOVED_VERTICES = "removed_vertices"
REMOVED_FACES = "removed_faces"
RESIDUAL_VERTICES = "residual_vertices"
RESIDUAL_FACES = "residual_faces"
RESIDUAL_THICKNESS = "residual_thickness"
CUT_SOURCE = "cut_source"
CUT_SECONDS = "cut_seconds"
#: What a cut file keeps of its run's task: the meshes, the tool, the layers.
CUT_KEEPS_OF_TASK = (
    CAVITY_VERTICES,
    CAVITY_FACES,
    CAVITY_FRAME,
    TOOL_DIMS,
    TASK_NAME,
    LAYER,
    CRITICAL_VERTICES,
    CRITICAL_FACES,
    CRITICAL_FACE_OWNER,
)
