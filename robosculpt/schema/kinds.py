"""Each kind of result file declared once: its arrays' names, shapes (letters of :data:`LETTERS`), units and dtypes."""

from __future__ import annotations

from . import names as N
from .declare import Array, Kind

__all__ = ["TASK", "RUN", "MAP", "PLACEMENT", "TRAJECTORY", "CUT", "KINDS", "PROVENANCE_ARRAYS", "kind_of", "doc_table"]

#: The shape letters the kinds use, and what each counts.
LETTERS = {
    "n": "the samples of the file's own time axis (a task's samples, a run's kept steps)",
    "m": "a run's task samples",
    "j": "joints",
    "s": "singular values (6, or fewer rows of J)",
    "k": "a map's kept samples",
    "c": "the samples the collision report checked",
    "d": "a distance's samples: the run's n, or c once the collision report replaced them",
    "v, f": "a cavity mesh's vertices and faces",
    "hv, hf": "a mesh head's vertices and faces",
    "y": "a mesh task's layers",
    "rv, rf, ev, ef": "the removed volume's and the residual material's surface vertices and faces",
    "cv, cf, cs": "the critical structures' vertices, faces and structures",
    "sg": "the image segments a task was made of",
    "l": "placements",
    "ti": "placement i's samples",
    "gx, gy, gz": "grid cells",
    "pd, sv": "package folders, software rows",
}

#: Every file: its kind and the robot it was computed with.
PROVENANCE_ARRAYS = (
    Array(N.KIND, "", "", "U", "the kind: task, run, map, placement, trajectory or cut"),
    Array(N.ROBOT_URDF, "", "", "U", "the robot's URDF text"),
    Array(N.ROBOT_SHA256, "", "", "U", "sha256 of the URDF text"),
    Array(N.ROBOT_TOOL_FRAME, "", "", "U", "the tool frame's name"),
    Array(N.ROBOT_SOURCE, "", "", "U", "where the robot came from (a path, a preset)"),
    Array(N.ROBOT_PACKAGE_DIRS, "pd", "", "U", "package folders the URDF's meshes were found in"),
    Array(N.VERSION, "", "", "U", "robosculpt's version"),
    Array(N.SOFTWARE_VERSIONS, "sv", "", "U", '"name version" of robosculpt and its numerical stack, one a row'),
)

#: The desired task of chapter 4 (a cone task, and what a mesh task adds).
TASK_ARRAYS = (
    Array(N.T, "n", "s", "f8", "time of each sample"),
    Array(N.P, "n,3", "m", "f8", "p_d, the burr's desired position"),
    Array(N.R, "n,3,3", "1", "f8", "R_d, the tool's desired orientation"),
    Array(N.V, "n,3", "m/s", "f8", "v_d, the desired linear velocity"),
    Array(N.W, "n,3", "rad/s", "f8", "w_d, the desired angular velocity (5.26)"),
    Array(N.Q7, "n", "m", "f8", "q7_d, the clearance joint's set-point (4.20)"),
    Array(N.Q7DOT, "n", "m/s", "f8", "its rate"),
    Array(N.W_EXACT, "n,3", "rad/s", "f8", "w_d from the exact derivative of R_d"),
    Array(N.Q7DOT_EXACT, "n", "m/s", "f8", "q7dot_d from the exact derivative"),
    Array(N.EDGE_CLEARANCE, "n", "m", "f8", "d_cl, where the tool axis crosses the opening plane, to the rim (4.14)"),
    Array(N.CROSSING_DEPTH, "n", "m", "f8", "depth of that crossing below the section"),
    Array(N.THETA, "n", "rad", "f8", "theta, the approach angle (4.4)-(4.5)"),
    Array(N.PHI, "n", "rad", "f8", "phi, the inclination (4.7)"),
    Array(N.ALPHA, "n", "rad", "f8", "alpha, the self-rotation (4.8)"),
    Array(N.TASK_NAME, "", "", "U", "the task's name"),
    Array(N.CONE_ORIGIN, "3", "m", "f8", "o_s, the section frame's origin"),
    Array(N.CONE_ROTATION, "3,3", "1", "f8", "R_s, the section frame's orientation"),
    Array(N.CONE_DIMS, "5", "m", "f8", "r_s, r_b, hbar_s, c_cl, h_c"),
    Array(N.LAYER, "n", "1", "i8", "mesh task: the layer of each sample (0 between layers)"),
    Array(N.SHAFT_CLEARANCE, "n", "m", "f8", "mesh task: the shaft's surface to the bone"),
    Array(N.CRITICAL_CLEARANCE, "n", "m", "f8", "mesh task: burr and shaft beyond each structure's margin", infinite=True),
    Array(N.SPHERE_CENTRE, "n,3", "m", "f8", "mesh task: the clearance sphere's centre (4.21)"),
    Array(N.SPHERE_RADIUS, "n", "m", "f8", "mesh task: its radius"),
    Array(N.CAVITY_VERTICES, "v,3", "m", "f8", "mesh task: the cavity's vertices, base frame"),
    Array(N.CAVITY_FACES, "f,3", "1", "i8", "mesh task: its triangles"),
    Array(N.CAVITY_FRAME, "3,4", "m", "f8", "mesh task: R_s and o_b side by side"),
    Array(N.IMAGE_FRAME, "3,4", "m", "f8", "image task: [R | o], the image (LPS, mm) at the robot: p = R (0.001 p_mm) + o"),
    Array(N.CRITICAL_VERTICES, "cv,3", "m", "f8", "mesh task: the critical structures' vertices"),
    Array(N.CRITICAL_FACES, "cf,3", "1", "i8", "mesh task: their triangles"),
    Array(N.CRITICAL_FACE_OWNER, "cf", "1", "i8", "mesh task: the structure of each triangle"),
    Array(N.CRITICAL_MARGINS, "cs", "m", "f8", "mesh task: each structure's margin"),
    Array(N.CRITICAL_NAMES, "cs", "", "U", "mesh task: each structure's name"),
    Array(N.SEGMENT_ROLES, "sg", "", "U", "segmentation task: what each segment is (`cavity`, `critical[i]`)"),
    Array(N.SEGMENT_NAMES, "sg", "", "U", "segmentation task: each segment's name in its image"),
    Array(N.SEGMENT_FILES, "sg", "", "U", "segmentation task: its image file"),
    Array(N.SEGMENT_SHA256, "sg", "", "U", "segmentation task: the image file's SHA-256 (hex)"),
    Array(N.REGISTRATION_IMAGE_POINTS, "rf,3", "mm", "f8", "registered task: the fiducials in image coordinates (LPS)"),
    Array(N.REGISTRATION_ROBOT_POINTS, "rf,3", "m", "f8", "registered task: the same fiducials in the base frame"),
    Array(N.REGISTRATION_RESIDUALS, "rf", "m", "f8", "registered task: each fiducial's residual distance after the fit"),
    Array(
        N.REGISTRATION_FIGURES,
        "7",
        "m",
        "f8",
        "registered task: " + ", ".join(N.REGISTRATION_FIGURE_NAMES) + " (confidence and k_isotropic 1; TRE predicted, RMS)",
    ),
    Array(
        N.CRITICAL_REGISTRATION,
        "cs,5",
        "m",
        "f8",
        "registered task: per structure "
        + ", ".join(N.CRITICAL_REGISTRATION_NAMES)
        + " (k 1); critical_margins = margin + k tre",
    ),
    Array(N.TOOL_DIMS, "7", "m", "f8", "mesh task: " + ", ".join(N.TOOL_DIM_NAMES) + " (step_over 1, feed m/s, accel m/s^2)"),
    Array(N.LAYER_HEIGHTS, "y", "m", "f8", "mesh task: each layer's height in the access frame (< 0)"),
    Array(N.CAVITY_SKULL, "3", "m", "f8", "mesh task: the skull's plane z = a x + b y + c in the access frame"),
    Array(
        N.CAVITY_BAND,
        "",
        "m",
        "f8",
        "mesh task: the cavity's crossings this far below the skull's plane are on it (a smoothed surface's band, else 0)",
    ),
    Array(
        N.LAYER_LEFT,
        "y,4",
        "m^2",
        "f8",
        "mesh task: each layer's burr region left out, by cause (" + ", ".join(N.LEFT_CAUSES) + ")",
    ),
    Array(N.UNREACHED_VOLUME, "", "m^3", "f8", "mesh task: the cavity's volume below the deepest layer's reach"),
)

#: The patient a run was checked against, and the collision report along it.
COLLISION_ARRAYS = (
    Array(N.COLLISION_T, "c", "s", "f8", "the times the collision report checked"),
    Array(
        N.MIN_DISTANCE_PREFIX + "{}", "d", "m", "f8", "a pair group's least distance (arm_head, arm_table, self)", infinite=True
    ),
    Array(N.COLLISION_MARGIN, "", "m", "f8", "the safety margin"),
    Array(N.PATIENT_CENTRE, "3", "m", "f8", "the head ellipsoid's centre (a mesh head: its frame's origin, o_b)"),
    Array(N.PATIENT_ROTATION, "3,3", "1", "f8", "its orientation"),
    Array(N.PATIENT_SEMI_AXES, "3", "m", "f8", "its semi-axes (a mesh head: its bounding box's half sides in that frame)"),
    Array(N.PATIENT_MARGIN, "", "m", "f8", "the patient's safety margin"),
    Array(N.PATIENT_TABLE_CENTRE, "3", "m", "f8", "the operating table's centre"),
    Array(N.PATIENT_TABLE_SIZE, "3", "m", "f8", "its size"),
    Array(N.PATIENT_HEAD_VERTICES, "hv,3", "m", "f8", "a mesh head's surface (world): its vertices"),
    Array(N.PATIENT_HEAD_FACES, "hf,3", "1", "i8", "its triangles (vertex indices)"),
    Array(N.PATIENT_HEAD_SHA256, "", "", "U", "sha256 of the head's file (empty for a mesh given in code)"),
    Array(N.PATIENT_HEAD_SOURCE, "", "", "U", "the head's file, as read (recorded, never opened again)"),
)

#: The IK result of chapter 5, its failure record and the constrained formulation's arrays.
RUN_ARRAYS = (
    Array(N.T, "n", "s", "f8", "time of each kept step"),
    Array(N.Q, "n,j", "rad or m", "f8", "q, the joints"),
    Array(N.QDOT, "n,j", "rad/s or m/s", "f8", "their rates"),
    Array(N.QDDOT, "n,j", "rad/s^2 or m/s^2", "f8", "their accelerations"),
    Array(N.ERR_POS, "n,3", "m", "f8", "e_p, the position error"),
    Array(N.ERR_ORI, "n,3", "rad", "f8", "e_o, the orientation error"),
    Array(N.ERR_PRISMATIC, "n", "m", "f8", "e_q, q7_d - q7"),
    Array(N.SIGMA, "n,s", "1", "f8", "singular values of J_aug (or J), descending"),
    Array(N.MANIPULABILITY, "n", "1", "f8", "mu1 = |det J_aug|"),
    Array(N.CONDITION, "n", "1", "f8", "the condition number", infinite=True),
    Array(N.DLS_ACTIVE, "n", "", "b1", "the damped least squares were on"),
    Array(N.TASK_T, "m", "s", "f8", "the task's times"),
    Array(N.Q0, "j", "rad or m", "f8", "the initial configuration"),
    Array(N.GAINS, "7", "1/s", "f8", "K_p (3), K_o (3), K_q of (5.36)"),
    Array(N.INTEGRATOR, "", "", "U", "thesis, accurate or constrained"),
    Array(N.STEP_TIME, "", "s", "f8", "the integration step"),
    Array(N.FAILURE_KIND, "", "", "U", "why the run stopped (a stopped run)"),
    Array(N.FAILURE_INDEX, "", "1", "i8", "the step it stopped at"),
    Array(N.FAILURE_TIME, "", "s", "f8", "the time it stopped at"),
    Array(N.FAILURE_MESSAGE, "", "", "U", "the message"),
    Array(N.SPEED_SCALE, "n", "1", "f8", "constrained: the path-speed scaling (the task's alpha is then task_alpha)"),
    Array(N.PATH_TIME, "n", "s", "f8", "constrained: the path time each step tracks"),
    Array(N.ERR_AXIS, "n", "rad", "f8", "constrained: the tool axis's angle to the desired one"),
    Array(N.TASK_RESIDUAL, "n", "1", "f8", "constrained: the task rows' least-squares residual"),
    Array(N.ACTIVE, "n", "", "i8", "constrained: active bits: 1, 2 joint position, velocity limit; 4 sphere; 8, 16, 32 dampers"),
) + COLLISION_ARRAYS

#: Sampled configurations and their measures (chapter 6), and the grid of ``--grid``.
MAP_ARRAYS = (
    Array(N.Q, "k,j", "rad or m", "f8", "the kept configurations"),
    Array(N.POSITION, "k,3", "m", "f8", "the tool frame's position"),
    Array(N.Z_AXIS, "k,3", "1", "f8", "its z axis"),
    Array(N.ROTATION, "k,3,3", "1", "f8", "its orientation"),
    Array(N.MU1, "k", "1", "f8", "mu1 (6.1)"),
    Array(N.MU2, "k", "1", "f8", "mu2 (6.2)"),
    Array(N.MU3, "k", "1", "f8", "mu3 (6.3)"),
    Array(N.SIGMA, "k,s", "1", "f8", "singular values, descending"),
    Array(N.INDEX, "k", "1", "i8", "each kept sample's draw"),
    Array(N.JACOBIAN, "", "", "U", "geometric or augmented"),
    Array(N.DRAWN, "", "1", "i8", "samples drawn"),
    Array(N.SECONDS, "", "s", "f8", "sampling time"),
    Array(N.Q_MID, "j", "rad or m", "f8", "the box's centre"),
    Array(N.DQ, "j", "rad or m", "f8", "its half-widths"),
    Array(N.SPACE, "", "", "U", "the task rows: full, position or orientation"),
    Array(N.ENGINE, "", "", "U", "kernel (numba) or pinocchio: what computed it"),
    Array(N.GRID_MEAN, "gx,gy,gz", "1", "f8", "--grid: mean mu1 of each cell"),
    Array(N.GRID_MIN, "gx,gy,gz", "1", "f8", "--grid: least mu1 of each cell"),
    Array(N.GRID_COUNT, "gx,gy,gz", "1", "i8", "--grid: samples in each cell"),
    Array(N.GRID_ORIGIN, "3", "m", "f8", "--grid: the first cell's corner"),
    Array(N.GRID_RESOLUTION, "", "m", "f8", "--grid: the cell size"),
)

#: mu1 and |qdot| along the run at each placement (figure 6.7).
PLACEMENT_ARRAYS = (
    Array(N.LABELS, "l", "", "U", "the placements' labels"),
    Array(N.ORIGIN_I, "3", "m", "f8", "per placement i: o_s"),
    Array(N.T_I, "ti", "s", "f8", "per feasible placement i: the run's times"),
    Array(N.MU1_I, "ti", "1", "f8", "mu1 along it"),
    Array(N.QDOT_NORM_I, "ti", "rad/s", "f8", "|qdot| along it"),
)

#: What the burr and the shaft remove along a run's achieved tool poses (issue 23, ``robosculpt simulate``).
CUT_ARRAYS = (
    Array(N.T, "n", "s", "f8", "the run's times"),
    Array(N.BURR_CENTRE, "n,3", "m", "f8", "the achieved burr centre, FK of q(t), base frame"),
    Array(N.TOOL_AXIS, "n,3", "1", "f8", "the achieved tool axis z_e (towards the tip), base frame"),
    Array(N.ENGAGEMENT, "n", "m^3/s", "f8", "the material removal rate: bone newly removed by the burr per second"),
    Array(N.CUT_VOXEL, "", "m", "f8", "the simulation's column pitch"),
    Array(N.CAVITY_VOLUME, "", "m^3", "f8", "the cavity's volume on the simulation's columns"),
    Array(N.REACHABLE_VOLUME, "", "m^3", "f8", "the part of the cavity the burr's ball fits in"),
    Array(N.UNCUT_VOLUME, "", "m^3", "f8", "the cavity left uncut"),
    Array(N.UNCUT_FRACTION, "", "1", "f8", "uncut share of the cavity"),
    Array(N.UNCUT_REACHABLE_FRACTION, "", "1", "f8", "uncut share of the reachable part"),
    Array(N.LAYER_HEIGHTS, "y", "m", "f8", "the layers' heights (access frame)"),
    Array(N.LAYER_UNCUT_FRACTION, "y", "1", "f8", "uncut share of each layer's slab of the cavity"),
    Array(N.OVERCUT_VOLUME, "", "m^3", "f8", "bone removed outside the cavity"),
    Array(N.MAX_OVERCUT, "", "m", "f8", "the deepest removal into the wall (exact distance to the cavity mesh)"),
    Array(N.MAX_OVERCUT_POINT, "3", "m", "f8", "where, base frame"),
    Array(N.MAX_OVERCUT_TIME, "", "s", "f8", "when (the sample whose burr reached it)"),
    Array(N.CRITICAL_NAMES, "cs", "", "U", "the critical structures"),
    Array(N.CRITICAL_MARGINS, "cs", "m", "f8", "their margins"),
    Array(N.MIN_CRITICAL_DISTANCE, "cs", "m", "f8", "least distance from removed bone to each structure", infinite=True),
    Array(N.MIN_CRITICAL_TIME, "cs", "s", "f8", "when", infinite=True),
    Array(N.SHAFT_CUT_VOLUME, "", "m^3", "f8", "bone outside the cavity inside the shaft's capsule"),
    Array(N.MAX_SHAFT_DEPTH, "", "m", "f8", "the shaft's deepest reach into that bone (0: never)"),
    Array(N.SHAFT_FIRST_TIME, "", "s", "f8", "the first time the shaft touches it (inf: never)", infinite=True),
    Array(N.WALL_THICKNESS, "v", "m", "f8", "residual thickness at each cavity vertex: its distance to the removed region"),
    Array(N.REMOVED_VERTICES, "rv,3", "m", "f8", "the removed volume's surface, base frame"),
    Array(N.REMOVED_FACES, "rf,3", "1", "i8", "its triangles"),
    Array(N.RESIDUAL_VERTICES, "ev,3", "m", "f8", "the residual material's surface (cavity not removed), base frame"),
    Array(N.RESIDUAL_FACES, "ef,3", "1", "i8", "its triangles"),
    Array(N.RESIDUAL_THICKNESS, "ev", "m", "f8", "residual thickness at each of its vertices"),
    Array(N.CUT_SOURCE, "", "", "U", "the run file simulated"),
    Array(N.CUT_SECONDS, "", "s", "f8", "the simulation's time"),
    # the task's own declarations of what the cut keeps of it (the meshes, the tool, the layers)
    *(a for a in TASK_ARRAYS if a.name in N.CUT_KEEPS_OF_TASK),
)

TASK = Kind(
    "task",
    "`robosculpt task`",
    TASK_ARRAYS + PROVENANCE_ARRAYS,
    (
        N.T,
        N.P,
        N.R,
        N.V,
        N.W,
        N.Q7,
        N.Q7DOT,
        N.EDGE_CLEARANCE,
        N.CROSSING_DEPTH,
        N.THETA,
        N.PHI,
        N.ALPHA,
        N.CONE_ORIGIN,
        N.CONE_ROTATION,
        N.CONE_DIMS,
    ),
)
RUN = Kind(
    "run",
    "`robosculpt ik`, `report` (`run.npz`)",
    RUN_ARRAYS + PROVENANCE_ARRAYS,
    (N.T, N.Q, N.QDOT, N.ERR_POS, N.ERR_ORI, N.SIGMA, N.MANIPULABILITY, N.P, N.R, N.CONE_ORIGIN, N.CONE_ROTATION, N.CONE_DIMS),
    borrowed=tuple(a.renamed({"n": "m"}) for a in TASK_ARRAYS if a.name != N.T),
    prefix=N.TASK_PREFIX,
)
MAP = Kind(
    "map",
    "`robosculpt manipulability`",
    MAP_ARRAYS + PROVENANCE_ARRAYS,
    (N.Q, N.POSITION, N.ROTATION, N.MU1, N.MU2, N.MU3, N.SIGMA, N.JACOBIAN),
)
PLACEMENT = Kind("placement", "`robosculpt placement -o`", PLACEMENT_ARRAYS + PROVENANCE_ARRAYS, (N.LABELS,))
#: A bare joint trajectory q(t) of any robot (e.g. from another planner), to view or check for collisions.
TRAJECTORY = Kind(
    "trajectory",
    "another planner",
    (RUN_ARRAYS[0], RUN_ARRAYS[1], TASK_ARRAYS[1], TASK_ARRAYS[2], *RUN_ARRAYS[2:4]) + PROVENANCE_ARRAYS,
    (N.T, N.Q),
)
CUT = Kind(
    "cut",
    "`robosculpt simulate`, `report` (`cut.npz`)",
    CUT_ARRAYS + PROVENANCE_ARRAYS,
    (N.T, N.BURR_CENTRE, N.ENGAGEMENT, N.UNCUT_FRACTION, N.MAX_OVERCUT, N.CUT_VOXEL),
)
#: In the order a file's kind is recognised (a run before a task: a run holds the task's arrays too).
KINDS = (RUN, TASK, MAP, PLACEMENT, TRAJECTORY, CUT)


def kind_of(data: object) -> Kind | None:
    """The kind of a result file's arrays (a mapping of names), or None."""
    from collections.abc import Mapping

    if not isinstance(data, Mapping):
        return None
    return next((kind for kind in KINDS if kind.matches(data)), None)


def doc_table(name: str) -> str:
    """The Markdown table of ``docs/FORMATS.md``'s ``<!-- arrays: NAME -->`` block: a kind's own arrays (the
    provenance every kind holds left out), or ``provenance``'s."""
    provenance = Kind("provenance", "every file", PROVENANCE_ARRAYS, ())
    if name == "letters":
        return "\n".join(["| letter | counts |", "|---|---|", *(f"| `{k}` | {v} |" for k, v in LETTERS.items())])
    if name == provenance.name:
        return provenance.table()
    kind = next((k for k in KINDS if k.name == name), None)
    if kind is None:
        raise KeyError(f"no kind {name!r}; known: provenance, {', '.join(k.name for k in KINDS)}")
    return kind.table(leave_out=(a.name for a in PROVENANCE_ARRAYS))
