import numpy as np
import pytest
from oracles.closed_form import fk_closed_form
from scipy.signal import savgol_filter

from robosculpt import ik
from robosculpt.errors import ConvergenceError, DivergenceError, SingularConfiguration


@pytest.fixture(scope="module")
def q0_task1(robot, task1):
    return ik.initial_configuration(robot, task1).q


def _short(spec, duration):
    from dataclasses import replace

    path = type(spec.path)(spec.path.radius, spec.path.turns, duration)
    return replace(spec, path=path)


def test_initial_configuration_matches_first_pose(robot, task1, q0_task1):
    T = robot.fk(q0_task1)
    assert np.abs(T[:3, 3] - task1.p[0]).max() < 1e-12
    assert np.abs(T[:3, :3] - task1.R[0]).max() < 1e-12
    assert q0_task1[6] == task1.q7[0]
    assert np.all(np.abs(q0_task1[:6]) <= np.pi)


def test_multi_start_keeps_best_conditioned(robot, task1):
    one = ik.initial_configuration(robot, task1)
    many = ik.initial_configuration(robot, task1, starts=6, seed=3)
    assert many.sigma_min >= one.sigma_min - 1e-15
    T = robot.fk(many.q)
    assert np.abs(T[:3, 3] - task1.p[0]).max() < 1e-12


def test_task1_unit_gain_full_preset(robot, task1, q0_task1):
    res = ik.solve(robot, task1, q0_task1, ik.Gains.uniform(1.0))
    ep, eo, eq = res.max_errors()
    assert res.ok and res.n == task1.n
    assert ep <= 6e-6 and eo <= 5e-5
    assert eq <= 1e-12
    # rotations the robot reaches are rotations; J_aug's last row shows in sigma via |det|
    assert np.allclose(res.manipulability[::4000], np.abs(np.linalg.det(_jaug(robot, res.q[::4000]))), rtol=1e-10)


def _jaug(robot, qs):
    return np.stack([robot.jacobian_augmented(q) for q in qs])


def test_task2_unit_gain_full_preset(robot, task2):
    res = ik.solve(robot, task2, None, ik.Gains.uniform(1.0))
    ep, eo, eq = res.max_errors()
    assert ep <= 5e-6 and eo <= 3e-5
    assert eq <= 1e-12


def test_task1_gain_100_and_open_loop(robot, task1, q0_task1):
    hi = ik.solve(robot, task1, q0_task1, ik.Gains.uniform(100.0))
    assert hi.max_errors()[0] <= 2.5e-7 and hi.max_errors()[1] <= 1e-6
    ol = ik.solve(robot, task1, q0_task1, ik.Gains.uniform(0.0))
    assert ol.max_errors()[0] <= 1e-4 and ol.max_errors()[1] <= 4e-4
    # open loop drifts: its error clearly exceeds the closed-loop one
    assert ol.max_errors()[0] > 5 * hi.max_errors()[0]


def test_prismatic_error_needs_forward_difference(robot, task1_spec):
    from dataclasses import replace

    spec = _short(task1_spec, 10.0)
    task = spec.sample()
    res = ik.solve(robot, task, None, ik.Gains.uniform(1.0))
    assert np.abs(res.err_prismatic).max() <= 1e-12
    central = replace(task, q7dot=np.gradient(task.q7, task.dt))
    res_c = ik.solve(robot, central, None, ik.Gains.uniform(1.0))
    assert np.abs(res_c.err_prismatic).max() > 1e-9


def test_accurate_integrator_goal_at_100hz(robot, task1_spec):
    spec = task1_spec.with_rate(100.0)
    res = ik.solve(robot, spec.sample(), None, ik.Gains.uniform(1.0), integrator="accurate")
    ep, eo, _ = res.max_errors()
    assert ep <= 2e-7 and eo <= 1e-6
    # the largest errors sit at the ends of the path (unbounded acceleration of (4.1))
    k = int(np.argmax(res.err_pos_norm))
    assert res.t[k] < 1.0 or res.t[k] > 59.0


def test_online_stepping_equals_batch(robot, task1_spec):
    task = _short(task1_spec, 2.0).sample()
    q0 = ik.initial_configuration(robot, task).q
    batch = ik.solve(robot, task, q0, ik.Gains.uniform(1.0))
    online = ik.OnlineIK(robot, q0, task.dt, ik.Gains.uniform(1.0))
    qs = [online.q]
    for k in range(task.n - 1):
        step = online.step(task.p[k], task.R[k], task.v[k], task.w[k], task.q7[k], task.q7dot[k])
        qs.append(step.q)
        assert np.array_equal(step.err_pos, batch.err_pos[k])
    assert np.array_equal(np.array(qs), batch.q)


def test_online_stepping_derives_q7_from_cone(robot, task1_spec):
    task = _short(task1_spec, 10.0).sample()
    q0 = ik.initial_configuration(robot, task).q
    online = ik.OnlineIK(robot, q0, task.dt)
    for k in range(task.n - 1):
        step = online.step(task.p[k], task.R[k], task.v[k], task.w_exact[k], cone=task.cone)
    assert abs(step.err_prismatic) < 1e-6
    assert np.linalg.norm(step.err_pos) < 1e-5


def test_out_of_reach_task_fails_clearly(robot, task1_spec):
    far = task1_spec.with_cone(origin=np.array([0.6, 0.0, 0.3]))
    with pytest.raises(ConvergenceError, match="initial pose is not reached"):
        ik.initial_configuration(robot, far.sample())


def test_unreachable_midway_keeps_partial_result(robot, task1_spec):
    # start reachable, then the tool must follow a pose beyond reach: the error bound stops the run
    task = _short(task1_spec, 4.0).sample()
    q0 = ik.initial_configuration(robot, task).q
    from dataclasses import replace

    p = task.p.copy()
    p[task.n // 2 :] += np.array([0.5, 0.0, 0.0])
    bad = replace(task, p=p)
    with pytest.raises(DivergenceError, match="bound") as info:
        ik.solve(robot, bad, q0)
    res = info.value.result
    assert res.failure.kind == "error_bound"
    assert res.n == task.n // 2 and np.all(np.isfinite(res.q))
    assert info.value.time == pytest.approx(task.t[task.n // 2])


def test_singular_start_is_reported(robot, task1_spec):
    task = _short(task1_spec, 1.0).sample()
    q_sing = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.04])
    with pytest.raises(SingularConfiguration, match="sigma_min") as info:
        ik.solve(robot, task, q_sing)
    assert info.value.time == 0.0
    res = info.value.result
    assert res.n == 1 and np.all(np.isfinite(res.q))
    dls = ik.solve(
        robot, task, q_sing, fallback="dls", on_failure="return", position_error_bound=10.0, orientation_error_bound=10.0
    )
    assert dls.dls_active[0] and np.all(np.isfinite(dls.q))


def test_unstable_gain_ends_with_partial_result(robot, task1, q0_task1):
    res = ik.solve(robot, task1, q0_task1, ik.Gains.uniform(2000.0), on_failure="return")
    assert res.failure is not None and res.failure.kind == "error_bound"
    assert 0 < res.n < 200
    for arr in (res.q, res.qdot, res.err_pos, res.sigma):
        assert np.all(np.isfinite(arr))


def test_result_diagnostics_consistent(robot, task1_spec):
    task = _short(task1_spec, 2.0).sample()
    res = ik.solve(robot, task, None)
    k = task.n // 3
    # the diagnostics of sample k belong to q_k: J_aug at q_k through other routes than the SVD
    Ja = robot.jacobian_augmented(res.q[k])
    s = np.sqrt(np.linalg.eigvalsh(Ja.T @ Ja))[::-1]
    assert np.allclose(res.sigma[k], s, rtol=1e-9)
    assert res.manipulability[k] == pytest.approx(abs(np.linalg.det(Ja)), rel=1e-12)
    assert res.condition[k] == pytest.approx(np.linalg.cond(Ja), rel=1e-9)
    T = fk_closed_form(res.q[k])  # appendix D, not Pinocchio
    assert np.allclose(res.err_pos[k], task.p[k] - T[:3, 3], atol=1e-12)
    # qddot is the rate of qdot at t_k: a local cubic fit (Savitzky-Golay) agrees to 7e-4 of the peak,
    # a forward or backward difference only to 3e-2
    fit = savgol_filter(res.qdot, 7, 3, deriv=1, delta=task.dt, axis=0)[10:-10]
    assert np.abs(res.qddot[10:-10] - fit).max() < 5e-3 * np.abs(fit).max()


def test_gain_validation(robot, task1):
    from robosculpt.errors import InvalidInput

    with pytest.raises(InvalidInput, match="gain_position"):
        ik.Gains.of(-1.0)
    with pytest.raises(InvalidInput, match="integrator"):
        ik.solve(robot, task1, integrator="rk45")
