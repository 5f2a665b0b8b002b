"""The study file: each mistake is one error naming its field; a URDF robot varies only its limits and base."""

from __future__ import annotations

from pathlib import Path

import pytest
from oracles.study import write_study

from robosculpt.analysis.study.evaluate import evaluate
from robosculpt.analysis.study.study import Study
from robosculpt.errors import InvalidInput
from robosculpt.model import Robot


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


def test_an_unknown_key_lists_the_keys_of_its_table(tmp_path: Path) -> None:
    """The typed tables refuse a key by name and say which keys the table has (a task row: its own and [ik]'s)."""
    from robosculpt.ik.table import IK_KEYS

    path = write_study(tmp_path)
    text = path.read_text()
    cases = [
        (text.replace("seed = 3", "seed = 3\nspeed = 2"), "search.speed", "one of method, budget, seed, population, sigma"),
        (
            text.replace('file = "short.toml"', 'fil = "short.toml"'),
            "task[0].fil",
            "one of file, name, rate, stride or an [ik] key",
        ),
    ]
    for changed, field, expected in cases:
        path.write_text(changed)
        with pytest.raises(InvalidInput) as err:
            Study.load(path)
        assert err.value.field == field and err.value.expected is not None and err.value.expected.startswith(expected), err.value
    assert all(key in (err.value.expected or "") for key in IK_KEYS)
