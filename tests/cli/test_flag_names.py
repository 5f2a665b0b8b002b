"""Libraries name fields, the CLI names flags: an option's bad value is reported under its flag."""

from __future__ import annotations

import pytest

from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.ik import ConstrainedSettings
from robosculpt.model import Robot
from robosculpt.task import load_spec


@pytest.mark.parametrize(
    ("option", "line"),
    [
        (["--lock", "nosuch"], "robosculpt: error: --lock: no such joint to lock (got 'nosuch', expected joint1, "),
        (["--rows", "pose"], 'robosculpt: error: --rows: not one of the accepted values (got \'pose\', expected "axis", "full" '),
    ],
)
def test_a_bad_option_is_named_by_its_flag(option, line, tmp_path, capsys):
    out = tmp_path / "r.npz"
    status = main(["ik", "task2", "--formulation", "constrained", *option, "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith(line) and err.count("\n") == 1, err
    assert not out.exists()


def test_the_library_names_the_argument():
    spec = load_spec("task2")
    with pytest.raises(InvalidInput) as info:
        ConstrainedSettings.from_table(spec.ik, rows="pose")
    assert info.value.field == "rows"
    settings = ConstrainedSettings.from_table(spec.ik, lock=["nosuch"])
    from robosculpt.ik import run_spec

    with pytest.raises(InvalidInput) as info:
        run_spec(Robot.default(), spec, formulation="constrained", constrained=settings)
    assert info.value.field == "lock"


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (
            ["view", "task1", "--fps", "-1", "--html", "x.html"],
            "robosculpt: error: --fps: must be positive (got -1.0, expected > 0)",
        ),
        (
            ["view", "task1", "--path-points", "0", "--html", "x.html"],
            "robosculpt: error: --path-points: must be a positive integer",
        ),
        (["studio", "task1", "--port", "99999", "--seconds", "1"], "robosculpt: error: --port: not a TCP port (got 99999, "),
        (
            ["simulate", "run.npz", "--voxel", "-1", "-o", "x.html"],
            "robosculpt: error: --voxel: must be positive (got -1.0, expected > 0)",
        ),
        (
            ["simulate", "run.npz", "--overcut-tolerance", "inf", "-o", "x.html"],
            "robosculpt: error: --overcut-tolerance: must be finite (got inf)",
        ),
    ],
)
def test_view_and_studio_options_are_named_by_their_flags(argv, line, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count("\n") == 1, err
    assert not (tmp_path / "x.html").exists()
