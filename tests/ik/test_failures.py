"""Every failure branch of the two integrators and of OnlineIK, against the one stopping rule.

The rule (robosculpt/ik/failure.py): a step at sample k that fails

* at its own sample (SINGULAR, NONFINITE, ERROR_BOUND) stops the run at k and keeps
  samples 0 .. k-1 (at least sample 0);
* at the next configuration (JOINT_LIMIT, NONFINITE_NEXT) stops it at k+1 and keeps 0 .. k.

Oracles, independent of the integrators' own bookkeeping:

* the unconstrained run (default robot, loose bounds) predicts where a constrained run must
  stop: the first sample whose error passes a tighter bound, or whose q leaves narrowed
  limits; the constrained run must keep exactly the rows before it, bit for bit;
* for the thesis integrator the bad sample is recomputed by hand: q_index = q[-1] + qdot[-1] dt
  (5.39), its pose from appendix D's closed form and its error by (A.27);
* sigma_min(J_aug) by numpy's SVD; the damped-least-squares rate by its formula;
* the linear error dynamics of the closed loop: e_{k+1} = (1 - K dt) e_k for Euler, and RK4's
  stability polynomial 1 + z + z^2/2 + z^3/6 + z^4/24 at z = -K dt.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest
from oracles.closed_form import fk_closed_form, jacobian_angular_closed_form

from robosculpt import ik
from robosculpt._resources import default_urdf_path
from robosculpt.errors import DivergenceError, InvalidInput, JointLimitViolation, SingularConfiguration
from robosculpt.ik import Failure, Gains, Status, integrators
from robosculpt.model import Robot, edit_urdf
from robosculpt.task import SideToSide

INTEGRATORS = ("thesis", "accurate")
Q_SINGULAR = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.04])
KEPT_ARRAYS = ("t", "q", "qdot", "qddot", "err_pos", "err_ori", "sigma", "manipulability", "condition")
LOOSE = {"position_error_bound": 10.0, "orientation_error_bound": 10.0}
#: A world direction for the huge desired velocities below.
DIRECTION = np.array([1.0, 0.3, -0.2])

#: The huge and non-finite desired data below make numpy warn inside the package; the tests check the outcome.
pytestmark = [
    pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning"),
    pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning"),
]


# ---------------------------------------------------------------- tasks and robots
@dataclass(frozen=True)
class Spiked(SideToSide):
    """Task 1's path with ``extra`` added to the section-frame z velocity at times in [t0, t1].

    A z_s velocity changes no angle of the orientation law (they read x and y only), so
    the rotations and positions stay Task 1's; only pdot_d and the exact q7dot_d move.
    The accurate integrator reads the continuous task, so this is how it gets bad data.
    """

    t0: float = -1.0
    t1: float = -1.0
    extra: float = 0.0

    def velocity(self, t):
        v = super().velocity(t)
        t = np.asarray(t, dtype=float)
        v[(t >= self.t0 - 1e-12) & (t <= self.t1 + 1e-12), 2] += self.extra
        return v


def short(spec, duration, t0=-1.0, t1=-1.0, extra=0.0):
    """Task 1 over ``duration`` s (the same 10 turns), optionally with a velocity spike."""
    path = spec.path
    if extra:
        return dataclasses.replace(spec, path=Spiked(path.radius, path.turns, duration, t0, t1, extra))
    return dataclasses.replace(spec, path=type(path)(path.radius, path.turns, duration))


@pytest.fixture(scope="module")
def spec4(task1_spec):
    return short(task1_spec, 4.0)


@pytest.fixture(scope="module")
def task4(spec4):
    return spec4.sample()


@pytest.fixture(scope="module")
def q0(robot, task4):
    return ik.initial_configuration(robot, task4).q


@pytest.fixture(scope="module")
def full(robot, task4, q0):
    """The unconstrained runs of the 4 s task (both succeed: the reference trajectories)."""
    runs = {integ: ik.solve(robot, task4, q0, integrator=integ) for integ in INTEGRATORS}
    for r in runs.values():
        assert r.ok and r.n == task4.n
    return runs


@pytest.fixture(scope="module")
def narrow_robot(tmp_path_factory):
    """The committed robot with joint1 limited to [-0.1, 0.1] rad (Task 1 sweeps it over [-0.177, 0.142])."""
    out = tmp_path_factory.mktemp("urdf") / "narrow.urdf"
    edit_urdf(default_urdf_path(), out, joint="joint1", lower=-0.1, upper=0.1)
    return Robot.from_urdf(out)


# ---------------------------------------------------------------- helpers
def run(robot, task, q0, integrator, error_class, **options):
    """Run with on_failure='raise' (expecting error_class) and 'return'; check both say the same."""
    with pytest.raises(error_class) as info:
        ik.solve(robot, task, q0, integrator=integrator, **options)
    err = info.value
    res = ik.solve(robot, task, q0, integrator=integrator, on_failure="return", **options)
    assert isinstance(res.failure, Failure)
    assert err.result is not None and err.result.failure == res.failure
    assert err.index == res.failure.index and err.time == res.failure.time
    for name in KEPT_ARRAYS:
        np.testing.assert_array_equal(getattr(err.result, name), getattr(res, name), err_msg=name)
    return err, res


def assert_stopped(res, task, status, index, kept):
    """The failure record and the kept samples of the stopping rule."""
    f = res.failure
    assert (f.status, f.kind, f.index) == (status, status.kind, index), f
    assert f.time == task.t[index]
    assert res.n == kept, f"kept {res.n} samples, expected {kept} ({f})"
    np.testing.assert_array_equal(res.t, task.t[:kept])


def non_finite_rows(res):
    """{array: rows holding NaN or inf} over every per-sample array of the kept result."""
    bad = {}
    for name in KEPT_ARRAYS:
        a = np.asarray(getattr(res, name), dtype=float).reshape(res.n, -1)
        assert a.shape[0] == res.n, name
        rows = np.flatnonzero(~np.isfinite(a).all(axis=1))
        if rows.size:
            bad[name] = rows.tolist()
    return bad


def assert_kept_clean(res, robot, allow=()):
    """The kept result has no non-finite row and no joint outside its limits (``allow``: arrays not checked)."""
    bad = {k: v for k, v in non_finite_rows(res).items() if k not in allow}
    assert not bad, f"kept result holds non-finite rows: {bad} ({res.failure})"
    tol = ik.LIMIT_TOLERANCE
    outside = np.argwhere((res.q < robot.limits.lower - tol) | (res.q > robot.limits.upper + tol))
    assert outside.size == 0, f"kept q outside the limits at (sample, joint) {outside.tolist()}"


def assert_same_rows(res, ref, rows):
    """The first ``rows`` rows equal the reference run's, bit for bit (same inputs until then)."""
    for name in ("q", "qdot", "err_pos", "err_ori", "sigma"):
        np.testing.assert_array_equal(getattr(res, name)[:rows], getattr(ref, name)[:rows], err_msg=name)


def pose_error(q, p_d, R_d):
    """(|e_p|, |e_o|) at q: appendix D's pose, (A.27)."""
    T = fk_closed_form(q)
    e_o = 0.5 * sum(np.cross(T[:3, j], R_d[:, j]) for j in range(3))
    return float(np.linalg.norm(p_d - T[:3, 3])), float(np.linalg.norm(e_o))


def euler_next(res, dt):
    """q_{k+1} = q_k + qdot_k dt (5.39) from the last kept row: the configuration the run refused."""
    with np.errstate(over="ignore", invalid="ignore"):
        return res.q[-1] + res.qdot[-1] * dt


def sigma_min_aug(robot, q):
    return float(np.linalg.svd(robot.jacobian_augmented(q), compute_uv=False)[-1])


def closed_form_jacobian(q, h=1e-4):
    """6x7: fourth-order central differences of (D.5)'s position, (D.28)'s angular rows."""
    cols = []
    for e in np.eye(7):
        p = [fk_closed_form(q + s * h * e)[:3, 3] for s in (2, 1, -1, -2)]
        cols.append((-p[0] + 8 * p[1] - 8 * p[2] + p[3]) / (12 * h))
    return np.vstack([np.stack(cols, axis=1), jacobian_angular_closed_form(q)])


def task_rhs(q, p_d, R_d, v_d, w_d, q7_d, q7dot_d, gains):
    """The right-hand side of (5.38) at q."""
    T = fk_closed_form(q)
    R_e = T[:3, :3]
    e_p = p_d - T[:3, 3]
    e_o = 0.5 * sum(np.cross(R_e[:, j], R_d[:, j]) for j in range(3))
    L = 0.5 * (np.trace(R_d.T @ R_e) * np.eye(3) - R_e @ R_d.T)
    return np.concatenate(
        [
            v_d + gains.position * e_p,
            np.linalg.solve(L, L.T @ w_d + gains.orientation * e_o),
            [q7dot_d + gains.prismatic * (q7_d - q[6])],
        ]
    )


# ---------------------------------------------------------------- SINGULAR
@pytest.fixture
def kernel_branches(monkeypatch):
    """Let absurd desired values through the boundary check, to reach the kernel's own non-finite branches."""
    monkeypatch.setattr(integrators, "MAX_DESIRED", np.inf)


def test_absurd_desired_values_are_refused_at_the_boundary(robot, task4, q0):
    """By default a desired velocity of 1e307 m/s is refused before the loop, naming the sample and its time."""
    k = 100
    v = task4.v.copy()
    v[k] = 1e307 * DIRECTION
    with pytest.raises(InvalidInput, match="past 1e9") as info:
        ik.solve(robot, dataclasses.replace(task4, v=v), q0)
    assert info.value.index == k and info.value.time == pytest.approx(task4.t[k])


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_singular_start_stops_at_sample_0(robot, task4, integrator):
    sigma = sigma_min_aug(robot, Q_SINGULAR)
    assert sigma < ik.SIGMA_THRESHOLD  # the oracle: the start is singular
    err, res = run(robot, task4, Q_SINGULAR, integrator, SingularConfiguration)
    assert err.time == 0.0 and err.index == 0
    assert_stopped(res, task4, Status.SINGULAR, index=0, kept=1)  # "at least sample 0"
    assert "sigma_min" in res.failure.message and "dls" in res.failure.message
    np.testing.assert_array_equal(res.q[0], Q_SINGULAR)
    np.testing.assert_array_equal(res.qdot[0], np.zeros(7))  # no rate at a singular q
    assert res.sigma[0, -1] == pytest.approx(sigma, abs=1e-15)


def assert_exactly_singular_row(res, k):
    """Row k is at an exactly singular q: LAPACK's sigma_min is 0 or rounding (4.4e-19 on some CPUs, 0 on others),
    so the condition number is inf or beyond 1e15, never a moderate figure."""
    assert res.sigma[k, -1] <= 1e-15 * res.sigma[k, 0]
    assert res.condition[k] >= 1e15


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_singular_start_kept_row_is_finite(robot, task4, integrator):
    """The one kept row of a run singular at sample 0 is finite but for its condition number, honestly inf there."""
    res = ik.solve(robot, task4, Q_SINGULAR, integrator=integrator, on_failure="return")
    assert res.failure.status is Status.SINGULAR
    assert_exactly_singular_row(res, 0)
    assert_kept_clean(res, robot, allow=("condition",))


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_dls_fallback_continues_through_the_singular_start(robot, task4, integrator):
    res = ik.solve(robot, task4, Q_SINGULAR, integrator=integrator, fallback="dls", on_failure="return", **LOOSE)
    assert res.ok and res.n == task4.n  # it does not stop at sample 0
    # DLS is flagged exactly where sigma_min(J_aug) (numpy's SVD) is below the threshold
    sig = np.array([sigma_min_aug(robot, q) for q in res.q])
    np.testing.assert_array_equal(res.dls_active, sig < ik.SIGMA_THRESHOLD)
    assert res.dls_active[0] and 0 < res.dls_active.sum() < res.n
    # the rate at sample 0: J_aug^T (J_aug J_aug^T + lambda^2 I)^-1 rhs of (5.38)
    if integrator == "thesis":
        w0, q7dot0 = task4.w[0], task4.q7dot[0]  # (5.26) and the forward difference
    else:
        w0, q7dot0 = task4.w_exact[0], task4.q7dot_exact[0]  # the accurate integrator's exact rates
    rhs = task_rhs(Q_SINGULAR, task4.p[0], task4.R[0], task4.v[0], w0, task4.q7[0], q7dot0, Gains())
    Ja = np.vstack([closed_form_jacobian(Q_SINGULAR), np.r_[np.zeros(6), 1.0]])
    lam = ik.DLS_DAMPING
    expected = Ja.T @ np.linalg.solve(Ja @ Ja.T + lam * lam * np.eye(7), rhs)
    np.testing.assert_allclose(res.qdot[0], expected, rtol=0, atol=1e-7 * np.abs(expected).max())
    # a completed run: q0 is exactly singular (sigma_min = 0 in exact arithmetic): its condition number is huge or inf
    assert_exactly_singular_row(res, 0)
    assert_kept_clean(res, robot, allow=("condition",))
    assert np.all(np.isfinite(res.condition[res.sigma[:, -1] > 0]))


# ---------------------------------------------------------------- ERROR_BOUND
def test_unreachable_pose_midway_stops_at_the_jump(robot, task4, q0, full):
    """p shifted by 0.5 m from the middle on: |e_p| passes 1 mm at the first shifted sample."""
    m = task4.n // 2
    p = task4.p.copy()
    p[m:] += np.array([0.5, 0.0, 0.0])
    bad = dataclasses.replace(task4, p=p)
    err, res = run(robot, bad, q0, "thesis", DivergenceError)
    assert err.index == m and err.time == task4.t[m]
    assert_stopped(res, task4, Status.ERROR_BOUND, index=m, kept=m)
    assert "bound" in res.failure.message
    assert_same_rows(res, full["thesis"], m)
    # the refused sample, recomputed: q_m by (5.39), its error from (D.5) and (A.27)
    ep, _ = pose_error(euler_next(res, task4.dt), p[m], task4.R[m])
    assert ep == pytest.approx(0.5, abs=0.01) and ep > ik.POSITION_ERROR_BOUND
    assert res.err_pos_norm.max() <= ik.POSITION_ERROR_BOUND
    assert_kept_clean(res, robot)


@pytest.mark.parametrize("which", ["position", "orientation"])
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_error_bound_stops_at_the_first_sample_past_it(robot, task4, q0, full, integrator, which):
    """A bound at half the unconstrained run's largest error stops the run at its first exceedance."""
    ref = full[integrator]
    norm = ref.err_pos_norm if which == "position" else ref.err_ori_norm
    bound = 0.5 * float(norm.max())
    k = int(np.flatnonzero(norm > bound)[0])  # the oracle: where the error first passes the bound
    assert 0 < k < task4.n - 1
    options = dict(LOOSE, **{f"{which}_error_bound": bound})
    err, res = run(robot, task4, q0, integrator, DivergenceError, **options)
    assert err.index == k
    assert_stopped(res, task4, Status.ERROR_BOUND, index=k, kept=k)
    assert_same_rows(res, ref, k)
    assert norm[:k].max() <= bound
    assert_kept_clean(res, robot)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_error_bound_at_sample_0_keeps_sample_0(robot, task4, q0, integrator):
    start = q0 + np.r_[0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
    ep, _ = pose_error(start, task4.p[0], task4.R[0])
    assert ep > ik.POSITION_ERROR_BOUND  # the oracle: the start is already off by more than 1 mm
    err, res = run(robot, task4, start, integrator, DivergenceError)
    assert err.index == 0 and err.time == 0.0
    assert_stopped(res, task4, Status.ERROR_BOUND, index=0, kept=1)
    assert res.err_pos_norm[0] == pytest.approx(ep, rel=1e-9)
    assert_kept_clean(res, robot)


def test_unstable_gain_euler(robot, task4, q0):
    """K dt = 2000 / 800 = 2.5 > 2: forward Euler amplifies the error by 1 - K dt = -1.5 per step."""
    gains = Gains.uniform(2000.0)
    err, res = run(robot, task4, q0, "thesis", DivergenceError, gains=gains)
    k = res.failure.index
    assert_stopped(res, task4, Status.ERROR_BOUND, index=k, kept=k)
    assert 5 < k < 100
    e = res.err_pos
    ratios = [float(e[j + 1] @ e[j] / (e[j] @ e[j])) for j in range(k - 5, k - 1)]
    np.testing.assert_allclose(ratios, 1 - 2000.0 * task4.dt, rtol=0.03)
    # the refused sample k, recomputed by hand, is the first past a bound
    ep, eo = pose_error(euler_next(res, task4.dt), task4.p[k], task4.R[k])
    assert ep > ik.POSITION_ERROR_BOUND or eo > ik.ORIENTATION_ERROR_BOUND
    assert res.err_pos_norm.max() <= ik.POSITION_ERROR_BOUND and res.err_ori_norm.max() <= ik.ORIENTATION_ERROR_BOUND
    assert_kept_clean(res, robot)


def rk4_factor(z):
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


@pytest.mark.parametrize("gain", [2000.0, 2300.0])
def test_unstable_gain_rk4(robot, task4, q0, gain):
    """RK4 is stable on the real axis down to z = -2.785: K dt = 2.5 runs through, K dt = 2.875 diverges."""
    z = -gain * task4.dt
    factor = rk4_factor(z)
    if abs(factor) < 1:
        res = ik.solve(robot, task4, q0, Gains.uniform(gain), integrator="accurate")
        assert res.ok and res.n == task4.n
        return
    err, res = run(robot, task4, q0, "accurate", DivergenceError, gains=Gains.uniform(gain))
    k = res.failure.index
    assert_stopped(res, task4, Status.ERROR_BOUND, index=k, kept=k)
    e = res.err_pos
    ratios = [float(e[j + 1] @ e[j] / (e[j] @ e[j])) for j in range(k - 5, k - 1)]
    np.testing.assert_allclose(ratios, factor, rtol=0.05)
    assert res.err_pos_norm.max() <= ik.POSITION_ERROR_BOUND
    assert_kept_clean(res, robot)


# ---------------------------------------------------------------- JOINT_LIMIT
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_joint_limit_stops_at_the_sample_that_leaves(narrow_robot, task4, q0, full, integrator):
    ref = full[integrator]
    lo, hi = narrow_robot.limits.lower[0], narrow_robot.limits.upper[0]
    assert (lo, hi) == (-0.1, 0.1)
    tol = ik.LIMIT_TOLERANCE
    j = int(np.flatnonzero((ref.q[:, 0] < lo - tol) | (ref.q[:, 0] > hi + tol))[0])  # the oracle
    err, res = run(narrow_robot, task4, q0, integrator, JointLimitViolation)
    assert err.index == j and err.time == task4.t[j]
    assert_stopped(res, task4, Status.JOINT_LIMIT, index=j, kept=j)  # stops at k+1 = j, keeps 0 .. j-1
    assert "joint1" in res.failure.message and f"{ref.q[j, 0]:.6g}" in res.failure.message
    assert_same_rows(res, ref, j)
    if integrator == "thesis":
        np.testing.assert_array_equal(euler_next(res, task4.dt), ref.q[j])
    assert_kept_clean(res, narrow_robot)


def test_huge_finite_rate_stops_at_the_joint_limit_with_finite_rows(robot, task4, q0, full, kernel_branches):
    """pdot_d = 1e307 at sample 100: a finite rate of ~1e308 there, q_101 far outside the limits."""
    k = 100
    v = task4.v.copy()
    v[k] = 1e307 * DIRECTION
    bad = dataclasses.replace(task4, v=v)
    err, res = run(robot, bad, q0, "thesis", JointLimitViolation)
    assert_stopped(res, task4, Status.JOINT_LIMIT, index=k + 1, kept=k + 1)
    assert np.all(np.isfinite(res.qdot[k])) and np.abs(res.qdot[k]).max() > 1e300
    q_next = euler_next(res, task4.dt)
    assert np.all(np.isfinite(q_next)) and np.abs(q_next).max() > 1e300
    # qddot of rows 99-100 differences a rate of ~1e308 over dt: it overflows, which only a bypassed
    # boundary check (kernel_branches) can reach; every other kept array stays finite
    assert_same_rows(res, full["thesis"], k)
    assert_kept_clean(res, robot, allow=("qddot",))


# ---------------------------------------------------------------- NONFINITE (regression)
@pytest.mark.parametrize("k", [0, 100])
def test_nonfinite_rate_is_reported_at_its_own_sample_thesis(robot, task4, q0, full, k, kernel_branches):
    """Regression: a non-finite rate at sample k was reported at k+1 and the NaN row kept.

    pdot_d = 1e308 (finite) at sample k: the 6x6 elimination overflows, the rate is inf.
    """
    v = task4.v.copy()
    v[k] = 1e308 * DIRECTION
    bad = dataclasses.replace(task4, v=v)
    err, res = run(robot, bad, q0, "thesis", DivergenceError)
    assert err.index == k and err.time == task4.t[k]
    assert_stopped(res, task4, Status.NONFINITE, index=k, kept=max(k, 1))
    assert "non-finite joint rate" in res.failure.message
    if k == 0:
        np.testing.assert_array_equal(res.qdot[0], np.zeros(7))  # the kernel set the rate to 0
    else:
        assert_same_rows(res, full["thesis"], k)
    assert_kept_clean(res, robot)


def test_nonfinite_rate_is_reported_at_its_own_sample_accurate(robot, task1_spec, task4, q0, full, kernel_branches):
    """The same regression for RK4: the continuous task's pdot_d is 1e308 at t_100 (stage 1 of step 100)."""
    k = 100
    spec = short(task1_spec, 4.0, task4.t[k], task4.t[k], 1e308)
    task = spec.sample()
    err, res = run(robot, task, q0, "accurate", DivergenceError)
    assert err.index == k and err.time == task4.t[k]
    # the last RK4 stage of step k-1 already reads the desired state at t_k: q_k cannot be computed
    assert_stopped(res, task4, Status.NONFINITE_NEXT, index=k, kept=k)
    assert_same_rows(res, full["accurate"], k)
    assert_kept_clean(res, robot)


# ---------------------------------------------------------------- NONFINITE_NEXT
def test_nonfinite_next_configuration_thesis(robot, task1_spec, kernel_branches):
    """At 0.5 Hz (dt = 2 s) a finite rate of ~1e308 makes q_{k+1} = q_k + qdot dt overflow to inf."""
    spec = short(task1_spec, 4.0).with_rate(0.5)
    task = spec.sample()
    assert task.n == 3 and task.dt == 2.0
    start = ik.initial_configuration(robot, task).q
    v = task.v.copy()
    v[1] = 1e307 * DIRECTION
    bad = dataclasses.replace(task, v=v)
    err, res = run(robot, bad, start, "thesis", DivergenceError, **LOOSE)
    assert err.index == 2 and err.time == 4.0
    assert_stopped(res, task, Status.NONFINITE_NEXT, index=2, kept=2)  # keeps 0 .. k = 1
    assert "non-finite joint value" in res.failure.message
    assert np.all(np.isfinite(res.qdot[1]))
    assert not np.all(np.isfinite(euler_next(res, task.dt)))  # the oracle: q_2 overflows
    assert_kept_clean(res, robot)


def test_nonfinite_next_configuration_accurate(robot, task1_spec, task4, q0, full, kernel_branches):
    """pdot_d = 3e307 at t_100 + dt/2: stages 2 and 3 of step 100 are finite (~1e308), their RK4 sum is not."""
    k = 100
    t_half = task4.t[k] + 0.5 * task4.dt
    task = short(task1_spec, 4.0, t_half, t_half, 3e307).sample()
    res = ik.solve(robot, task, q0, integrator="accurate", on_failure="return")
    # stage 4 of step 100 runs at the huge q of stage 3: it is singular there, which stops the step as well
    assert res.failure.status in (Status.NONFINITE_NEXT, Status.SINGULAR)
    assert_stopped(res, task4, res.failure.status, index=k + 1, kept=k + 1)
    assert_same_rows(res, full["accurate"], k + 1)
    assert_kept_clean(res, robot)


def test_nonfinite_intermediate_rk4_stage_stops_the_run(robot, task1_spec, task4, q0, kernel_branches):
    """pdot_d = 5e307 at t_100 + dt/2 only: stages 2 and 3 of step 100 have no finite rate.

    The step from sample 100 cannot be taken; the run must stop there (NONFINITE at 100 or
    NONFINITE_NEXT at 101 by the stopping rule), not carry on with those stages' rates replaced by 0.
    """
    k = 100
    t_half = task4.t[k] + 0.5 * task4.dt
    task = short(task1_spec, 4.0, t_half, t_half, 5e307).sample()
    res = ik.solve(robot, task, q0, integrator="accurate", on_failure="return")
    assert res.failure is not None, f"the run went on to sample {res.n - 1} past a non-finite RK4 stage at t = {t_half} s"
    assert (res.failure.status, res.failure.index) == (Status.NONFINITE_NEXT, k + 1)
    assert res.n == res.failure.index
    assert_kept_clean(res, robot)


# ---------------------------------------------------------------- refused desired data
@pytest.mark.parametrize("bad_value", [np.nan, np.inf])
@pytest.mark.parametrize("field", ["p", "R", "v", "w", "q7", "q7dot"])
def test_nonfinite_desired_task_is_refused_thesis(robot, task4, q0, field, bad_value):
    k = 37
    arr = getattr(task4, field).copy()
    arr[k] = bad_value
    bad = dataclasses.replace(task4, **{field: arr})
    with pytest.raises(InvalidInput, match="sample 37") as info:
        ik.solve(robot, bad, q0, integrator="thesis")
    assert info.value.index == k


@pytest.mark.parametrize("bad_value", [np.nan, np.inf])
def test_nonfinite_desired_task_is_refused_accurate(robot, task1_spec, task4, q0, bad_value):
    """The accurate integrator reads the continuous task: a NaN/inf velocity at t_37 must be named as sample 37."""
    k = 37
    task = short(task1_spec, 4.0, task4.t[k], task4.t[k], bad_value).sample(check=False)
    with pytest.raises(InvalidInput, match="NaN, inf") as info:
        ik.solve(robot, task, q0, integrator="accurate")
    assert info.value.index == k, f"reported sample {info.value.index} for a non-finite value at sample {k} (t = {task4.t[k]} s)"


# ---------------------------------------------------------------- OnlineIK
def desired(task, k):
    return task.p[k], task.R[k], task.v[k], task.w[k], task.q7[k], task.q7dot[k]


def step_refused(online, error_class, *args):
    """Step expecting a refusal; check q and the step count did not move; return the error."""
    q_before, steps_before = online.q, online.steps
    with pytest.raises(error_class) as info:
        online.step(*args)
    np.testing.assert_array_equal(online.q, q_before)
    assert online.steps == steps_before
    err = info.value
    state = err.state
    assert isinstance(state, ik.StepState)
    assert err.time == err.index * online.dt and state.time == err.time
    assert state.index == err.index
    np.testing.assert_array_equal(state.q, q_before)
    return err


def test_online_singular_step_is_refused(robot, task4):
    online = ik.OnlineIK(robot, Q_SINGULAR, task4.dt)
    err = step_refused(online, SingularConfiguration, *desired(task4, 0))
    assert err.index == 0 and err.time == 0.0
    s = err.state
    assert s.status is Status.SINGULAR
    np.testing.assert_array_equal(s.q_next, Q_SINGULAR)  # sample-k failure: no next configuration
    np.testing.assert_array_equal(s.qdot, np.zeros(7))
    assert s.sigma_min == pytest.approx(sigma_min_aug(robot, Q_SINGULAR), abs=1e-15)
    # with the DLS fallback the same step is taken
    dls = ik.OnlineIK(robot, Q_SINGULAR, task4.dt, fallback="dls", **LOOSE)
    assert dls.step(*desired(task4, 0)).status is Status.DLS and dls.steps == 1


def test_online_error_bound_after_good_steps(robot, task4, q0, full):
    online = ik.OnlineIK(robot, q0, task4.dt)
    for k in range(5):
        online.step(*desired(task4, k))
    np.testing.assert_array_equal(online.q, full["thesis"].q[5])  # the same kernel as the batch run
    p, R, v, w, q7, q7dot = desired(task4, 5)
    err = step_refused(online, DivergenceError, p + np.array([0.5, 0.0, 0.0]), R, v, w, q7, q7dot)
    assert err.index == 5 and err.time == pytest.approx(5 * task4.dt, rel=1e-15)
    assert err.state.status is Status.ERROR_BOUND
    ep, _ = pose_error(online.q, p + np.array([0.5, 0.0, 0.0]), R)
    assert np.linalg.norm(err.state.error[:3]) == pytest.approx(ep, rel=1e-9)


def test_online_joint_limit_matches_the_batch_run(narrow_robot, task4, q0):
    batch = ik.solve(narrow_robot, task4, q0, on_failure="return")
    j = batch.failure.index
    online = ik.OnlineIK(narrow_robot, q0, task4.dt)
    for k in range(j - 1):
        online.step(*desired(task4, k))
    err = step_refused(online, JointLimitViolation, *desired(task4, j - 1))
    assert err.index == j and err.time == pytest.approx(j * task4.dt, rel=1e-15)  # a next-sample failure: k + 1
    s = err.state
    assert s.status is Status.JOINT_LIMIT
    np.testing.assert_array_equal(s.q, batch.q[-1])
    np.testing.assert_array_equal(s.q_next, s.q + s.qdot * task4.dt)
    assert not (-0.1 <= s.q_next[0] <= 0.1)


@pytest.mark.parametrize("k", [0, 3])
def test_online_nonfinite_rate_is_refused(robot, task4, q0, k):
    online = ik.OnlineIK(robot, q0, task4.dt)
    for i in range(k):
        online.step(*desired(task4, i))
    p, R, v, w, q7, q7dot = desired(task4, k)
    err = step_refused(online, DivergenceError, p, R, 1e308 * DIRECTION, w, q7, q7dot)
    assert err.index == k and err.state.status is Status.NONFINITE
    np.testing.assert_array_equal(err.state.qdot, np.zeros(7))


def test_online_nonfinite_next_is_refused(robot, task4, q0):
    online = ik.OnlineIK(robot, q0, 2.0, **LOOSE)
    p, R, v, w, q7, q7dot = desired(task4, 0)
    err = step_refused(online, DivergenceError, p, R, 1e307 * DIRECTION, w, q7, q7dot)
    assert err.index == 1 and err.time == 2.0
    assert err.state.status is Status.NONFINITE_NEXT
    assert np.all(np.isfinite(err.state.qdot)) and not np.all(np.isfinite(err.state.q_next))


def test_online_nonfinite_desired_is_refused(robot, task4, q0):
    online = ik.OnlineIK(robot, q0, task4.dt)
    online.step(*desired(task4, 0))
    p, R, v, w, q7, q7dot = desired(task4, 1)
    q_before = online.q
    with pytest.raises(InvalidInput, match="NaN or inf") as info:
        online.step(p, R, v, np.array([0.0, np.nan, 0.0]), q7, q7dot)
    assert info.value.index == 1
    np.testing.assert_array_equal(online.q, q_before)
    assert online.steps == 1


def test_online_reset_restarts_the_step_count(robot, task4, q0):
    online = ik.OnlineIK(robot, q0, task4.dt)
    for k in range(3):
        online.step(*desired(task4, k))
    p, R, v, w, q7, q7dot = desired(task4, 3)
    far = p + np.array([0.5, 0.0, 0.0])
    assert step_refused(online, DivergenceError, far, R, v, w, q7, q7dot).index == 3
    online.reset(q0)
    assert online.steps == 0
    np.testing.assert_array_equal(online.q, q0)
    err = step_refused(online, DivergenceError, far, R, v, w, q7, q7dot)
    assert err.index == 0 and err.time == 0.0
