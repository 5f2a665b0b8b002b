"""One step of the closed-loop IK against a plain-numpy evaluation of (5.35)-(5.39).

The oracle is written from the thesis as fixed by CONVENTIONS.md, with nothing taken
from the package but the robot's joint limits:

* pose T_7^0 from appendix D's closed form (D.1)-(D.5) (``oracles.closed_form.fk_closed_form``);
* J's angular rows from (D.28) (``jacobian_angular_closed_form``), its linear rows by a
  fourth-order central difference of the closed-form position (truncation ~1e-13 at h = 1e-4);
* e_p = p_d - p, e_o by (A.27), e_q = q7_d - q7, L by (5.21) in its trace form;
* J_aug = [J; e_7^T] (5.32), qdot = J_aug^-1 [pdot_d + K_p e_p; L^-1 (L^T omega_d + K_o e_o);
  q7dot_d + K_q e_q] (5.38), q_{k+1} = q_k + qdot dt (5.39), solved with ``numpy.linalg.solve``.

Compared with :class:`robosculpt.ik.OnlineIK` (Pinocchio's J, the numba kernel) to ~1e-9
relative, and with the raw kernels ``task_rate`` / ``euler_step`` fed the oracle's own
J, R_e and p_e (the same inputs: only the kernel's arithmetic differs) to ~1e-12.
"""

import numpy as np
import pytest
from oracles.closed_form import fk_closed_form, jacobian_angular_closed_form

from robosculpt.ik import Gains, KernelParams, OnlineIK, Status, _kernels, _layout
from robosculpt.model import Q_MID

SEEDS = range(8)
FD_STEP = 1e-4


# ---------------------------------------------------------------- the oracle
def linear_jacobian_fd(q, h=FD_STEP):
    """d p / d q of the closed-form position, fourth-order central differences (3x7)."""
    cols = []
    for e in np.eye(7):
        p = [fk_closed_form(q + s * h * e)[:3, 3] for s in (2, 1, -1, -2)]
        cols.append((-p[0] + 8 * p[1] - 8 * p[2] + p[3]) / (12 * h))
    return np.stack(cols, axis=1)


def oracle_jacobian(q):
    """6x7 geometric Jacobian, linear rows first, world axes: FD linear rows, (D.28) angular rows."""
    return np.vstack([linear_jacobian_fd(q), jacobian_angular_closed_form(q)])


def oracle_step(q, dt, kp, ko, kq, p_d, R_d, v_d, w_d, q7_d, q7dot_d):
    """(q_next, qdot, e_p, e_o, e_q, J_aug) of (5.35)-(5.39), plain numpy."""
    T = fk_closed_form(q)
    R_e, p = T[:3, :3], T[:3, 3]
    e_p = p_d - p
    e_o = 0.5 * sum(np.cross(R_e[:, j], R_d[:, j]) for j in range(3))  # (A.27)
    e_q = q7_d - q[6]
    L = 0.5 * (np.trace(R_d.T @ R_e) * np.eye(3) - R_e @ R_d.T)  # (5.21)
    J_aug = np.vstack([oracle_jacobian(q), np.r_[np.zeros(6), 1.0]])  # (5.32)
    rhs = np.concatenate(
        [
            v_d + np.diag(kp) @ e_p,
            np.linalg.solve(L, L.T @ w_d + np.diag(ko) @ e_o),
            [q7dot_d + kq * e_q],
        ]
    )
    qdot = np.linalg.solve(J_aug, rhs)  # (5.38)
    return q + qdot * dt, qdot, e_p, e_o, e_q, J_aug


def small_rotation(rng, angle):
    """exp([u]x) for a random axis u of length ``angle`` (Rodrigues), an independent R perturbation."""
    u = rng.normal(size=3)
    u *= angle / np.linalg.norm(u)
    th = np.linalg.norm(u)
    k = u / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def scenario(seed):
    """A configuration near Q_MID, a desired sample near its pose, random gains and velocities."""
    rng = np.random.default_rng(1000 + seed)
    q = Q_MID + np.r_[rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.01, 0.01)]
    T = fk_closed_form(q)
    p_d = T[:3, 3] + rng.uniform(-3e-4, 3e-4, 3)  # within the 1 mm error bound
    R_d = small_rotation(rng, rng.uniform(1e-4, 4e-3)) @ T[:3, :3]  # within the 0.01 rad bound
    return {
        "q": q,
        "dt": float(rng.choice([1 / 800, 1 / 2000, 0.01])),
        "kp": rng.uniform(0.0, 50.0, 3),
        "ko": rng.uniform(0.0, 50.0, 3),
        "kq": float(rng.uniform(0.0, 50.0)),
        "p_d": p_d,
        "R_d": R_d,
        "v_d": rng.uniform(-0.02, 0.02, 3),
        "w_d": rng.uniform(-0.3, 0.3, 3),
        "q7_d": float(q[6] + rng.uniform(-1e-4, 1e-4)),
        "q7dot_d": float(rng.uniform(-0.01, 0.01)),
    }


def oracle_of(s):
    return oracle_step(
        s["q"], s["dt"], s["kp"], s["ko"], s["kq"], s["p_d"], s["R_d"], s["v_d"], s["w_d"], s["q7_d"], s["q7dot_d"]
    )


def gains_of(s):
    return Gains.of(s["kp"], s["ko"], s["kq"])


def desired_args(s):
    return s["p_d"], s["R_d"], s["v_d"], s["w_d"], s["q7_d"], s["q7dot_d"]


def assert_rel(actual, expected, rtol, what):
    """max |actual - expected| <= rtol * max(|expected|), with the numbers in the message."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(float(np.abs(expected).max()), 1e-300)
    err = float(np.abs(actual - expected).max())
    assert err <= rtol * scale, f"{what}: max error {err:.3e} > {rtol:g} * {scale:.3e}\n got {actual}\n want {expected}"


# ---------------------------------------------------------------- the oracle's own inputs
def test_oracle_jacobian_is_accurate_enough(robot):
    """The FD linear rows reach ~1e-12 of Pinocchio's J (so the 1e-9 comparisons below are meaningful)."""
    for seed in SEEDS:
        q = scenario(seed)["q"]
        J = oracle_jacobian(q)
        assert_rel(J, robot.jacobian(q), 1e-10, f"seed {seed}: oracle J vs Pinocchio")
        assert np.abs(fk_closed_form(q) - robot.fk(q)).max() < 1e-14


# ---------------------------------------------------------------- OnlineIK.step
@pytest.mark.parametrize("seed", SEEDS)
def test_online_step_matches_thesis_equations(robot, seed):
    s = scenario(seed)
    q_next, qdot, e_p, e_o, e_q, J_aug = oracle_of(s)
    online = OnlineIK(robot, s["q"], s["dt"], gains_of(s))
    res = online.step(*desired_args(s))
    assert res.status is Status.OK
    # e_p, e_o are small differences of O(0.1) and O(1) numbers: Pinocchio's pose and (D.5) agree to ~5e-16
    assert_rel(res.err_pos, e_p, 1e-9, "e_p")
    assert_rel(res.err_ori, e_o, 1e-9, "e_o")
    assert res.err_prismatic == pytest.approx(e_q, rel=1e-12, abs=1e-18)
    assert_rel(res.qdot, qdot, 1e-9, "qdot")
    assert_rel(res.q - s["q"], q_next - s["q"], 1e-9, "q_{k+1} - q_k")
    # q_{k+1} = q_k + qdot dt exactly (5.39), with the kernel's own qdot
    np.testing.assert_allclose(res.q, s["q"] + res.qdot * s["dt"], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(online.q, res.q)
    assert online.steps == 1
    # 1/||J_aug^-1||_F <= sigma_min <= sqrt(7)/||J_aug^-1||_F: the kernel's bound is a lower bound, within sqrt(7)
    sigma_min = np.linalg.svd(J_aug, compute_uv=False)[-1]
    assert sigma_min / np.sqrt(7) * (1 - 1e-9) <= res.sigma_min_bound <= sigma_min * (1 + 1e-9)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_two_online_steps_continue_from_the_new_q(robot, seed):
    """The second step starts from the first step's q (the state OnlineIK holds)."""
    s = scenario(seed)
    rng = np.random.default_rng(seed)
    online = OnlineIK(robot, s["q"], s["dt"], gains_of(s))
    first = online.step(*desired_args(s))
    s2 = dict(s, q=first.q, v_d=rng.uniform(-0.02, 0.02, 3), w_d=rng.uniform(-0.3, 0.3, 3))
    q_next, qdot, e_p, e_o, _, _ = oracle_of(s2)
    second = online.step(*desired_args(s2))
    assert_rel(second.err_pos, e_p, 1e-9, "e_p at step 2")
    assert_rel(second.err_ori, e_o, 1e-9, "e_o at step 2")
    assert_rel(second.qdot, qdot, 1e-9, "qdot at step 2")
    assert_rel(second.q - first.q, q_next - first.q, 1e-9, "q_2 - q_1")
    assert online.steps == 2


# ---------------------------------------------------------------- the raw kernels
def kernel_inputs(robot, s):
    """The kernel's packed desired row and parameters, and the oracle's pose and J (C-contiguous)."""
    D = _kernels.pack_desired(
        s["p_d"][None], s["R_d"][None], s["v_d"][None], s["w_d"][None], np.array([s["q7_d"]]), np.array([s["q7dot_d"]])
    )
    P = KernelParams.for_robot(robot, gains_of(s)).pack()
    T = fk_closed_form(s["q"])
    J = np.ascontiguousarray(oracle_jacobian(s["q"]))
    return D, P, np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]), J


def test_packed_layouts(robot):
    """The documented layout of D and P (robosculpt/ik/_layout.py), checked field by field."""
    s = scenario(0)
    D, P, _, _, _ = kernel_inputs(robot, s)
    row = D[0]
    assert D.shape == (1, _layout.D_SIZE) and P.shape == (_layout.P_SIZE,)
    np.testing.assert_array_equal(row[_layout.D_P : _layout.D_P + 3], s["p_d"])
    np.testing.assert_array_equal(row[_layout.D_R : _layout.D_R + 9].reshape(3, 3), s["R_d"])  # row-major
    np.testing.assert_array_equal(row[_layout.D_V : _layout.D_V + 3], s["v_d"])
    np.testing.assert_array_equal(row[_layout.D_W : _layout.D_W + 3], s["w_d"])
    assert row[_layout.D_Q7] == s["q7_d"] and row[_layout.D_Q7DOT] == s["q7dot_d"]
    np.testing.assert_array_equal(P[_layout.P_KP : _layout.P_KP + 3], s["kp"])
    np.testing.assert_array_equal(P[_layout.P_KO : _layout.P_KO + 3], s["ko"])
    assert P[_layout.P_KQ] == s["kq"]
    np.testing.assert_array_equal(P[_layout.P_LOWER : _layout.P_LOWER + 7], robot.limits.lower)
    np.testing.assert_array_equal(P[_layout.P_UPPER : _layout.P_UPPER + 7], robot.limits.upper)


@pytest.mark.parametrize("seed", SEEDS)
def test_task_rate_kernel_matches_thesis_equations(robot, seed):
    s = scenario(seed)
    _, qdot, e_p, e_o, e_q, J_aug = oracle_of(s)
    D, P, R_e, p_e, J = kernel_inputs(robot, s)
    out = np.full(7, np.nan)
    err = np.full(7, np.nan)
    status, sigma_lb = _kernels.task_rate(J, R_e, p_e, s["q"], D[0], P, out, err, np.zeros(_layout.WORK_SIZE))
    assert status == _layout.STATUS_OK
    # same J, pose and desired data as the oracle: only the 6x6 elimination and Cramer's rule differ
    assert_rel(out, qdot, 1e-12, "task_rate qdot")
    assert_rel(err[:3], e_p, 1e-11, "task_rate e_p")
    assert_rel(err[3:6], e_o, 1e-11, "task_rate e_o")
    assert err[6] == pytest.approx(e_q, rel=1e-13, abs=1e-18)
    sigma_min = np.linalg.svd(J_aug, compute_uv=False)[-1]
    assert sigma_min / np.sqrt(7) * (1 - 1e-12) <= sigma_lb <= sigma_min * (1 + 1e-12)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_euler_step_kernel_writes_rows_k_and_k_plus_1(robot, seed):
    """euler_step at k = 2 of a 4-row buffer: row 2 of QD, E, SIG and row 3 of Q; nothing else."""
    s = scenario(seed)
    q_next, qdot, e_p, e_o, e_q, _ = oracle_of(s)
    D1, P, R_e, p_e, J = kernel_inputs(robot, s)
    k, n = 2, 4
    D = np.zeros((n, _layout.D_SIZE))
    D[k] = D1[0]
    Q, QD, E, SIG = np.full((n, 7), -7.0), np.full((n, 7), -7.0), np.full((n, 7), -7.0), np.full(n, -7.0)
    Q[k] = s["q"]
    status = _kernels.euler_step(J, R_e, p_e, k, s["dt"], D, P, Q, QD, E, SIG, np.zeros(_layout.WORK_SIZE))
    assert status == _layout.STATUS_OK
    assert_rel(QD[k], qdot, 1e-12, "euler_step qdot")
    assert_rel(E[k], np.r_[e_p, e_o, e_q], 1e-11, "euler_step errors")
    assert_rel(Q[k + 1] - s["q"], q_next - s["q"], 1e-12, "euler_step q_{k+1} - q_k")
    np.testing.assert_allclose(Q[k + 1], Q[k] + QD[k] * s["dt"], rtol=1e-15, atol=0)
    assert SIG[k] > 0
    untouched = [(Q, (0, 1)), (QD, (0, 1, 3)), (E, (0, 1, 3)), (SIG, (0, 1, 3))]
    for arr, rows in untouched:
        assert np.all(arr[list(rows)] == -7.0)


def test_online_step_equals_raw_kernel_with_pinocchio_inputs(robot):
    """OnlineIK.step is euler_step on Pinocchio's J and pose, bit for bit."""
    import pinocchio as pin

    s = scenario(5)
    J = pin.computeFrameJacobian(robot.model, robot.data, s["q"], robot.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    M = robot.data.oMf[robot.tool_id]
    D, P, _, _, _ = kernel_inputs(robot, s)
    Q, QD, E, SIG = np.zeros((2, 7)), np.zeros((2, 7)), np.zeros((2, 7)), np.zeros(2)
    Q[0] = s["q"]
    status = _kernels.euler_step(J, M.rotation, M.translation, 0, s["dt"], D, P, Q, QD, E, SIG, np.zeros(_layout.WORK_SIZE))
    res = OnlineIK(robot, s["q"], s["dt"], gains_of(s)).step(*desired_args(s))
    assert Status(status) is res.status is Status.OK
    np.testing.assert_array_equal(res.q, Q[1])
    np.testing.assert_array_equal(res.qdot, QD[0])
    np.testing.assert_array_equal(np.r_[res.err_pos, res.err_ori, res.err_prismatic], E[0])
