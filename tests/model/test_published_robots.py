"""Published robots' DH tables, in both conventions, through dh_to_urdf and Pinocchio, against an independent DH product.

Every table is written here as the TOML document a user would write (offsets theta, prismatic joints, base
and tool transforms, flipped and continuous joints), read by :meth:`DHTable.from_dict`, built by
:meth:`Robot.from_dh` (dh_to_urdf + Pinocchio), and compared at 200 seeded configurations within the limits
with a DH product written below with numpy and math only (not DHTable.fk):

* Robot.fk(q) against the product, to 1e-12;
* Robot.jacobian(q) (6xN, linear rows first, world axes, frame ``tool``) against the analytic Jacobian of the
  product, z x (p - o) for revolute and z for prismatic joints on each joint's axis (z_{i-1} in the standard
  convention, z_i in the modified one, negated when flipped), to 1e-12, and against central finite differences
  of the product (d p/dq; omega from dR R^T), to 1e-7.

Each robot is given in its published convention and converted to the other one (standard row i's (a_i, alpha_i)
become modified row i+1's (a_i, alpha_{i}), the first and last leftovers go to the base and the tool): both
tables are checked and must give the same tool pose.

Sources of the tables (link lengths in m): PUMA 560 and the Stanford arm as in Corke's Robotics Toolbox
(mdl_puma560, mdl_stanford) and Craig's textbook (modified); UR3/UR5/UR10 from Universal Robots' DH page;
KUKA LBR iiwa 7 R800 / 14 R820, ABB IRB 120, Fanuc LR Mate 200iD, Denso VS-060 and Baxter (Ju et al. 2014) from
their published kinematics; Franka Panda and UFACTORY xArm 7 from their makers' modified-DH tables; Kinova Gen3
and JACO2 from Kinova's user guides (Gen3: continuous joints 1, 3, 5, 7; JACO: theta1 = -q1, a flipped joint);
SCARA (Cobra 600-like RRPR, the quill moving down: flipped), cylindrical (RPP) and Cartesian (PPP) robots
after Spong's examples.
"""

import math
import zlib

import numpy as np
import pytest

from robosculpt.model import CONTINUOUS_LIMIT, DHTable, Robot, matrix_to_rpy

PI = math.pi
DEG = PI / 180.0


def R(d, a, alpha, lower=None, upper=None, theta=0.0, **kw):
    """A revolute row (continuous when no limits are given)."""
    row = {"type": "revolute", "theta": theta, "d": d, "a": a, "alpha": alpha, **kw}
    if lower is None:
        row["continuous"] = True
    else:
        row["lower"], row["upper"] = lower, upper
    return row


def P(theta, a, alpha, lower, upper, d=0.0, **kw):
    """A prismatic row."""
    return {"type": "prismatic", "theta": theta, "d": d, "a": a, "alpha": alpha, "lower": lower, "upper": upper, **kw}


def robot(name, convention, rows, base=None, tool=None):
    doc = {"name": name, "convention": convention, "joint": [{"name": f"j{i + 1}", **r} for i, r in enumerate(rows)]}
    if base:
        doc["base"] = base
    if tool:
        doc["tool"] = tool
    return doc


_UR_ALPHA = (PI / 2, 0.0, 0.0, PI / 2, -PI / 2, 0.0)


def _ur(name, d1, a2, a3, d4, d5, d6, tool=None):
    ds, as_ = (d1, 0.0, 0.0, d4, d5, d6), (0.0, a2, a3, 0.0, 0.0, 0.0)
    rows = [R(ds[i], as_[i], _UR_ALPHA[i], -2 * PI, 2 * PI) for i in range(6)]
    return robot(name, "standard", rows, base={"rpy": [0.0, 0.0, PI]}, tool=tool)


def _iiwa(name, d1, d3, d5, d7):
    alphas = (-PI / 2, PI / 2, PI / 2, -PI / 2, -PI / 2, PI / 2, 0.0)
    ds = (d1, 0.0, d3, 0.0, d5, 0.0, d7)
    lim = (170, 120, 170, 120, 170, 120, 175)
    rows = [R(ds[i], 0.0, alphas[i], -lim[i] * DEG, lim[i] * DEG) for i in range(7)]
    return robot(name, "standard", rows, tool={"xyz": [0.0, 0.0, 0.045]})


def _jaco():
    D1, D2, D3, D4, D5, D6, e2 = 0.2755, 0.4100, 0.2073, 0.0743, 0.0743, 0.1687, 0.0098
    aa = 11.0 * PI / 72.0
    k = math.sin(aa) / math.sin(2 * aa)
    d4b, d5b, d6b = D3 + k * D4, k * D4 + k * D5, k * D5 + D6
    return robot(
        "kinova_jaco",
        "standard",
        [
            R(D1, 0.0, PI / 2, flip=True),  # theta1 = -q1
            R(0.0, D2, PI, 47 * DEG, 313 * DEG, theta=-PI / 2),
            R(-e2, 0.0, PI / 2, 19 * DEG, 341 * DEG, theta=PI / 2),
            R(-d4b, 0.0, 2 * aa),
            R(-d5b, 0.0, 2 * aa, theta=-PI),
            R(-d6b, 0.0, PI, theta=100 * DEG),
        ],
    )


PUBLISHED = [
    robot(
        "puma560",
        "standard",
        [
            R(0.0, 0.0, PI / 2, -160 * DEG, 160 * DEG),
            R(0.0, 0.4318, 0.0, -45 * DEG, 225 * DEG),
            R(0.15005, 0.0203, -PI / 2, -225 * DEG, 45 * DEG),
            R(0.4318, 0.0, PI / 2, -110 * DEG, 170 * DEG),
            R(0.0, 0.0, -PI / 2, -100 * DEG, 100 * DEG),
            R(0.0, 0.0, 0.0, -266 * DEG, 266 * DEG),
        ],
        base={"xyz": [0.0, 0.0, 0.6718]},
        tool={"xyz": [0.0, 0.0, 0.0562]},
    ),
    robot(
        "puma560_craig",
        "modified",
        [
            R(0.0, 0.0, 0.0, -160 * DEG, 160 * DEG),
            R(0.0, 0.0, -PI / 2, -225 * DEG, 45 * DEG),
            R(0.15005, 0.4318, 0.0, -45 * DEG, 225 * DEG),
            R(0.4318, 0.0203, -PI / 2, -110 * DEG, 170 * DEG),
            R(0.0, 0.0, PI / 2, -100 * DEG, 100 * DEG),
            R(0.0, 0.0, -PI / 2, -266 * DEG, 266 * DEG),
        ],
    ),
    robot(
        "stanford_arm",
        "standard",
        [
            R(0.412, 0.0, -PI / 2, -170 * DEG, 170 * DEG),
            R(0.154, 0.0, PI / 2, -170 * DEG, 170 * DEG),
            P(-PI / 2, 0.0203, 0.0, 0.3048, 1.2192),
            R(0.0, 0.0, -PI / 2, -170 * DEG, 170 * DEG),
            R(0.0, 0.0, PI / 2, -90 * DEG, 90 * DEG),
            R(0.263, 0.0, 0.0, -170 * DEG, 170 * DEG),
        ],
    ),
    _ur("ur3", 0.1519, -0.24365, -0.21325, 0.11235, 0.08535, 0.0819),
    _ur("ur5", 0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823),
    _ur("ur10", 0.1273, -0.612, -0.5723, 0.163941, 0.1157, 0.0922, tool={"xyz": [0.0, 0.0, 0.1], "rpy": [0.0, PI / 2, 0.0]}),
    _iiwa("iiwa7", 0.34, 0.4, 0.4, 0.126),
    _iiwa("iiwa14", 0.36, 0.42, 0.4, 0.126),
    robot(
        "panda",
        "modified",
        [
            R(0.333, 0.0, 0.0, -2.8973, 2.8973),
            R(0.0, 0.0, -PI / 2, -1.7628, 1.7628),
            R(0.316, 0.0, PI / 2, -2.8973, 2.8973),
            R(0.0, 0.0825, PI / 2, -3.0718, -0.0698),
            R(0.384, -0.0825, -PI / 2, -2.8973, 2.8973),
            R(0.0, 0.0, PI / 2, -0.0175, 3.7525),
            R(0.0, 0.088, PI / 2, -2.8973, 2.8973),
        ],
        tool={"xyz": [0.0, 0.0, 0.107], "rpy": [0.0, 0.0, -PI / 4]},
    ),
    robot(
        "abb_irb120",
        "standard",
        [
            R(0.290, 0.0, -PI / 2, -165 * DEG, 165 * DEG),
            R(0.0, 0.270, 0.0, -110 * DEG, 110 * DEG, theta=-PI / 2),
            R(0.0, 0.070, -PI / 2, -110 * DEG, 70 * DEG),
            R(0.302, 0.0, PI / 2, -160 * DEG, 160 * DEG),
            R(0.0, 0.0, -PI / 2, -120 * DEG, 120 * DEG),
            R(0.072, 0.0, 0.0, -400 * DEG, 400 * DEG, theta=PI),
        ],
    ),
    robot(
        "fanuc_lrmate200id",
        "standard",
        [
            R(0.330, 0.050, -PI / 2, -170 * DEG, 170 * DEG),
            R(0.0, 0.330, 0.0, -100 * DEG, 145 * DEG, theta=-PI / 2),
            R(0.0, 0.035, -PI / 2, -70 * DEG, 205 * DEG),
            R(0.335, 0.0, PI / 2, -190 * DEG, 190 * DEG),
            R(0.0, 0.0, -PI / 2, -125 * DEG, 125 * DEG),
            R(0.080, 0.0, 0.0, -360 * DEG, 360 * DEG, theta=PI),
        ],
        tool={"xyz": [0.0, 0.0, 0.02]},
    ),
    robot(
        "kinova_gen3",
        "standard",
        [
            R(-0.2848, 0.0, PI / 2),
            R(-0.0118, 0.0, PI / 2, -128.9 * DEG, 128.9 * DEG, theta=PI),
            R(-0.4208, 0.0, PI / 2, theta=PI),
            R(-0.0128, 0.0, PI / 2, -147.8 * DEG, 147.8 * DEG, theta=PI),
            R(-0.3143, 0.0, PI / 2, theta=PI),
            R(0.0, 0.0, PI / 2, -120.3 * DEG, 120.3 * DEG, theta=PI),
            R(-0.1674, 0.0, PI, theta=PI),
        ],
        base={"rpy": [PI, 0.0, 0.0]},
        tool={"xyz": [0.0, 0.0, 0.12]},
    ),
    _jaco(),
    robot(
        "scara_rrpr",
        "standard",
        [
            R(0.387, 0.325, 0.0, -105 * DEG, 105 * DEG),
            R(0.0, 0.275, 0.0, -150 * DEG, 150 * DEG),
            P(0.0, 0.0, 0.0, 0.0, 0.210, flip=True),  # the quill moves down
            R(0.0, 0.0, 0.0, -360 * DEG, 360 * DEG, flip=True),
        ],
        tool={"xyz": [0.0, 0.0, -0.05], "rpy": [PI, 0.0, 0.0]},
    ),
    robot(
        "baxter_left",
        "standard",
        [
            R(0.27035, 0.069, -PI / 2, -1.7016, 1.7016),
            R(0.0, 0.0, PI / 2, -2.147, 1.047, theta=PI / 2),
            R(0.36435, 0.069, -PI / 2, -3.0541, 3.0541),
            R(0.0, 0.0, PI / 2, -0.05, 2.618),
            R(0.37429, 0.010, -PI / 2, -3.059, 3.059),
            R(0.0, 0.0, PI / 2, -1.5707, 2.094),
            R(0.229525, 0.0, 0.0, -3.059, 3.059),
        ],
        base={"xyz": [0.064027, 0.259027, 0.129626], "rpy": [0.0, 0.0, PI / 4]},
        tool={"xyz": [0.0, 0.0, 0.025]},
    ),
    robot(
        "xarm7",
        "modified",
        [
            R(0.267, 0.0, 0.0, -2 * PI, 2 * PI),
            R(0.0, 0.0, -PI / 2, -2.059, 2.0944),
            R(0.293, 0.0, PI / 2, -2 * PI, 2 * PI),
            R(0.0, 0.0525, PI / 2, -0.19198, 3.927),
            R(0.3425, 0.0775, PI / 2, -2 * PI, 2 * PI),
            R(0.0, 0.0, PI / 2, -1.69297, PI),
            R(0.097, 0.076, -PI / 2, -2 * PI, 2 * PI),
        ],
    ),
    robot(
        "denso_vs060",
        "standard",
        [
            R(0.345, 0.0, -PI / 2, -170 * DEG, 170 * DEG),
            R(0.0, 0.305, 0.0, -120 * DEG, 120 * DEG, theta=-PI / 2),
            R(0.0, 0.010, PI / 2, -125 * DEG, 155 * DEG, theta=PI / 2),
            R(0.300, 0.0, -PI / 2, -270 * DEG, 270 * DEG),
            R(0.0, 0.0, PI / 2, -120 * DEG, 120 * DEG),
            R(0.070, 0.0, 0.0, -360 * DEG, 360 * DEG),
        ],
    ),
    robot(
        "cylindrical_rpp",
        "standard",
        [R(0.4, 0.0, 0.0, -PI, PI), P(0.0, 0.0, -PI / 2, 0.0, 0.5, d=0.1), P(0.0, 0.0, 0.0, 0.0, 0.3, d=0.2)],
        tool={"xyz": [0.0, 0.0, 0.05]},
    ),
    robot(
        "cartesian_ppp",
        "modified",
        [
            P(0.0, 0.0, 0.0, 0.0, 1.0),
            P(PI / 2, 0.0, -PI / 2, 0.0, 0.8, d=0.05),
            P(0.0, 0.1, -PI / 2, 0.0, 0.4, flip=True),
        ],
        base={"xyz": [0.2, -0.1, 1.2], "rpy": [0.0, PI / 2, 0.0]},
        tool={"xyz": [0.0, 0.0, 0.03], "rpy": [0.1, -0.2, 0.3]},
    ),
]


# ---------------------------------------------------------------- the independent DH product
def _rpy(xyz, rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, xyz[0]],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, xyz[1]],
            [-sp, cp * sr, cp * cr, xyz[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _placement(doc, key):
    t = doc.get(key, {})
    return _rpy(t.get("xyz", [0.0, 0.0, 0.0]), t.get("rpy", [0.0, 0.0, 0.0]))


def _row_matrix(theta, d, a, alpha, convention):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    if convention == "standard":  # (3.1)
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0, 0, 0, 1.0]])
    return np.array([[ct, -st, 0.0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])


def product(doc, q):
    """(tool pose, joint axes z (N, 3), points o on them (N, 3)), all in world axes."""
    T = _placement(doc, "base")
    axes, points = [], []
    for row, qi in zip(doc["joint"], q, strict=True):
        s = -1.0 if row.get("flip", False) else 1.0
        theta = row["theta"] + (s * qi if row["type"] == "revolute" else 0.0)
        d = row["d"] + (s * qi if row["type"] == "prismatic" else 0.0)
        if doc["convention"] == "standard":  # the joint acts about z_{i-1}
            axes.append(s * T[:3, 2])
            points.append(T[:3, 3].copy())
        T = T @ _row_matrix(theta, d, row["a"], row["alpha"], doc["convention"])
        if doc["convention"] == "modified":  # about z_i
            axes.append(s * T[:3, 2])
            points.append(T[:3, 3].copy())
    return T @ _placement(doc, "tool"), np.array(axes), np.array(points)


def analytic_jacobian(doc, q):
    T, z, o = product(doc, q)
    J = np.zeros((6, len(q)))
    for k, row in enumerate(doc["joint"]):
        if row["type"] == "revolute":
            J[:3, k], J[3:, k] = np.cross(z[k], T[:3, 3] - o[k]), z[k]
        else:
            J[:3, k] = z[k]
    return J


def fd_jacobian(doc, q, h=1e-6):
    R0 = product(doc, q)[0][:3, :3]
    J = np.zeros((6, len(q)))
    for k in range(len(q)):
        qp, qm = q.copy(), q.copy()
        qp[k] += h
        qm[k] -= h
        step = qp[k] - qm[k]  # the step as represented (q may be 1000 rad)
        Tp, Tm = product(doc, qp)[0], product(doc, qm)[0]
        J[:3, k] = (Tp[:3, 3] - Tm[:3, 3]) / step
        W = (Tp[:3, :3] - Tm[:3, :3]) / step @ R0.T
        W = 0.5 * (W - W.T)
        J[3:, k] = [W[2, 1], W[0, 2], W[1, 0]]
    return J


# ---------------------------------------------------------------- the other convention
def _tx_rx(a, alpha):
    return _rpy([a, 0.0, 0.0], [alpha, 0.0, 0.0])


def _as_placement(T):
    return {"xyz": [float(v) for v in T[:3, 3]], "rpy": [float(v) for v in matrix_to_rpy(T[:3, :3])]}


def converted(doc):
    """The same robot in the other convention: Rz Tz (Tx Rx Rz Tz)... (Tx Rx) regrouped."""
    rows = [dict(r) for r in doc["joint"]]
    base, tool = _placement(doc, "base"), _placement(doc, "tool")
    if doc["convention"] == "standard":
        new = [
            {**r, "a": rows[i - 1]["a"] if i else 0.0, "alpha": rows[i - 1]["alpha"] if i else 0.0} for i, r in enumerate(rows)
        ]
        tool = _tx_rx(rows[-1]["a"], rows[-1]["alpha"]) @ tool
        convention = "modified"
    else:
        n = len(rows)
        new = [
            {**r, "a": rows[i + 1]["a"] if i + 1 < n else 0.0, "alpha": rows[i + 1]["alpha"] if i + 1 < n else 0.0}
            for i, r in enumerate(rows)
        ]
        base = base @ _tx_rx(rows[0]["a"], rows[0]["alpha"])
        convention = "standard"
    return {
        **doc,
        "name": doc["name"] + "_converted",
        "convention": convention,
        "joint": new,
        "base": _as_placement(base),
        "tool": _as_placement(tool),
    }


def _configurations(doc, rng, n):
    lo = np.array([r.get("lower", -CONTINUOUS_LIMIT) for r in doc["joint"]])
    hi = np.array([r.get("upper", CONTINUOUS_LIMIT) for r in doc["joint"]])
    return rng.uniform(lo, hi, (n, lo.size))


def test_enough_robots_both_conventions():
    assert len(PUBLISHED) >= 15
    assert {d["convention"] for d in PUBLISHED} == {"standard", "modified"}
    rows = [r for d in PUBLISHED for r in d["joint"]]
    assert any(r["type"] == "prismatic" for r in rows) and any(r.get("flip") for r in rows)
    assert any(r.get("continuous") for r in rows) and any(r["theta"] for r in rows)
    assert any("base" in d for d in PUBLISHED) and any("tool" in d for d in PUBLISHED)


@pytest.mark.parametrize("which", ["published", "converted"])
@pytest.mark.parametrize("doc", PUBLISHED, ids=[d["name"] for d in PUBLISHED])
def test_fk_and_jacobian_against_the_dh_product(doc, which):
    doc = doc if which == "published" else converted(doc)
    table = DHTable.from_dict(doc)
    robot = Robot.from_dh(table)
    assert robot.nq == len(doc["joint"]) and robot.tool_frame == "tool"
    lo = [r.get("lower", -CONTINUOUS_LIMIT) for r in doc["joint"]]
    hi = [r.get("upper", CONTINUOUS_LIMIT) for r in doc["joint"]]
    assert robot.limits.lower.tolist() == lo and robot.limits.upper.tolist() == hi
    assert robot.is_prismatic.tolist() == [r["type"] == "prismatic" for r in doc["joint"]]
    rng = np.random.default_rng(zlib.crc32(doc["name"].encode()))
    for q in _configurations(doc, rng, 200):
        T = product(doc, q)[0]
        assert np.abs(robot.fk(q) - T).max() < 1e-12
        J = robot.jacobian(q)
        assert J.shape == (6, robot.nq)
        assert np.abs(J - analytic_jacobian(doc, q)).max() < 1e-12
        assert np.abs(J - fd_jacobian(doc, q)).max() < 1e-7


@pytest.mark.parametrize("doc", PUBLISHED, ids=[d["name"] for d in PUBLISHED])
def test_both_conventions_give_the_same_tool(doc):
    other = converted(doc)
    a, b = Robot.from_dh(DHTable.from_dict(doc)), Robot.from_dh(DHTable.from_dict(other))
    for q in _configurations(doc, np.random.default_rng(5), 50):
        assert np.abs(a.fk(q) - b.fk(q)).max() < 1e-12
        assert np.abs(a.jacobian(q) - b.jacobian(q)).max() < 1e-12
