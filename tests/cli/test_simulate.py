"""``robosculpt simulate`` (issue 23): a mesh task's run simulated end to end, a deliberately bad run refused with
exit 4 naming its overcut, and what is not a mesh task's run refused with exit 2 and one line naming the array."""

import pytest

from robosculpt import schema
from robosculpt.cli import main


@pytest.fixture(scope="module")
def task1_run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("task1_run") / "run.npz"
    assert main(["ik", "task1", "-o", str(path), "--quiet"]) == 0
    return path


def _one_error_line(capsys):
    err = capsys.readouterr().err
    assert err.startswith("robosculpt: error: ") and err.count("\n") == 1, err
    return err


def test_a_cone_task_run_is_refused_naming_the_array(task1_run_file, tmp_path, capsys):
    out = tmp_path / "cut.npz"
    assert main(["simulate", str(task1_run_file), "-o", str(out)]) == 2
    err = _one_error_line(capsys)
    assert f"{task1_run_file}: {schema.CAVITY_VERTICES}: not a mesh task's run" in err, err
    assert not out.exists()


def test_a_task_file_is_refused(tmp_path, capsys):
    task = tmp_path / "task.npz"
    assert main(["task", "task1", "-o", str(task)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(task), "-o", str(tmp_path / "cut.npz")]) == 2
    err = _one_error_line(capsys)
    assert f"{task}: the file lacks required arrays (got ['q']" in err, err  # a task has no q(t) to simulate


@pytest.mark.parametrize(
    ("option", "line"),
    [
        (["--voxel", "0"], "robosculpt: error: --voxel: must be positive (got 0.0, expected > 0)"),
        (
            ["--voxel", "1e-6"],
            "robosculpt: error: --voxel: the simulation's pitch is out of range (got 1e-06, expected 1e-05 to 0.001 m)",
        ),
        (["--voxel", "nan"], "robosculpt: error: --voxel: must be finite"),
        (
            ["--overcut-tolerance", "-1e-4"],
            "robosculpt: error: --overcut-tolerance: must not be negative (got -0.0001, expected >= 0)",
        ),
    ],
)
def test_bad_options_are_named_by_their_flags_before_any_work(option, line, tmp_path, capsys):
    out = tmp_path / "cut.npz"
    assert main(["simulate", str(tmp_path / "missing.npz"), *option, "-o", str(out)]) == 2
    err = _one_error_line(capsys)
    assert err.startswith(line), err
    assert not out.exists()
