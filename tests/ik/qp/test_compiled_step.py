"""The compiled constrained step against today's Python step (reference.PythonStep), and its broad phase
against every pair computed every step."""

from dataclasses import dataclass

import numpy as np
import pytest

from robosculpt import ik
from robosculpt.ik.qp.broadphase import pair_speed_bounds
from robosculpt.ik.qp.constraints import Constraint, robot_reach
from robosculpt.ik.qp.placements import JointPlacements
from robosculpt.ik.qp.reference import PythonStep
from robosculpt.ik.qp.step import ConstrainedStep, default_terms
from robosculpt.ik.qp.stepper import desired_at
from robosculpt.ik.qp.terms import ObjectiveState, Term
from robosculpt.model import CollisionScene
from robosculpt.task import PatientModel, load_spec

GAINS = ik.Gains.uniform(20.0)
SAFE = ik.ConstrainedSettings(rows="axis", clearance="inequality")
#: Rates (rad/s, m/s) agree to this: w_post = 1e-10 leaves H's null-space direction with an eigenvalue of
#: 1e-10, so rounding of 1e-16 in f moves the solution by ~1e-6 along it (measured: <= 1e-7 on Task 1).
RATE_TOL = 1e-6
#: With the collision dampers: the compiled step starts each pair's GJK from its last direction, the reference from
#: the centres; where GJK stops for lack of progress (a cylinder's rims) the two witness normals differ by ~1e-6 rad,
#: which moves the rates of a step bound by a damper by as much (measured: 1.6e-6 on Task 1 at 200 Hz).
DAMPER_RATE_TOL = 5e-6
#: Where two rows bind at once (Task 2: the sphere and a damper, nearly parallel), the warm start's ~1e-6 rad in a
#: damper's normal moves the rates ~20x more (measured: 2.0e-5 at one step of Task 2 at 200 Hz; 1.8e-6 when the
#: compiled step's GJK starts cold, as the reference's does).
TWO_ROWS_RATE_TOL = 5e-5
#: Two coal calls on the same pair and placements (computeDistance, computeDistances) differ by up to ~5e-7 m.
COAL_NOISE = 2e-6


#: Task 1's rate in the lockstep (Hz): the preset's 800 Hz makes 48,001 Python reference steps (about 3 min); the two
#: steps' agreement and the broad phase's bound do not depend on the rate, and 200 Hz keeps every sample of the path.
LOCKSTEP_RATE = 200.0


def _lockstep(robot, name, settings, samples=None, rate=None):
    """Both steps at the same q, desired sample and time, every sample of the task (at ``rate``, else the preset's);
    q advanced by the reference's rate. Returns the largest rate difference of the steps that one row at most binds,
    the active-set mismatches, per step q, the time and which pairs the compiled step measured, the compiled step, and
    the largest rate difference of the steps that two rows or more bind."""
    spec = load_spec(name)
    task = (spec if rate is None else spec.with_rate(rate)).sample()
    q = ik.qp.constrained_initial(robot, task, settings, GAINS)
    patient = PatientModel.for_cone(task.cone, task.spec.patient) if settings.collisions else None
    ref = PythonStep(robot, task.cone, patient, GAINS, settings, q)
    new = ConstrainedStep(robot, task.cone, patient, GAINS, settings, q)
    worst, mismatches, trace, worst_two = 0.0, [], [], 0.0
    for k in range(task.n if samples is None else samples):
        t = k * task.dt
        d = desired_at(task, t)
        a = ref.step(q, task.dt, t, d)
        b = new.step(q, task.dt, t, d)
        diff = max(float(np.abs(a.qdot - b.qdot).max()), abs(a.alpha - b.alpha))
        if len(a.active_names) >= 2:
            worst_two = max(worst_two, diff)
        else:
            worst = max(worst, diff)
        if (a.active, a.active_names, a.ok) != (b.active, b.active_names, b.ok):
            mismatches.append((k, a.active_names, b.active_names))
        np.testing.assert_allclose(b.J, a.J, atol=1e-12)
        np.testing.assert_allclose(b.rows.fb, a.rows.fb, atol=1e-12)
        assert abs(a.residual - b.residual) <= RATE_TOL and a.err_prismatic == pytest.approx(b.err_prismatic, abs=1e-15)
        if new.collisions is not None:
            trace.append((q.copy(), t, new.collisions.stamp == t, new.collisions.lower_bounds(t)))
        q = q + a.qdot * task.dt
    return worst, mismatches, trace, new, worst_two


@pytest.fixture(scope="module")
def task1_lockstep(robot):
    return _lockstep(robot, "task1", SAFE, rate=LOCKSTEP_RATE)


@pytest.mark.slow
def test_compiled_step_matches_python_on_every_sample_of_task1(task1_lockstep):
    worst, mismatches, trace, _, worst_two = task1_lockstep
    assert len(trace) == load_spec("task1").with_rate(LOCKSTEP_RATE).sample().n
    assert not mismatches, mismatches[:5]
    assert worst <= DAMPER_RATE_TOL and worst_two <= DAMPER_RATE_TOL


@pytest.mark.slow
def test_compiled_step_matches_python_on_every_sample_of_task2(robot):
    worst, mismatches, trace, _, worst_two = _lockstep(robot, "task2", SAFE, rate=LOCKSTEP_RATE)
    assert len(trace) == load_spec("task2").with_rate(LOCKSTEP_RATE).sample().n
    assert not mismatches, mismatches[:5]
    assert worst <= DAMPER_RATE_TOL and worst_two <= TWO_ROWS_RATE_TOL


@pytest.mark.slow
def test_broad_phase_never_skips_a_pair_within_the_influence_distance(robot, task1_lockstep):
    """Every pair computed every step (coal, all pairs): a pair within the influence distance was measured
    that step, and every skipped pair's lower bound is below its distance."""
    _, _, trace, step, _ = task1_lockstep
    scene = CollisionScene(robot, step.collisions.scene.patient)
    influence = step.collisions.influence
    skipped = 0
    for q, _, measured, lower in trace[::2]:
        d = scene.distances(q)
        assert np.all(measured[d < influence])
        assert np.all(lower[~measured] <= d[~measured] + COAL_NOISE)
        skipped += int((~measured).sum())
    assert skipped > 0.5 * len(trace[::2]) * len(scene.pairs)  # the broad phase does skip most pairs


def test_pair_speed_bounds_hold_for_random_motions(robot):
    """|distance(q + h qdot) - distance(q)| / h <= the pair's bound for random configurations and joint rates
    at the speed limits (coal's distances; the bound holds over any interval, so h need not be small)."""
    task = load_spec("task1").sample()
    scene = CollisionScene(robot, PatientModel.for_cone(task.cone, task.spec.patient))
    v_max = np.minimum(np.asarray(robot.model.velocityLimit), SAFE.speed_bounds(robot))
    bound = pair_speed_bounds(scene, v_max)
    rng = np.random.default_rng(7)
    lo, hi = robot.limits.lower, robot.limits.upper
    worst = 0.0
    h = 1e-2  # s: the bound holds over any interval of motion at |qdot| <= v_max, and coal's 1e-6 m noise stays small
    for _ in range(300):
        q = rng.uniform(lo + 1e-3, hi - 1e-3)
        qdot = v_max * rng.choice([-1.0, 1.0], size=robot.nq)
        rate = np.abs(scene.distances(q + h * qdot) - scene.distances(q)) / h
        fixed = bound == 0.0  # the base against the head: neither moves
        assert np.all(rate[fixed] <= 1e-5 / h)
        worst = max(worst, float((rate[~fixed] / bound[~fixed]).max()))
    assert worst <= 1.0 + 1e-4
    assert worst > 0.05  # the bound is not vacuous
    assert bound.max() < robot_reach(robot, robot.q_mid) * float(v_max.sum())  # and tighter than the whole robot's


def test_other_settings_match_python(robot):
    """The full rows (L of (5.21)), the equality clearance and no dampers, over the first samples."""
    settings = ik.ConstrainedSettings(rows="full", clearance="equality", collisions=False)
    worst, mismatches, _, _, worst_two = _lockstep(robot, "task1", settings, samples=3000)
    assert not mismatches and max(worst, worst_two) <= RATE_TOL


def test_joint_placements_read_in_place(robot):
    import pinocchio as pin

    view = JointPlacements(robot.model, robot.data)
    assert view.view is not None  # this Pinocchio's layout: no copying
    rng = np.random.default_rng(3)
    for _ in range(5):
        pin.forwardKinematics(robot.model, robot.data, rng.uniform(robot.limits.lower, robot.limits.upper))
        P = view.refresh()
        for j in range(robot.model.njoints):
            M = robot.data.oMi[j]
            np.testing.assert_array_equal(P[j, :9].reshape(3, 3, order="F"), M.rotation)
            np.testing.assert_array_equal(P[j, 9:], M.translation)


@dataclass(frozen=True)
class HoldJoint(Term):
    """weight qdot_j^2: a new objective as a new class."""

    joint: int
    weight: float

    def add(self, s: ObjectiveState, H: np.ndarray, f: np.ndarray) -> None:
        H[self.joint, self.joint] += self.weight


class NoForward(Constraint):
    """u^T v_tool <= 0: the tool may not advance along u (a new constraint)."""

    name = "joint_position"

    def __init__(self, u: np.ndarray) -> None:
        self.u = u

    def rows(self, ctx):
        r = ctx.robot
        joint = r.model.frames[r.tool_id].parentJoint
        return (self.u @ ctx.point_jacobian(joint, r.fk(ctx.q)[:3, 3]))[None], np.zeros(1), [self.name]


def test_a_new_term_and_constraint_take_effect(robot):
    task = load_spec("task1").sample()
    settings = ik.ConstrainedSettings(rows="position", clearance="off", collisions=False)
    q = ik.qp.constrained_initial(robot, task, settings, GAINS)
    d = desired_at(task, task.dt)
    plain = ConstrainedStep(robot, task.cone, None, GAINS, settings, q).step(q, task.dt, 0.0, d)
    terms = [*default_terms(settings, GAINS, True), HoldJoint(0, 1e6)]
    held = ConstrainedStep(robot, task.cone, None, GAINS, settings, q, terms=terms)
    out = held.step(q, task.dt, 0.0, d)
    assert abs(plain.qdot[0]) > 1e-3 and abs(out.qdot[0]) < 1e-3 * abs(plain.qdot[0])
    assert np.abs(out.qdot[1:] - plain.qdot[1:]).max() > 1e-4  # the other joints take over
    u = d.v / np.linalg.norm(d.v)
    capped = ConstrainedStep(robot, task.cone, None, GAINS, settings, q)
    capped.constraints.append(NoForward(u))
    out = capped.step(q, task.dt, 0.0, d)
    J = out.J[:3]
    assert u @ J @ plain.qdot > 1e-4 and u @ J @ out.qdot <= 1e-9
    assert "joint_position" in out.active_names and out.alpha < 1.0
