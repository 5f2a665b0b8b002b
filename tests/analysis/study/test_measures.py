"""The design measures (issue 26): gci, dexterous_volume and link_length_sum against independent oracles;
the on-demand plumbing (computed only when named, an empty cell that reads back, judge)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from oracles.study import SHORT_TASK, write_study

from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt.analysis.study.dexterity import cone_axes, dexterous_volume, grid_over, solve_position_axis
from robosculpt.analysis.study.evaluate import Evaluation, evaluate, judge, required_metrics
from robosculpt.analysis.study.measures import gci, link_length_sum, max_inclination, urdf_link_length_sum
from robosculpt.analysis.study.metrics import METRICS, design_metrics, run_metrics, worst
from robosculpt.analysis.study.study import Study
from robosculpt.analysis.study.table import EvaluationTable
from robosculpt.errors import InvalidInput
from robosculpt.model import DHTable, Robot
from robosculpt.model.chain import KinematicChain
from robosculpt.model.dh import DHJoint

#: The thesis robot, the short task's spec and its run.
ShortRun = tuple[Robot, Any, Any]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> ShortRun:
    """The test study's short task (Task 1's cone, 6 s at 50 Hz) run on the thesis robot: (robot, spec, result)."""
    from robosculpt.ik.integrators import run_spec
    from robosculpt.task import load_spec

    folder = tmp_path_factory.mktemp("short")
    (folder / "short.toml").write_text(SHORT_TASK)
    robot = Robot.default()
    spec = load_spec(folder / "short.toml")
    spec = type(spec)(**{**spec.__dict__, "ik": {"integrator": "accurate"}})
    result = run_spec(robot, spec).result
    assert result.failure is None
    return robot, spec, result


# ---------------------------------------------------------------- gci
def test_gci_is_the_mean_inverse_condition_of_j_aug_recomputed_by_pinocchio(short_run: ShortRun) -> None:
    """A hand computation: J_aug of every sample from Pinocchio's own model of the URDF, numpy's cond."""
    import pinocchio as pin

    _, _, result = short_run
    model = pin.buildModelFromUrdf(str(default_urdf_path()))
    data = model.createData()
    tool = model.getFrameId("tool")
    inverse = []
    for q in result.q:
        J = pin.computeFrameJacobian(model, data, q, tool, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        J_aug = np.vstack([J, np.eye(7)[6]])  # (5.32): the row e_7^T
        inverse.append(1.0 / np.linalg.cond(J_aug))
    assert gci(result) == pytest.approx(float(np.mean(inverse)), rel=1e-9)
    assert 0.0 < gci(result) <= 1.0
    assert run_metrics(result, None)["gci"] == gci(result)


def test_gci_of_a_cartesian_robot_is_one() -> None:
    """Closed form: three prismatic joints along x, y, z have J = [I; 0] (6x3), every singular value 1, kappa = 1."""
    from robosculpt.model.measures import measures_batch

    robot = Robot.from_urdf_string(_urdf(prismatic_only=True))
    rng = np.random.default_rng(4)
    J = np.array([robot.jacobian(q) for q in rng.uniform(-0.4, 0.4, (20, 3))])
    kappa = measures_batch(J, "geometric", space="position").condition()

    class Run:
        condition = kappa

    assert gci(Run()) == pytest.approx(1.0, abs=1e-12)  # type: ignore[arg-type]  # only .condition is read


# ---------------------------------------------------------------- dexterous volume
def _urdf(wrist_limit: float = 0.6, prismatic_only: bool = False) -> str:
    """A gantry (x, y, z, +-0.5 m), a Z-Y-Z wrist (the Y joint within +-wrist_limit rad) and a tool stroke 0..0.08 m along z.

    The tool axis is Rz(q4) Ry(q5) Rz(q6) e_z: its angle from +z is |q5|, so it reaches every axis within
    wrist_limit of +z at every position the gantry reaches, and no axis beyond it.
    """
    joints = [
        ("px", "prismatic", "1 0 0", -0.5, 0.5),
        ("py", "prismatic", "0 1 0", -0.5, 0.5),
        ("pz", "prismatic", "0 0 1", -0.5, 0.5),
    ]
    if not prismatic_only:
        joints += [
            ("r1", "revolute", "0 0 1", -math.pi, math.pi),
            ("r2", "revolute", "0 1 0", -wrist_limit, wrist_limit),
            ("r3", "revolute", "0 0 1", -math.pi, math.pi),
            ("p7", "prismatic", "0 0 1", 0.0, 0.08),
        ]
    links = ["base_link", *(f"l{k}" for k in range(len(joints)))]
    xml = ['<robot name="gantry">', '<link name="world"/>', *(f'<link name="{n}"/>' for n in links), '<link name="tool"/>']
    xml.append('<joint name="base_fixed" type="fixed"><parent link="world"/><child link="base_link"/></joint>')
    for k, (name, kind, axis, lo, hi) in enumerate(joints):
        xml.append(
            f'<joint name="{name}" type="{kind}"><parent link="{links[k]}"/><child link="{links[k + 1]}"/>'
            f'<origin xyz="0 0 0"/><axis xyz="{axis}"/><limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/></joint>'
        )
    xml.append(
        f'<joint name="tool_fixed" type="fixed"><parent link="{links[-1]}"/><child link="tool"/><origin xyz="0 0 0.05"/></joint>'
    )
    return "\n".join([*xml, "</robot>"])


#: The cone's frame: z_s = -z of the world, so the access direction -z_s, into the cavity, is +z.
DOWN = np.diag([1.0, -1.0, -1.0])


def _gantry_case(wrist_limit: float, inclination: float) -> tuple[Robot, Any, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    robot = Robot.from_urdf_string(_urdf(wrist_limit))
    rng = np.random.default_rng(7)
    centres = np.array([0.10, 0.0, 0.10]) + rng.uniform(-0.01, 0.01, (30, 3))
    seeds = np.zeros((5, 7))
    seeds[:, :3] = centres[:5] - [0.0, 0.0, 0.09]
    seeds[:, 4], seeds[:, 6] = 0.05, 0.04
    chain = KinematicChain.of(robot)
    assert chain is not None
    positions = chain.kinematics(seeds)[0]
    grid = grid_over(centres, np.zeros(3), DOWN, step=0.01, margin=0.005)
    return robot, grid, cone_axes(DOWN, inclination), seeds, positions, centres


def test_a_box_dexterous_throughout_has_its_volume() -> None:
    robot, grid, axes, seeds, positions, centres = _gantry_case(wrist_limit=0.6, inclination=0.5)
    volume, dexterous = dexterous_volume(robot, grid, axes, seeds, positions)
    box = np.prod(centres.max(axis=0) - centres.min(axis=0) + 2 * 0.005)  # the bounding box grown by the margin
    assert dexterous.all() and volume == pytest.approx(box, rel=1e-12)
    assert axes.shape == (17, 3) and np.degrees(np.arccos(axes[:, 2]).max()) == pytest.approx(np.degrees(0.5))


def test_a_cone_wider_than_the_wrist_allows_has_no_dexterous_volume() -> None:
    robot, grid, axes, seeds, positions, _ = _gantry_case(wrist_limit=0.3, inclination=0.5)
    volume, dexterous = dexterous_volume(robot, grid, axes, seeds, positions)
    assert volume == 0.0 and not dexterous.any()
    inner = cone_axes(DOWN, 0.5, rings=2)[:9]  # the access direction and the ring at 0.25 rad: within the limit
    assert dexterous_volume(robot, grid, inner, seeds, positions)[1].all()


def test_the_ik_reaches_what_it_says_and_brute_force_misses_what_it_misses(short_run: ShortRun) -> None:
    """The thesis robot with its joints 1-6 held to the run's range (+-0.15 rad), a 0.3 rad cone on a 1 cm grid:
    every pair said reached is, by Pinocchio's forward kinematics; a few said unreachable are not reached
    by a bounded least-squares solve (scipy) from their seed and 6 random starts either."""
    from scipy.optimize import least_squares

    _, spec, result = short_run
    table = DHTable.load(default_table_path())
    lo, hi = result.q.min(axis=0), result.q.max(axis=0)
    for k in range(6):
        table = table.with_joint(f"joint{k + 1}", lower=float(lo[k] - 0.15), upper=float(hi[k] + 0.15))
    robot = Robot.from_dh(table)
    chain = KinematicChain.of(robot)
    assert chain is not None
    cone = spec.cone
    grid = grid_over(result.task.p, cone.origin, cone.rotation, step=0.01)
    axes = cone_axes(cone.rotation, 0.3)
    k = axes.shape[0]
    near = np.argmin(np.linalg.norm(grid.points[:, None] - result.task.p[None], axis=2), axis=1)
    targets, wanted = np.repeat(grid.points, k, axis=0), np.tile(axes, (grid.points.shape[0], 1))
    reached, q = solve_position_axis(
        chain, robot.limits.lower, robot.limits.upper, np.repeat(result.q[near], k, 0), targets, wanted
    )
    assert 0.2 < reached.mean() < 1.0  # some reached, some not: the case tests both ways
    for i in np.flatnonzero(reached):
        T = robot.fk(q[i])
        assert np.linalg.norm(T[:3, 3] - targets[i]) <= 1e-5 and np.arccos(min(1.0, T[:3, 2] @ wanted[i])) <= 1e-4
        assert np.all(q[i] >= robot.limits.lower) and np.all(q[i] <= robot.limits.upper)

    def residual(x: np.ndarray, p: np.ndarray, a: np.ndarray) -> np.ndarray:
        T = robot.fk(x)
        return np.concatenate([T[:3, 3] - p, T[:3, 2] - a])

    def jac(x: np.ndarray, p: np.ndarray, a: np.ndarray) -> np.ndarray:
        T, J = robot.fk(x), robot.jacobian(x)
        z = T[:3, 2]
        return np.vstack([J[:3], -np.cross(z[:, None], J[3:], axis=0)])  # dz = w x z

    rng = np.random.default_rng(11)
    missed = np.flatnonzero(~reached)
    for i in rng.choice(missed, size=2, replace=False):
        starts = [result.q[near[i // k]], *rng.uniform(robot.limits.lower, robot.limits.upper, (6, 7))]
        best = min(
            np.linalg.norm(
                least_squares(
                    residual,
                    np.clip(x0, robot.limits.lower, robot.limits.upper),
                    jac=jac,
                    bounds=(robot.limits.lower, robot.limits.upper),
                    args=(targets[i], wanted[i]),
                    max_nfev=200,
                ).fun
            )
            for x0 in starts
        )
        assert best > 1e-5, i  # no start reaches it either


def test_the_run_s_dexterous_volume_is_computed_only_when_named(short_run: ShortRun) -> None:
    robot, spec, result = short_run
    assert "dexterous_volume" not in run_metrics(result, None)
    named = run_metrics(result, None, robot=robot, spec=spec, names={"dexterous_volume"})
    cone = spec.cone
    box = grid_over(result.task.p, cone.origin, cone.rotation).box_volume
    assert max_inclination(spec) == pytest.approx(math.pi / 6)
    assert named["dexterous_volume"] == pytest.approx(box, rel=1e-12)  # the thesis robot holds every axis of the cone there
    with pytest.raises(InvalidInput, match="dexterous_volume: needs the robot"):
        run_metrics(result, None, names={"dexterous_volume"})


# ---------------------------------------------------------------- link_length_sum
def test_link_length_sum_of_the_committed_table_by_hand() -> None:
    # urdf/robosculpt_dh.toml: a = 0 on every row; d = 0.070, 0.070, 0.075, 0.070, 0.070, 0.065 and the prismatic 0.
    assert link_length_sum(DHTable.load(default_table_path())) == pytest.approx(0.420, abs=1e-15)
    # its URDF: joint1 ... joint6 carry those d's (base_fixed and the frames' fixed joints have no translation)
    assert urdf_link_length_sum(default_urdf_path().read_text(), "tool") == pytest.approx(0.420, abs=1e-12)


def test_link_length_sum_counts_a_and_d_but_not_the_stroke_nor_the_placements() -> None:
    rows = (
        DHJoint("j1", "revolute", 0.0, 0.10, -0.02, 0.0, -1.0, 1.0),
        DHJoint("j2", "revolute", 0.0, -0.03, 0.25, 1.0, -1.0, 1.0),
        DHJoint("j3", "prismatic", 0.0, 0.01, 0.0, 0.0, 0.0, 0.5),
    )
    from robosculpt.model.dh import Placement

    table = DHTable(rows, base=Placement((1.0, 2.0, 3.0)), tool=Placement((0.0, 0.0, 0.3)))
    assert link_length_sum(table) == pytest.approx(0.10 + 0.02 + 0.03 + 0.25 + 0.01, abs=1e-15)


def test_a_design_s_link_length_sum_follows_its_d3(tmp_path: Path) -> None:
    from robosculpt.analysis.study.design import build_design

    study = Study.load(write_study(tmp_path))
    assert design_metrics(build_design(study, (0.09, 0.01))) == {"link_length_sum": pytest.approx(0.420 - 0.075 + 0.09)}
    assert METRICS["link_length_sum"].scope == "design" and METRICS["gci"].scope == "run"


# ---------------------------------------------------------------- plumbing: worst, judge, the table
def test_worst_leaves_out_a_metric_a_task_did_not_compute() -> None:
    rows = [{"gci": 0.3, "dexterous_volume": 2.0, "max_qdot": 1.0}, {"gci": 0.2, "max_qdot": 3.0}]
    assert worst(rows) == {"gci": 0.2, "max_qdot": 3.0}
    assert worst([rows[0], {**rows[1], "dexterous_volume": 1.5}])["dexterous_volume"] == 1.5


def _metrics() -> dict[str, float]:
    return {m: 0.5 for m, spec in METRICS.items() if not spec.on_demand}


def test_a_not_computed_metric_is_no_violation_unless_named(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path))
    metrics = {**_metrics(), "min_head_distance": 0.01, "max_err_pos": 1e-6}
    assert "dexterous_volume" not in required_metrics(study)
    assert judge(study, metrics) == ("ok", "", 0.0)
    path = write_study(tmp_path)
    path.write_text(path.read_text() + '[[constraint]]\nmetric = "dexterous_volume"\nat_least = 1e-5\n')
    named = Study.load(path)
    assert "dexterous_volume" in required_metrics(named)
    status, reason, violation = judge(named, metrics)
    assert (status, violation) == ("infeasible", math.inf) and "dexterous_volume" in reason
    assert judge(named, {**metrics, "dexterous_volume": 2e-5}) == ("ok", "", 0.0)


def test_an_empty_on_demand_cell_reads_back_and_a_named_one_must_be_there(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path))
    metrics = {**_metrics(), "min_head_distance": 0.01, "max_err_pos": 1e-6, "feasible_fraction": 1.0}
    table = EvaluationTable(tmp_path / "evaluations.csv", study)
    table.create()
    table.append(Evaluation(0, (0.08, 0.01), metrics, "ok", "", 0.0, 1.0, "h:1"))
    back = table.read()
    assert back[0].metrics == metrics and "dexterous_volume" not in back[0].metrics
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace('maximize = "min_mu1"', 'maximize = "dexterous_volume"'))
    named = Study.load(path)
    other = EvaluationTable(tmp_path / "named.csv", named)
    other.create()
    other.append(
        Evaluation(0, (0.08, 0.01), metrics, "infeasible", "dexterous_volume is not a finite number", math.inf, 1.0, "h")
    )
    with pytest.raises(InvalidInput, match="with every metric the study computes"):
        other.read()


def test_an_evaluation_computes_the_dexterous_volume_only_when_its_study_names_it(tmp_path: Path) -> None:
    path = write_study(tmp_path)
    path.write_text(path.read_text() + '[[constraint]]\nmetric = "dexterous_volume"\nat_least = 1e-6\n')
    ev = evaluate((Study.load(path), 0, (0.08, 0.012)))
    assert ev.status != "failed", ev.reason
    assert ev.metrics["dexterous_volume"] > 1e-6 and ev.metrics["link_length_sum"] == pytest.approx(0.425)
    assert 0.0 < ev.metrics["gci"] <= 1.0
    plain = evaluate((Study.load(write_study(tmp_path)), 0, (0.08, 0.012)))
    assert "dexterous_volume" not in plain.metrics and plain.metrics["gci"] == ev.metrics["gci"]


def test_a_urdf_design_s_link_length_sum_is_its_joint_origins(tmp_path: Path) -> None:
    """A URDF robot: the committed URDF's joint origins on the way to ``tool`` (their d's, 0.420 m), the base moved
    (``base.xyz.x``, the joint from ``world``) not counted."""
    from robosculpt.analysis.study.design import build_design

    path = write_study(tmp_path)
    text = path.read_text().replace(
        'name = "joint3.d"\nlower = 0.06\nupper = 0.10', 'name = "base.xyz.x"\nlower = -0.1\nupper = 0.1'
    )
    path.write_text(f'[robot]\nurdf = "{default_urdf_path()}"\n' + text)
    study = Study.load(path)
    assert study.robot.table is None
    assert design_metrics(build_design(study, (0.05, 0.01)))["link_length_sum"] == pytest.approx(0.420, abs=1e-12)
    urdf = _urdf()  # the gantry: only the tool's 0.05 m offset has a length
    assert urdf_link_length_sum(urdf, "tool") == pytest.approx(0.05, abs=1e-15)
    with pytest.raises(InvalidInput, match="no such link"):
        urdf_link_length_sum(urdf, "hand")


def test_the_inclination_bound_of_a_cone_task_is_its_law_s() -> None:
    """tanh law: |phi| < phibar (4.7); a constant inclination: its |phi| (Task 1's phibar is pi/6, planar_rrp's phi 0)."""
    from dataclasses import replace

    from robosculpt.task import load_spec
    from robosculpt.task.cone.orientation import OrientationLaw

    task1 = load_spec("task1")
    assert max_inclination(task1) == pytest.approx(math.pi / 6, abs=1e-15)
    assert max_inclination(load_spec("planar_rrp")) == 0.0
    tilted = replace(task1, orientation=OrientationLaw(inclination=-0.2))
    assert max_inclination(tilted) == pytest.approx(0.2, abs=1e-15)
    assert max_inclination(replace(task1, orientation=OrientationLaw(nominal_inclination=-0.4))) == pytest.approx(0.4)
