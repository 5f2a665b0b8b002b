"""Names of the arrays in every result file, so that no writer or reader spells a literal.

Four kinds of ``.npz`` file come out of the CLI; each carries ``result_kind``:

* ``task`` (``robosculpt task``): the sampled desired task of chapter 4;
* ``run`` (``robosculpt ik``, ``report``'s ``run.npz``): the IK result of chapter 5, plus the
  task's arrays (those that clash are prefixed ``task_``), and the collision distances when
  they were computed;
* ``map`` (``robosculpt manipulability``): sampled configurations and their measures (chapter 6);
* ``placement`` (``robosculpt placement -o``): mu1 and |qdot| along the run at each placement;
* ``trajectory``: a bare joint trajectory (``t``, ``q``, and the robot's record), of any robot, which
  ``view`` and ``collisions`` read like a run.

Files written before ``result_kind`` existed are recognised by their required arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import InvalidInput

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
CRITICAL_VERTICES = "critical_vertices"
CRITICAL_FACES = "critical_faces"
CRITICAL_FACE_OWNER = "critical_face_owner"
CRITICAL_MARGINS = "critical_margins"
CRITICAL_NAMES = "critical_names"
MESH_TASK = (LAYER, SHAFT_CLEARANCE, CRITICAL_CLEARANCE, SPHERE_CENTRE, SPHERE_RADIUS)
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


def placement_array(name: str, i: int) -> str:
    """Per-placement array ``origin_i``, ``t_i``, ``mu1_i`` or ``qdot_norm_i``."""
    if name not in ("origin", "t", "mu1", "qdot_norm"):
        raise InvalidInput("unknown placement array", field="name", value=name, expected="origin, t, mu1 or qdot_norm")
    return f"{name}_{i}"


# ---------------------------------------------------------------- the kinds
@dataclass(frozen=True)
class ResultSchema:
    """One kind of result file: its name and the arrays it must hold."""

    kind: str
    required: tuple[str, ...]

    def matches(self, data: Mapping[str, Any]) -> bool:
        """True when ``data`` says it is of this kind, or (older files) holds every required array."""
        if KIND in data:
            return str(data[KIND]) == self.kind
        return all(k in data for k in self.required)

    def check(self, data: Mapping[str, Any], source: str = "file") -> None:
        """Raise :class:`InvalidInput` naming the missing arrays, if any."""
        missing = [k for k in self.required if k not in data]
        if missing:
            raise InvalidInput(
                f"not a {self.kind} file: it lacks arrays", field=source, value=missing, expected=", ".join(self.required)
            )


TASK = ResultSchema("task", (T, P, R, V, W, Q7, Q7DOT, EDGE_CLEARANCE, CROSSING_DEPTH, THETA, PHI, ALPHA) + CONE)
RUN = ResultSchema("run", (T, Q, QDOT, ERR_POS, ERR_ORI, SIGMA, MANIPULABILITY, P, R) + CONE)
MAP = ResultSchema("map", (Q, POSITION, ROTATION, MU1, MU2, MU3, SIGMA, JACOBIAN))
PLACEMENT = ResultSchema("placement", (LABELS,))
#: A bare joint trajectory q(t) of any robot (e.g. from another planner), to view or check for collisions.
TRAJECTORY = ResultSchema("trajectory", (T, Q))
KINDS = (RUN, TASK, MAP, PLACEMENT, TRAJECTORY)


def kind_of(data: Mapping[str, Any]) -> ResultSchema | None:
    """The kind of a result file's arrays (a run before a task: a run holds the task's arrays too)."""
    for schema in KINDS:
        if schema.matches(data):
            return schema
    return None


# ---------------------------------------------------------------- validation on reading
#: The shapes of each kind's arrays: a letter is a dimension bound at its first use, an int is fixed.
#: Arrays not listed are not checked (but for finiteness); listed arrays are checked when present.
SHAPES: dict[str, dict[str, tuple[str | int, ...]]] = {
    "task": {
        T: ("n",),
        P: ("n", 3),
        R: ("n", 3, 3),
        V: ("n", 3),
        W: ("n", 3),
        Q7: ("n",),
        Q7DOT: ("n",),
        W_EXACT: ("n", 3),
        Q7DOT_EXACT: ("n",),
        EDGE_CLEARANCE: ("n",),
        CROSSING_DEPTH: ("n",),
        THETA: ("n",),
        PHI: ("n",),
        ALPHA: ("n",),
        CONE_ORIGIN: (3,),
        CONE_ROTATION: (3, 3),
        CONE_DIMS: (5,),
        LAYER: ("n",),
        SHAFT_CLEARANCE: ("n",),
        CRITICAL_CLEARANCE: ("n",),
        SPHERE_CENTRE: ("n", 3),
        SPHERE_RADIUS: ("n",),
        CAVITY_VERTICES: ("v", 3),
        CAVITY_FACES: ("f", 3),
        CAVITY_FRAME: (3, 4),
    },
    "run": {
        T: ("n",),
        Q: ("n", "j"),
        QDOT: ("n", "j"),
        QDDOT: ("n", "j"),
        ERR_POS: ("n", 3),
        ERR_ORI: ("n", 3),
        ERR_PRISMATIC: ("n",),
        SIGMA: ("n", "s"),
        MANIPULABILITY: ("n",),
        CONDITION: ("n",),
        DLS_ACTIVE: ("n",),
        TASK_T: ("m",),
        P: ("m", 3),
        R: ("m", 3, 3),
        V: ("m", 3),
        W: ("m", 3),
        Q7: ("m",),
        Q7DOT: ("m",),
        W_EXACT: ("m", 3),
        Q7DOT_EXACT: ("m",),
        EDGE_CLEARANCE: ("m",),
        CROSSING_DEPTH: ("m",),
        THETA: ("m",),
        PHI: ("m",),
        ALPHA: ("m",),
        Q0: ("j",),
        COLLISION_T: ("c",),
        COLLISION_MARGIN: (),
        CONE_ORIGIN: (3,),
        CONE_ROTATION: (3, 3),
        CONE_DIMS: (5,),
        PATIENT_CENTRE: (3,),
        PATIENT_ROTATION: (3, 3),
        PATIENT_SEMI_AXES: (3,),
    },
    "map": {
        Q: ("k", "j"),
        POSITION: ("k", 3),
        ROTATION: ("k", 3, 3),
        Z_AXIS: ("k", 3),
        MU1: ("k",),
        MU2: ("k",),
        MU3: ("k",),
        SIGMA: ("k", "s"),
        INDEX: ("k",),
        Q_MID: ("j",),
        DQ: ("j",),
    },
    "placement": {LABELS: ("l",)},
    "trajectory": {T: ("n",), Q: ("n", "j"), P: ("n", 3), R: ("n", 3, 3)},
}
#: The shapes of a run's own arrays whose names a task array also takes (the task's is then ``task_NAME``):
#: the constrained formulation's path-speed scaling ``alpha`` is one per kept sample, the task's self-rotation
#: ``task_alpha`` one per task sample. The other arrays of the constrained formulation, one per kept sample.
RUN_OWN_SHAPES: dict[str, tuple[str | int, ...]] = {SPEED_SCALE: ("n",), PATH_TIME: ("n",), ERR_AXIS: ("n",), ACTIVE: ("n",)}
#: Arrays of text, not numbers.
TEXT_ARRAYS = (LABELS, CRITICAL_NAMES)
#: Arrays of booleans; every other listed array holds integers or floats.
BOOL_ARRAYS = (DLS_ACTIVE,)
#: Arrays that may hold inf (never NaN): a condition number where sigma_min = 0, a group with no pairs, the
#: critical clearance of a task with no critical structure within the distance field's reach.
MAY_BE_INFINITE = (CONDITION, MIN_DISTANCE_PREFIX, CRITICAL_CLEARANCE)


def _shapes(kind: ResultSchema, data: Mapping[str, Any]) -> dict[str, tuple[str | int, ...]]:
    """:data:`SHAPES` of ``kind``, with a run's clashing task arrays (``task_alpha``) given the task's shape."""
    shapes = dict(SHAPES[kind.kind])
    if kind.kind != RUN.kind:
        return shapes
    for name in list(shapes):
        if name != T and TASK_PREFIX + name in data:
            shapes[TASK_PREFIX + name] = shapes.pop(name)
    for name, shape in RUN_OWN_SHAPES.items():
        if name not in shapes:
            shapes[name] = shape
    return shapes


#: Largest joint value a result file may hold (rad or m): beyond, a revolute angle has lost its digits and a
#: prismatic stroke is no robot's (``q = 1e308`` made the view's positions overflow to NaN).
MAX_JOINT_VALUE = 1e6
#: The record of a stopped run: its time and message go together; the kind and the sample index are optional.
FAILURE_ARRAYS = {FAILURE_TIME: "f", FAILURE_MESSAGE: "U", FAILURE_KIND: "U", FAILURE_INDEX: "i"}


def _check_failure(data: Mapping[str, Any], source: str) -> None:
    """A stopped run's record: ``failure_time`` with ``failure_message``, scalars of the right type."""
    import numpy as np

    present = [k for k in FAILURE_ARRAYS if k in data]
    if not present:
        return
    for need in (FAILURE_TIME, FAILURE_MESSAGE):
        if need not in data:
            raise InvalidInput(
                "the record of a stopped run is incomplete", field=f"{source}: {need}", value=None,
                expected=f"{FAILURE_TIME} and {FAILURE_MESSAGE} together (found {', '.join(present)})",
            )  # fmt: skip
    for name in present:
        arr = np.asarray(data[name])
        kinds = {"f": "iuf", "i": "iu", "U": "U"}[FAILURE_ARRAYS[name]]
        if arr.shape != () or arr.dtype.kind not in kinds:
            raise InvalidInput(
                "has the wrong type", field=f"{source}: {name}", value=f"{arr.dtype} of shape {arr.shape}",
                expected={"iuf": "a number", "iu": "an integer", "U": "a text"}[kinds],
            )  # fmt: skip


def validate(data: Mapping[str, Any], source: str = "file") -> ResultSchema:
    """Check a result file's arrays on reading: its kind, the shapes of :data:`SHAPES`, numeric and finite values.

    Raises:
        InvalidInput: naming the file and the array, the shape or value found and what was expected.
    """
    import numpy as np

    kind = kind_of(data)
    if kind is None:
        raise InvalidInput(
            "nothing to plot or read: not a robosculpt result file",
            field=source,
            expected="a file of robosculpt task, ik, manipulability or placement",
        )
    kind.check(data, source)
    dims: dict[str, int] = {}
    for name, shape in _shapes(kind, data).items():
        if name not in data:
            continue
        arr = np.asarray(data[name])
        if arr.ndim != len(shape):
            raise InvalidInput("array has the wrong shape", field=f"{source}: {name}", value=arr.shape, expected=str(shape))
        for size, want in zip(arr.shape, shape, strict=True):
            bound = dims.setdefault(want, size) if isinstance(want, str) else want
            if size != bound:
                expected = tuple(dims.get(w, w) if isinstance(w, str) else w for w in shape)
                raise InvalidInput(
                    "array has the wrong shape", field=f"{source}: {name}", value=arr.shape, expected=str(expected)
                )
        if name in BOOL_ARRAYS and arr.dtype.kind not in "biu":
            raise InvalidInput("array is not boolean", field=f"{source}: {name}", value=str(arr.dtype), expected="booleans")
        if name not in TEXT_ARRAYS + BOOL_ARRAYS and arr.dtype.kind not in "iuf":
            raise InvalidInput("array is not numeric", field=f"{source}: {name}", value=str(arr.dtype), expected="numbers")
    if dims.get("n") == 0:
        raise InvalidInput("the file holds no samples", field=f"{source}: {T}", value=0, expected="at least 1 sample")
    if "m" in dims and "n" in dims and dims["m"] < dims["n"] and PATH_TIME not in data:  # a constrained run may slow
        raise InvalidInput("the run is longer than its task", field=f"{source}: {T}", value=dims["n"], expected=f"<= {dims['m']}")
    for name, value in data.items():
        arr = np.asarray(value)
        if arr.dtype.kind != "f":
            continue
        bad = np.isnan(arr) if name.startswith(MAY_BE_INFINITE) else ~np.isfinite(arr)
        if bad.any():
            where = np.argwhere(bad)[0]
            raise InvalidInput(
                "array holds NaN or inf",
                field=f"{source}: {name}",
                value=f"at index {tuple(int(i) for i in where)}",
                expected="finite values",
            )
    _check_failure(data, source)
    if Q in data and np.asarray(data[Q]).size and float(np.abs(np.asarray(data[Q], dtype=float)).max()) > MAX_JOINT_VALUE:
        where = np.unravel_index(int(np.abs(np.asarray(data[Q], dtype=float)).argmax()), np.shape(data[Q]))
        raise InvalidInput(
            "joint value out of range",
            field=f"{source}: {Q}",
            value=f"{float(np.asarray(data[Q])[where]):.3g} at index {tuple(int(i) for i in where)}",
            expected=f"|q| <= {MAX_JOINT_VALUE:g} (rad or m)",
        )
    if T in data and np.asarray(data[T]).size > 1 and not np.all(np.diff(np.asarray(data[T], dtype=float)) > 0):
        k = int(np.flatnonzero(np.diff(np.asarray(data[T], dtype=float)) <= 0)[0])
        raise InvalidInput("times must increase", field=f"{source}: {T}", value=f"t[{k + 1}] after t[{k}]")
    return kind
