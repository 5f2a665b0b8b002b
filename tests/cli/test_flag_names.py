"""Libraries name fields, the CLI names flags: an option's bad value is reported under its flag."""

from __future__ import annotations

import pytest

from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.ik import ConstrainedSettings
from robosculpt.model import Robot
from robosculpt.task import TaskSpec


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
    spec = TaskSpec.load("task2")
    with pytest.raises(InvalidInput) as info:
        ConstrainedSettings.from_table(spec.ik, rows="pose")
    assert info.value.field == "rows"
    settings = ConstrainedSettings.from_table(spec.ik, lock=["nosuch"])
    from robosculpt.ik import run_spec

    with pytest.raises(InvalidInput) as info:
        run_spec(Robot.default(), spec, formulation="constrained", constrained=settings)
    assert info.value.field == "lock"
