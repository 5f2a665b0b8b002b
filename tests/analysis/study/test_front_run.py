"""A study with several objectives run whole: its front (front.csv, summary.json, front/INDEX/, the figure, the
CLI's lines) against brute force over its own table; NSGA-II's table the same here and on 2 workers, and resumed."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from oracles.study import table, write_study

from robosculpt.analysis.executor import DaskExecutor, SerialExecutor
from robosculpt.analysis.study.folder import StudyFolder
from robosculpt.analysis.study.run import run_study
from robosculpt.analysis.study.study import Study
from robosculpt.cli import main
from robosculpt.model import DHTable, Robot

TWO = 'maximize = ["min_mu1", "min_head_distance"]'


def _write(tmp_path: Path, method: str, budget: int, extra: str = "") -> Path:
    path = write_study(tmp_path, method=method, budget=budget)
    path.write_text(path.read_text().replace('maximize = "min_mu1"', TWO).replace("seed = 3", "seed = 3" + extra))
    return path


def _brute_front(rows: list[dict[str, str]]) -> set[int]:
    """Every pair of feasible rows: b is dropped when some a is >= in both maximised metrics and > in one."""
    ok = [(int(r["index"]), float(r["min_mu1"]), float(r["min_head_distance"])) for r in rows if r["feasible"] == "true"]
    return {i for i, x, y in ok if not any(a >= x and b >= y and (a > x or b > y) for _, a, b in ok)}


@pytest.mark.slow
def test_a_grid_study_writes_its_front_and_the_cli_prints_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "grid", 9)
    out = tmp_path / "out"
    assert main(["optimize", str(path), "-o", str(out), "--workers", "2", "--no-report", "--quiet"]) == 0
    printed = capsys.readouterr().out
    rows = table(out / "evaluations.csv")
    expected = _brute_front(rows)
    assert 2 <= len(expected) < sum(r["feasible"] == "true" for r in rows)  # c_cl trades mu1 against the head distance
    with open(out / "front.csv", newline="") as fh:
        front = list(csv.DictReader(fh))
    assert {int(r["index"]) for r in front} == expected
    assert list(front[0]) == ["index", "joint3.d", "cavity.clearance_margin", "min_mu1", "min_head_distance"]
    by_index = {int(r["index"]): r for r in rows}
    for r in front:  # the same numbers as the table's, exactly (both written with repr)
        assert all(r[k] == by_index[int(r["index"])][k] for k in r)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["front"] == sorted(expected)
    assert summary["objectives"] == [{"maximize": "min_mu1"}, {"maximize": "min_head_distance"}]
    for i in expected:  # each front design as a DH table and a URDF, its joint3.d the row's
        d3 = float(by_index[i]["joint3.d"])
        joints = {j.name: j for j in DHTable.load(out / "front" / str(i) / "dh.toml").joints}
        assert joints["joint3"].d == pytest.approx(d3, abs=1e-12)
        Robot.from_urdf(out / "front" / str(i) / "robot.urdf")
    assert sorted(p.name for p in (out / "front").iterdir()) == sorted(str(i) for i in expected)
    assert (out / "figures" / "front.png").stat().st_size > 10_000
    assert f"front {len(expected)} of " in " ".join(printed.split())
    for i in expected:
        assert f"#{i}" in printed


@pytest.mark.slow
@pytest.mark.subprocess
def test_nsga2_same_table_here_and_on_two_workers_and_resumed(tmp_path: Path) -> None:
    study = Study.load(_write(tmp_path, "nsga2", 8, "\npopulation = 4"))
    tables = []
    for name, make in (("serial", SerialExecutor), ("local", lambda: DaskExecutor(None, 2))):
        executor = make()
        try:
            run_study(StudyFolder(tmp_path / name, study), executor)
        finally:
            executor.close()
        tables.append(table(tmp_path / name / "evaluations.csv"))
    assert [int(r["index"]) for r in tables[0]] == list(range(8)) and tables[0] == tables[1]
    # resume in the second generation: the search re-draws it from the first one's recorded losses
    csv_path = tmp_path / "serial" / "evaluations.csv"
    lines = csv_path.read_text().splitlines(keepends=True)
    csv_path.write_text("".join(lines[:6]))  # the header and candidates 0-4
    resumed = run_study(StudyFolder(tmp_path / "serial", study, resume=True), SerialExecutor())
    assert resumed.resumed == 5 and table(csv_path) == tables[0]
    assert json.loads((tmp_path / "serial" / "summary.json").read_text())["front"] == [e.index for e in resumed.front]
