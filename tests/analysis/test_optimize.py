"""Design studies: the file's checks, the searches' determinism, the metrics against a direct re-run, and the
same evaluations table in this process, on a LocalCluster and on an external `dask scheduler` + 2 `dask worker`s."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from oracles.study import ExternalCluster, table, write_study

from robosculpt._resources import default_table_path
from robosculpt.analysis.collisions import collision_report
from robosculpt.analysis.executor import DaskExecutor, SerialExecutor
from robosculpt.analysis.optimize import StudyFolder, best_of, run_study
from robosculpt.analysis.study_eval import PENALTY, Evaluation, evaluate, loss
from robosculpt.analysis.study_file import Study
from robosculpt.analysis.study_search import candidate_count, grid_points, make_search
from robosculpt.errors import InvalidInput
from robosculpt.ik.integrators import run_spec
from robosculpt.model import DHTable, Robot
from robosculpt.task import load_spec


@pytest.fixture
def study(tmp_path: Path) -> Study:
    return Study.load(write_study(tmp_path))


def _rerun(folder: Path, d3: float, c_cl: float) -> dict[str, float]:
    """The design re-run without the study's code: dh table edit, task file, run_spec, distances at every sample."""
    robot = Robot.from_dh(DHTable.load(default_table_path()).with_joint("joint3", d=d3))
    spec = load_spec(folder / "short.toml").with_cone(clearance_margin=c_cl)
    spec = type(spec)(**{**spec.__dict__, "ik": {"integrator": "accurate"}})
    result = run_spec(robot, spec).result
    assert result.failure is None
    report = collision_report(robot, result, stride=1)
    return {
        "min_mu1": float(result.manipulability.min()),
        "min_head_distance": float(report.min_distance["arm_head"].min()),
        "max_err_pos": float(result.err_pos_norm.max()),
        "max_qdot": float(np.abs(result.qdot).max()),
    }


# ---------------------------------------------------------------- the study file
@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ('name = "joint3.d"', 'name = "joint9.d"', "parameter[0].name"),
        ('name = "joint3.d"', 'name = "joint3.length"', "parameter[0].name"),
        ('name = "cavity.clearance_margin"', 'name = "cavity.tilt.z"', "parameter[1].name"),
        ("lower = 0.06\nupper = 0.10", "lower = 0.10\nupper = 0.06", "parameter[0] (joint3.d)"),
        ('maximize = "min_mu1"', 'maximize = "max_happiness"', "objective.maximize"),
        ('metric = "max_err_pos"', 'metric = "err"', "constraint[1].metric"),
        ('method = "cmaes"', 'method = "bayes"', "search.method"),
        ("budget = 12", "budget = 0", "search.budget"),
        ('integrator = "accurate"', 'integrator = "euler"', "task[0].integrator"),
        ('file = "short.toml"', 'file = "nowhere.toml"', "task"),
    ],
)
def test_each_mistake_is_one_error_naming_its_field(tmp_path: Path, old: str, new: str, field: str) -> None:
    path = write_study(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    with pytest.raises(InvalidInput) as err:
        Study.load(path)
    assert err.value.field is not None and err.value.field.startswith(field), err.value


def test_urdf_robot_varies_only_limits_and_base(tmp_path: Path) -> None:
    path = write_study(tmp_path)
    text = path.read_text()
    urdf = f'[robot]\nurdf = "{Robot.default().source}"\n'
    path.write_text(urdf + text)
    with pytest.raises(InvalidInput, match="only the limits"):
        Study.load(path)
    path.write_text(
        urdf + text.replace('"joint3.d"', '"joint3.upper"').replace("lower = 0.06\nupper = 0.10", "lower = 2.0\nupper = 3.0")
    )
    study = Study.load(path)
    ev = evaluate((study, 0, (2.5, 0.01)))
    assert ev.status in ("ok", "infeasible") and ev.metrics, ev.reason


# ---------------------------------------------------------------- the searches
def test_random_candidates_come_from_their_index(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path, method="random", budget=7))
    batch = make_search(study).ask()
    assert [c.index for c in batch] == list(range(7))
    u3 = np.random.default_rng([3, 4]).random(2)  # seed 3, candidate 4
    assert batch[4].values == pytest.approx((0.06 + 0.04 * u3[0], 0.005 + 0.015 * u3[1]), abs=0)


def test_grid_has_at_most_budget_points() -> None:
    assert [grid_points(b, 2) for b in (1, 3, 4, 8, 9, 200)] == [1, 1, 2, 2, 3, 14]
    assert grid_points(1000, 3) == 10 and grid_points(999, 3) == 9


def test_cmaes_is_deterministic_and_depends_on_the_losses(study: Study) -> None:
    def generations(score: object) -> list[tuple[float, ...]]:
        search, out = make_search(study), []
        while batch := search.ask():
            out += [c.values for c in batch]
            search.tell(batch, [score(c.values) for c in batch])  # type: ignore[operator]
        return out

    a = generations(lambda v: (v[0] - 0.09) ** 2)
    assert len(a) == candidate_count(study) == 12
    assert a == generations(lambda v: (v[0] - 0.09) ** 2)
    assert a != generations(lambda v: (v[1] - 0.01) ** 2)


def test_constraint_rule_orders_feasible_then_violation_then_failed(study: Study) -> None:
    ok = Evaluation(0, (0.07, 0.01), {"min_mu1": 5e-4}, "ok")
    better = Evaluation(1, (0.07, 0.01), {"min_mu1": 7e-4}, "ok")
    near = Evaluation(2, (0.07, 0.01), {"min_mu1": 9e-4}, "infeasible", "x", 0.1)
    far = Evaluation(3, (0.07, 0.01), {"min_mu1": 9e-4}, "infeasible", "x", 2.0)
    failed = Evaluation(4, (0.07, 0.01), {}, "failed", "x", math.inf)
    order = sorted([failed, far, ok, near, better], key=lambda e: loss(study, e))
    assert [e.index for e in order] == [1, 0, 2, 3, 4]
    assert loss(study, near) >= PENALTY
    assert best_of(study, [failed, far, ok, near, better]) is better


# ---------------------------------------------------------------- metrics against a direct re-run
def test_an_evaluation_matches_its_design_rerun_directly(study: Study, tmp_path: Path) -> None:
    ev = evaluate((study, 0, (0.08, 0.012)))
    direct = _rerun(tmp_path, 0.08, 0.012)
    for name, value in direct.items():
        assert ev.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    assert ev.feasible == (direct["min_head_distance"] >= 0.005 and direct["max_err_pos"] <= 1e-5)


def test_an_unreachable_design_is_infeasible_with_its_reason(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path))
    ev = evaluate((study, 5, (0.06, 0.005)))
    assert ev.status == "infeasible" and "min_head_distance" in ev.reason  # c_cl = 5 mm: the thesis's unsafe run
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace('name = "cavity.clearance_margin"', 'name = "cavity.origin.x"'))
    far = evaluate((Study.load(path), 0, (0.08, 5.0)))  # the cone 5 m away
    assert far.status == "failed" and far.metrics == {} and far.reason.startswith("short:"), far.reason


# ---------------------------------------------------------------- executors: the same table
@pytest.mark.slow
@pytest.mark.subprocess
def test_same_table_here_on_a_local_cluster_and_on_an_external_scheduler(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path))
    tables, bests = [], []
    for name, make in (
        ("serial", SerialExecutor),
        ("local", lambda: DaskExecutor(None, 2)),
        ("external", None),
    ):
        folder = tmp_path / name
        if make is None:
            with ExternalCluster(2) as cluster:
                executor = DaskExecutor(cluster.address)
                assert executor.workers == 2 and executor.shares_host
                try:
                    result = run_study(StudyFolder(folder, study), executor)
                finally:
                    executor.close()
        else:
            executor = make()
            try:
                result = run_study(StudyFolder(folder, study), executor)
            finally:
                executor.close()
        tables.append(table(folder / "evaluations.csv"))
        bests.append(result.best)
    assert len(tables[0]) == 12 and [int(r["index"]) for r in tables[0]] == list(range(12))
    assert tables[0] == tables[1] == tables[2]
    assert len({ev.worker for ev in result.evaluations}) == 2  # both external workers took candidates
    best = bests[0]
    assert best is not None and all(b is not None and b.index == best.index for b in bests)
    feasible = [r for r in tables[0] if r["feasible"] == "true"]  # brute force over the table
    assert int(max(feasible, key=lambda r: float(r["min_mu1"]))["index"]) == best.index
    direct = _rerun(tmp_path, *best.values)
    assert direct["min_head_distance"] >= 0.005 and direct["max_err_pos"] <= 1e-5
    assert direct["min_mu1"] == pytest.approx(best.metrics["min_mu1"], rel=1e-12)


def test_a_folder_with_a_study_needs_resume(tmp_path: Path, study: Study) -> None:
    run_study(StudyFolder(tmp_path / "out", study), SerialExecutor())
    with pytest.raises(InvalidInput, match="already holds a study"):
        StudyFolder(tmp_path / "out", study)
    other = Study.load(write_study(tmp_path, budget=11))
    with pytest.raises(InvalidInput, match="another study"):
        StudyFolder(tmp_path / "out", other, resume=True)
    resumed = run_study(StudyFolder(tmp_path / "out", study, resume=True), SerialExecutor())
    assert resumed.resumed == 12 and len(resumed.evaluations) == 12
