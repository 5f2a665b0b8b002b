"""A study over a cohort of anatomies: feasible_fraction and the quantiles against each anatomy run by hand, early
rejection ranking as full evaluation, the tasks table, the same table on 1 and 2 workers, a changed cohort refused."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from oracles.study import ExternalCluster, table, write_cohort_study

from robosculpt.analysis.executor import DaskExecutor, SerialExecutor
from robosculpt.analysis.study.cohort import allowed_failures
from robosculpt.analysis.study.evaluate import evaluate, loss
from robosculpt.analysis.study.folder import StudyFolder
from robosculpt.analysis.study.run import run_study
from robosculpt.analysis.study.study import Study
from robosculpt.errors import InvalidInput

#: (joint3.d, c_cl): all five anatomies clear the head, three of five, none (mixed, from the tilts' distances).
DESIGNS = ((0.07, 0.012), (0.07, 0.0105), (0.09, 0.010), (0.07, 0.009))


def _by_hand(study: Study, values: tuple[float, float]) -> list[dict[str, float] | None]:
    """Each anatomy's run, without the study's combination: the DH table and the task edited, run_spec, distances."""
    from robosculpt._resources import default_table_path
    from robosculpt.analysis.collisions import collision_report
    from robosculpt.ik.integrators import run_spec
    from robosculpt.model import DHTable, Robot
    from robosculpt.task import load_spec

    d3, c_cl = values
    robot = Robot.from_dh(DHTable.load(default_table_path()).with_joint("joint3", d=d3))
    out: list[dict[str, float] | None] = []
    for task in study.anatomies:
        spec = load_spec(task.base / f"{task.label}.toml").with_cone(clearance_margin=c_cl)
        spec = type(spec)(**{**spec.__dict__, "ik": {"integrator": "accurate"}})
        result = run_spec(robot, spec).result
        if result.failure is not None:
            out.append(None)
            continue
        head = collision_report(robot, result, stride=1).min_distance["arm_head"]
        out.append({"min_mu1": float(result.manipulability.min()), "min_head_distance": float(head.min())})
    return out


def test_allowed_failures_is_the_largest_count_that_keeps_the_share() -> None:
    for n in range(1, 41):
        for f in (0.0, 0.5, 0.6, 0.9, 0.95, 1.0, 1 / 3):
            k = allowed_failures(n, f)
            assert (n - k) / n >= f and (k == n or (n - k - 1) / n < f)  # brute force over the share itself


def test_feasible_fraction_and_quantile_against_each_anatomy_by_hand(tmp_path: Path) -> None:
    study = Study.load(write_cohort_study(tmp_path, early=False))
    assert [t.label for t in study.anatomies] == [f"case_{k}" for k in range(5)]
    fractions = []
    for i, values in enumerate(DESIGNS):
        ev = evaluate((study, i, values))
        runs = _by_hand(study, values)
        ok = [r for r in runs if r is not None and r["min_head_distance"] >= 0.005]
        fractions.append(len(ok) / 5)
        assert ev.metrics["feasible_fraction"] == pytest.approx(len(ok) / 5, abs=1e-15)
        assert [o.status == "ok" for o in ev.outcomes] == [r is not None and r["min_head_distance"] >= 0.005 for r in runs]
        for o, r in zip(ev.outcomes, runs, strict=True):
            assert r is not None and o.metrics["min_mu1"] == pytest.approx(r["min_mu1"], rel=1e-12)
        if ok:
            mu = sorted(r["min_mu1"] for r in ok)  # the 0.1-quantile, worst side: the floor(0.1 (n - 1))-th smallest
            assert ev.metrics["min_mu1"] == pytest.approx(mu[0], rel=1e-12)
            assert ev.metrics["min_mu1_quantile"] == pytest.approx(mu[math.floor(0.1 * (len(mu) - 1))], rel=1e-12)
            head = sorted(r["min_head_distance"] for r in ok)
            assert ev.metrics["min_head_distance"] == pytest.approx(head[0], rel=1e-12) and head[0] >= 0.005
        else:
            assert math.isnan(ev.metrics["min_mu1"]) and math.isnan(ev.metrics["min_mu1_quantile"])
        assert ev.feasible == (len(ok) / 5 >= 0.6)
    assert fractions == [1.0, 0.6, 0.4, 0.0]  # the designs span the cases (a change in the anatomies shows here)


def test_early_rejection_ranks_as_full_evaluation(tmp_path: Path) -> None:
    results = {}
    for early in (True, False):
        path = write_cohort_study(tmp_path, early=early, method="cmaes", budget=8, name=f"early_{early}")
        results[early] = run_study(StudyFolder(tmp_path / f"out_{early}", Study.load(path)), SerialExecutor())
    fast, full = results[True], results[False]
    assert [e.status for e in fast.evaluations] == [e.status for e in full.evaluations]
    assert [e.values for e in fast.evaluations] == [e.values for e in full.evaluations]  # CMA-ES saw the same losses
    np.testing.assert_array_equal(fast.losses(), full.losses())
    assert [e.decided_at for e in fast.evaluations] == [e.decided_at for e in full.evaluations]
    assert fast.best is not None and full.best is not None and fast.best.index == full.best.index
    assert fast.best.metrics == full.best.metrics
    skipped = sum(o.status == "skipped" for e in fast.evaluations for o in e.outcomes)
    assert skipped > 0 and not any(o.status == "skipped" for e in full.evaluations for o in e.outcomes)
    rejected = [e for e in fast.evaluations if e.decided_at]
    assert rejected and all("feasible_fraction can no longer reach 0.6" in e.reason for e in rejected)
    for e in rejected:  # the loss says how early: (N - k + 1) / N
        assert loss(fast.study, e) == pytest.approx(1e12 * (1 + (5 - e.decided_at + 1) / 5), rel=1e-15)


def test_tasks_table_says_which_anatomies_fail_and_why_and_reads_back(tmp_path: Path) -> None:
    study = Study.load(write_cohort_study(tmp_path))
    result = run_study(StudyFolder(tmp_path / "out", study), SerialExecutor())
    with open(tmp_path / "out" / "tasks.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 * len(result.evaluations)
    for ev in result.evaluations:
        mine = [r for r in rows if int(r["index"]) == ev.index]
        assert [r["task"] for r in mine] == [f"case_{k}" for k in range(5)] and all(r["anatomy"] == "true" for r in mine)
        assert [r["status"] for r in mine] == [o.status for o in ev.outcomes]
        for r in mine:
            if r["status"] == "infeasible":
                assert r["reason"].startswith("min_head_distance = ") and float(r["min_head_distance"]) < 0.005
            if r["status"] == "ok":
                assert float(r["min_head_distance"]) >= 0.005
    again = StudyFolder(tmp_path / "out", study, resume=True)  # everything read back: nothing to run
    assert {i: e.outcomes for i, e in again.done.items()} == {e.index: e.outcomes for e in result.evaluations}


def test_a_changed_or_shrunk_cohort_is_refused_on_resume(tmp_path: Path) -> None:
    path = write_cohort_study(tmp_path, budget=2)
    run_study(StudyFolder(tmp_path / "out", Study.load(path)), SerialExecutor())
    case = tmp_path / "cohort" / "case_3.toml"
    text = case.read_text()
    case.write_text(text.replace("section_radius = 0.020", "section_radius = 0.021"))
    with pytest.raises(InvalidInput, match="task case_3 changed") as err:
        StudyFolder(tmp_path / "out", Study.load(path), resume=True)
    assert err.value.field == "resume"
    case.write_text(text)
    StudyFolder(tmp_path / "out", Study.load(path), resume=True)  # the same again: resumes
    case.unlink()
    with pytest.raises(InvalidInput, match="task case_3 changed"):
        StudyFolder(tmp_path / "out", Study.load(path), resume=True)


def test_a_file_a_task_names_is_part_of_its_identity(tmp_path: Path) -> None:
    """A cohort case is its task file and what it reads (a segmentation, a mesh): new bytes, a new identity."""
    import shutil

    from robosculpt._resources import presets_dir

    (tmp_path / "cohort").mkdir()
    shutil.copy(presets_dir() / "mastoid.toml", tmp_path / "cohort" / "case_0.toml")
    shutil.copytree(presets_dir() / "mastoid", tmp_path / "cohort" / "mastoid")
    study_text = "[[parameter]]\nname = 'joint3.d'\nlower = 0.06\nupper = 0.1\n[[cohort]]\nfiles = 'cohort/*.toml'\n"
    study_text += "[objective]\nmaximize = 'min_mu1'\n[search]\nmethod = 'random'\nbudget = 1\n"
    (tmp_path / "s.toml").write_text(study_text)
    before = Study.load(tmp_path / "s.toml").inputs()
    stl = tmp_path / "cohort" / "mastoid" / "nerve.stl"
    data = stl.read_bytes()
    assert not data.startswith(b"solid")  # binary: its 80-byte header is free text
    stl.write_bytes(b"edited by hand".ljust(80) + data[80:])
    assert Study.load(tmp_path / "s.toml").inputs()["task case_0"] != before["task case_0"]


@pytest.mark.parametrize(
    ("edit", "field", "needle"),
    [
        (("cohort/case_*.toml", "nothing/*.toml"), "cohort[0].files", "matches no file"),
        (("early_rejection = true", "early_rejection = true\nsigma = 0.3"), None, None),
        (('metric = "feasible_fraction"', 'metric = "min_mu1_quantile"'), None, None),
        (('integrator = "accurate"', 'integrator = "accurate"\nwhatever = 1'), "cohort[0].whatever", "unknown key"),
        (
            ("at_least = 0.6", "at_least = 0.6\n[[constraint]]\nmetric = 'feasible_share'\nat_least = 1"),
            "constraint[2].metric",
            "",
        ),
    ],
)
def test_study_file_cohort_keys(tmp_path: Path, edit: tuple[str, str], field: str | None, needle: str | None) -> None:
    path = write_cohort_study(tmp_path)
    path.write_text(path.read_text().replace(*edit))
    if field is None:
        Study.load(path)
        return
    with pytest.raises(InvalidInput) as err:
        Study.load(path)
    assert err.value.field == field and needle in err.value.message


def test_a_quantile_needs_a_cohort(tmp_path: Path) -> None:
    from oracles.study import write_study

    path = write_study(tmp_path)
    path.write_text(path.read_text().replace('maximize = "min_mu1"', 'maximize = "min_mu1_quantile"'))
    with pytest.raises(InvalidInput, match="needs a cohort") as err:
        Study.load(path)
    assert err.value.field == "objective"


@pytest.mark.slow
@pytest.mark.subprocess
def test_same_cohort_table_on_one_and_two_workers_and_an_external_scheduler(tmp_path: Path) -> None:
    study = Study.load(write_cohort_study(tmp_path, budget=4))
    tables = []
    for name in ("serial", "local", "external"):
        folder = tmp_path / name
        if name == "external":
            with ExternalCluster(2) as cluster:
                executor = DaskExecutor(cluster.address)
                try:
                    run_study(StudyFolder(folder, study), executor)
                finally:
                    executor.close()
        else:
            executor = SerialExecutor() if name == "serial" else DaskExecutor(None, 2)
            try:
                run_study(StudyFolder(folder, study), executor)
            finally:
                executor.close()
        tables.append((table(folder / "evaluations.csv"), table(folder / "tasks.csv")))
    assert tables[0] == tables[1] == tables[2]
    assert len(tables[0][1]) == 4 * 5


@pytest.mark.slow
@pytest.mark.subprocess
def test_optimize_over_a_cohort_reports_one_verdict_per_anatomy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from robosculpt.cli import main

    path = write_cohort_study(tmp_path, budget=3)
    assert main(["optimize", str(path), "-o", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    best = summary["best"]
    assert best["metrics"]["feasible_fraction"] >= 0.6
    for k in range(5):  # each anatomy's report, its verdict first, and the report's own verdict on disk
        line = next(line for line in out.splitlines() if line.strip().startswith(f"report case_{k}"))
        verdict = json.loads((tmp_path / "out" / "best" / f"case_{k}" / "summary.json").read_text())["verdict"]["status"]
        assert f"({verdict}; min mu1" in line


def test_a_task_is_read_once_per_process_and_its_spec_is_not_changed_by_a_candidate(tmp_path: Path) -> None:
    import dataclasses

    from robosculpt.analysis.study.design import build_design

    study = Study.load(write_cohort_study(tmp_path))
    task = study.anatomies[0]
    first = task.spec()
    assert task.spec() is first  # read once
    other = dataclasses.replace(task, rate=25.0).spec()
    assert other is not first and other.rate == 25.0 and first.rate == 50.0
    origin, margin = first.cone.origin.copy(), first.cone.clearance_margin
    design = build_design(study, (0.07, 0.012))
    assert design.specs[0].cone.clearance_margin == 0.012
    np.testing.assert_array_equal(first.cone.origin, origin)
    assert task.spec().cone.clearance_margin == margin == 0.005


def test_a_corrupted_tasks_table_is_refused_on_resume(tmp_path: Path) -> None:
    path = write_cohort_study(tmp_path, budget=2)
    run_study(StudyFolder(tmp_path / "out", Study.load(path)), SerialExecutor())
    tasks = tmp_path / "out" / "tasks.csv"
    good = tasks.read_text()
    lines = good.splitlines(keepends=True)
    for broken, needle in (
        ("".join(lines[:-1]), "lacks rows of candidates"),  # a done candidate's anatomy row gone
        (good.replace(",ok,", ",fine,", 1), "malformed row"),  # a status no table writes
        ("index,task\n" + "".join(lines[1:]), "not this study's"),
    ):
        tasks.write_text(broken)
        with pytest.raises(InvalidInput, match=needle):
            StudyFolder(tmp_path / "out", Study.load(path), resume=True)
    tasks.write_text(good + lines[1].replace("0,", "7,", 1))  # a row of a candidate the table does not hold: dropped
    again = StudyFolder(tmp_path / "out", Study.load(path), resume=True)
    assert sorted(again.done) == [0, 1] and all(len(e.outcomes) == 5 for e in again.done.values())
