"""The packed layouts the numba kernels read, and their status codes (no numba import here).

The kernels take two flat float arrays so that their dispatch stays cheap:

* the desired row ``D[k]`` (:data:`D_SIZE` = 20): p_d (3), R_d row-major (9),
  pdot_d (3), omega_d (3), q7_d, q7dot_d;
* the parameters ``P`` (:data:`P_SIZE` = 30), packed by
  :meth:`robosculpt.ik.settings.KernelParams.pack`: K_p (3), K_o (3), K_q,
  lower limits (7), upper limits (7), sigma threshold, position-error bound (m),
  orientation-error bound (rad), DLS damping, DLS enabled (0/1), joint-limit
  tolerance, 3 spare.

Every index below is the one place that layout is written down.
"""

# ---------------------------------------------------------------- desired row
D_P = 0
D_R = 3
D_V = 12
D_W = 15
D_Q7 = 18
D_Q7DOT = 19
D_SIZE = 20

# ---------------------------------------------------------------- parameters
P_KP = 0
P_KO = 3
P_KQ = 6
P_LOWER = 7
P_UPPER = 14
P_SIGMA_THRESHOLD = 21
P_POSITION_BOUND = 22
P_ORIENTATION_BOUND = 23
P_DLS_DAMPING = 24
P_DLS_ENABLED = 25
P_LIMIT_TOLERANCE = 26
P_SIZE = 30

# ---------------------------------------------------------------- status codes (see settings.Status)
STATUS_OK = 0
STATUS_SINGULAR = 1
STATUS_NONFINITE = 2
STATUS_JOINT_LIMIT = 3
STATUS_ERROR_BOUND = 4
STATUS_DLS = 5
STATUS_NONFINITE_NEXT = 6
# the constrained formulation's own (no kernel returns them)
STATUS_INFEASIBLE = 7
STATUS_STUCK = 8

#: Scratch floats a kernel call needs.
WORK_SIZE = 128
