"""``robosculpt optimize``: one error line before any work, the dry run, and --resume after a kill (SIGKILL)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from oracles.study import free_port, table, write_study

from robosculpt.cli import main


def _one_error_line(capfd: pytest.CaptureFixture[str]) -> str:
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error: "), err
    return err[0]


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ('name = "joint3.d"', 'name = "joint3.dd"', "parameter[0].name: unknown parameter"),
        ("lower = 0.06\nupper = 0.10", "lower = 0.10\nupper = 0.06", "bounds reversed"),
        ('maximize = "min_mu1"', 'maximize = "min_mu9"', "objective.maximize: unknown metric"),
    ],
)
def test_a_bad_study_is_one_line_and_no_folder(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], old: str, new: str, needle: str
) -> None:
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace(old, new))
    assert main(["optimize", str(path), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    assert needle in _one_error_line(capfd)
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_line_before_any_work(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = write_study(tmp_path)
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    assert main(["optimize", str(path), "-o", str(tmp_path / "out"), "--scheduler", address, "--quiet"]) == 2
    line = _one_error_line(capfd)
    assert "--scheduler: no Dask scheduler answers" in line and address in line
    assert not (tmp_path / "out").exists()
    assert main(["optimize", str(path), "-o", str(tmp_path / "out"), "--scheduler", "127.0.0.1"]) == 2
    assert "not a scheduler address" in _one_error_line(capfd)


def test_dry_run_counts_and_estimates(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_study(tmp_path, method="grid", budget=10)
    assert main(["optimize", str(path), "--dry-run", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "9 (grid, 2 parameters, 1 tasks)" in out and "on 2 workers" in out
    assert not any(p.is_dir() for p in tmp_path.iterdir())


def _rows(path: Path) -> int:
    if not path.is_file():
        return 0
    with open(path, newline="") as fh:
        return max(0, sum(1 for _ in csv.reader(fh)) - 1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.slow
@pytest.mark.subprocess
def test_resume_after_a_kill_finishes_the_budget_without_repeats(tmp_path: Path) -> None:
    import psutil

    path = write_study(tmp_path, budget=12, rate=200.0)  # ~0.2 s an evaluation: killed midway
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "robosculpt", "optimize", str(path), "-o", str(out), "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd + ["--no-report"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 180
        while _rows(out / "evaluations.csv") < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    done_before = _rows(out / "evaluations.csv")
    assert 3 <= done_before < 12, f"the study was not killed midway ({done_before} rows)"
    deadline = time.monotonic() + 60  # the cluster's workers die with their parent: no process left behind
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [pid for pid in children if _alive(pid)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, "worker processes outlived the killed study"
    resumed = subprocess.run(cmd + ["--resume", "--no-report"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"({done_before} read back" in resumed.stdout
    rows = table(out / "evaluations.csv")
    assert [int(r["index"]) for r in rows] == list(range(12))  # exactly the budget, none repeated
    fresh = tmp_path / "fresh"
    assert main(["optimize", str(path), "-o", str(fresh), "--workers", "1", "--quiet", "--no-report"]) == 0
    assert rows == table(fresh / "evaluations.csv")  # the same study as one that was never killed
    assert (out / "best" / "dh.toml").is_file() and (out / "figures" / "convergence.png").is_file()


def test_a_study_with_no_feasible_candidate_exits_3_after_its_table(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = write_study(tmp_path, method="random", budget=2)
    path.write_text(path.read_text().replace("at_least = 0.005", "at_least = 1.0"))  # 1 m from the head: impossible
    out = tmp_path / "out"
    assert main(["optimize", str(path), "-o", str(out), "--workers", "1", "--quiet", "--no-report"]) == 3
    captured = capfd.readouterr()
    assert captured.err.strip().splitlines()[-1] == "robosculpt: no candidate meets the constraints; no best/ written"
    assert len(table(out / "evaluations.csv")) == 2 and not (out / "best").exists()


def test_resume_refuses_a_changed_task_file(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = write_study(tmp_path, method="random", budget=2)
    out = tmp_path / "out"
    assert main(["optimize", str(path), "-o", str(out), "--workers", "1", "--quiet", "--no-report"]) == 0
    capfd.readouterr()
    task = tmp_path / "short.toml"
    task.write_text(task.read_text().replace("turns = 2", "turns = 4"))
    assert main(["optimize", str(path), "-o", str(out), "--workers", "1", "--quiet", "--no-report", "--resume"]) == 2
    assert "task short changed since its evaluations were made" in _one_error_line(capfd)


def test_the_library_names_arguments_and_the_cli_names_its_flags(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """StudyFolder and open_executor name ``resume``, ``folder``, ``workers``; optimize's one line names the options."""
    path = write_study(tmp_path)
    assert main(["optimize", str(path), "-o", str(tmp_path / "none"), "--resume", "--quiet"]) == 2
    assert "robosculpt: error: --resume: nothing to resume" in _one_error_line(capfd)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "evaluations.csv").write_text("index\n")
    assert main(["optimize", str(path), "-o", str(tmp_path / "taken"), "--quiet"]) == 2
    line = _one_error_line(capfd)
    assert "--output: the folder already holds a study" in line and "expected --resume or a new folder" in line
    argv = ["optimize", str(path), "-o", str(tmp_path / "new"), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"]
    assert main(argv) == 2
    assert "--workers: --workers sizes a local cluster (expected no --workers with --scheduler)" in _one_error_line(capfd)
    assert not (tmp_path / "new").exists() and not (tmp_path / "none").exists()
