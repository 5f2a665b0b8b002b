"""A whole study: the same evaluations table in this process, on a LocalCluster and on an external `dask scheduler`
+ 2 `dask worker`s; a folder that holds a study needs resume."""

from __future__ import annotations

from pathlib import Path

import pytest
from oracles.study import ExternalCluster, rerun_design, table, write_study

from robosculpt.analysis.executor import DaskExecutor, SerialExecutor
from robosculpt.analysis.study.folder import StudyFolder
from robosculpt.analysis.study.run import run_study
from robosculpt.analysis.study.study import Study
from robosculpt.errors import InvalidInput


@pytest.fixture
def study(tmp_path: Path) -> Study:
    return Study.load(write_study(tmp_path))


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
    direct = rerun_design(tmp_path, *best.values)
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
