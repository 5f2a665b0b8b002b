"""The ``[ik]`` table (robosculpt.ik.table): its errors, every setting reachable from a task file, its bounds.

The oracles are independent of the declaration: the settings classes' own fields (``dataclasses.fields``),
the bounds the settings had before the table declared them (the constrained step's docstring: positive,
non-negative, or a share in (0, 1]), and the CLI's one-line contract.
"""

import dataclasses
import math

import numpy as np
import pytest

from robosculpt import ik
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.ik.table import DEFAULT_IK, IK_KEYS, IKTable, read_ik
from robosculpt.task import load_spec

#: The settings a run takes from ``[ik]`` besides ConstrainedSettings' and Gains': run_spec's keywords.
RUN_KEYS = {"formulation", "integrator", "initial_guess"}
#: Bounds of the constrained settings as the step's docstring states them (not read from the table).
POSITIVE = {"influence", "recovery_speed", "max_speed", "max_prismatic_speed", "posture_weight", "speed_weight"}
NONNEGATIVE = {"limit_margin", "posture_gain", "prismatic_weight", "stuck_after"}
SHARE = {"damper_gain", "limit_gain"}  # in (0, 1]

TASK = """
[cone]
origin = [0.45, 0.0, 0.35]
rotation = [["y", 1.2217304763960306], ["z", 1.5707963267948966]]

[path]
duration = 2.0
rate = 50.0
turns = 2

[ik]
{ik}
"""


def _toml(value):
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def _task(tmp_path, ik_table):
    path = tmp_path / "task.toml"
    path.write_text(TASK.format(ik="\n".join(f"{k} = {_toml(v)}" for k, v in ik_table.items())))
    return path


# ---------------------------------------------------------------- every setting has its key
def test_the_keys_are_the_settings_fields():
    """Every field of ConstrainedSettings (``locked`` as ``lock``) and of Gains (as ``gain_<field>``), and the
    run's own keywords, is an [ik] key, and the table has no other key."""
    constrained = {f.name for f in dataclasses.fields(ik.ConstrainedSettings)} - {"locked"} | {"lock"}
    gains = {f"gain_{f.name}" for f in dataclasses.fields(ik.Gains)}
    assert constrained | gains | RUN_KEYS == set(IK_KEYS)
    assert len(constrained) == 16  # the 9 keys of the old IK_KEYS, and the 7 it missed


def _other(name, default):
    """A valid value of ``name`` other than its default."""
    if isinstance(default, bool):
        return not default
    if name == "rows":
        return "axis"
    if name == "clearance":
        return "inequality"
    return 0.5 * default


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(ik.ConstrainedSettings) if f.name != "locked"])
def test_every_constrained_setting_is_reachable_from_a_task_file(tmp_path, name):
    default = getattr(ik.ConstrainedSettings(), name)
    value = _other(name, default)
    spec = load_spec(_task(tmp_path, {"formulation": "constrained", name: value, "lock": ["joint1", "joint2=0.25"]}))
    settings = ik.ConstrainedSettings.from_table(spec.ik)
    assert getattr(settings, name) == value != default
    assert settings.locked == {"joint1": None, "joint2": 0.25}
    others = {k: getattr(settings, k) for k in ik.ConstrainedSettings.keys() if k != name}
    assert others == {k: getattr(ik.ConstrainedSettings(), k) for k in others}


def test_gains_guess_and_integrator_are_reachable_from_a_task_file(tmp_path):
    guess = [0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.03]
    raw = {"gain_position": [1.0, 2.0, 3.0], "gain_orientation": 4, "gain_prismatic": 5.0, "integrator": "accurate"}
    spec = load_spec(_task(tmp_path, {**raw, "initial_guess": guess}))
    gains = ik.gains_from_task(spec)
    np.testing.assert_array_equal(gains.vector(), [1, 2, 3, 4, 4, 4, 5])
    table = read_ik(spec.ik)
    assert table.integrator == "accurate" and table.initial_guess == guess and table.formulation == "augmented"


def test_the_settings_defaults_are_the_tables():
    settings, gains = ik.ConstrainedSettings(), ik.Gains()
    assert ik.ConstrainedSettings.from_table({}) == settings
    for name in ik.ConstrainedSettings.keys():
        assert getattr(DEFAULT_IK, name) == getattr(settings, name)
    assert ik.gains_from_task(load_spec("task1")).vector().tolist() == gains.vector().tolist()


# ---------------------------------------------------------------- the errors: field, value, expected
def test_an_unknown_key_is_refused_by_name():
    drawn = f"k{np.random.default_rng(22).integers(10**6)}"  # not only a listed name is refused
    for key in ("gain", "damping", drawn):
        with pytest.raises(InvalidInput) as err:
            read_ik({"gain_position": 2.0, key: 1.0})
        assert err.value.field == f"ik.{key}" and err.value.message == "unknown key"


@pytest.mark.parametrize(
    "key, value, message, expected",
    [
        ("integrator", 5, "must be a string", '"accurate" or "thesis"'),
        ("integrator", "rk45", "not one of the accepted values", '"accurate" or "thesis"'),
        ("formulation", "qp", "not one of the accepted values", '"augmented" or "constrained"'),
        ("rows", "pose", "not one of the accepted values", '"axis", "full" or "position"'),
        ("clearance", True, "must be a string", '"equality", "inequality" or "off"'),
        ("collisions", "yes", "must be true or false", None),
        ("influence", "0.03", "must be a number", None),
        ("lock", "joint1", "must be a list", None),
        ("gain_position", "high", "must be a number or a list", None),  # a union: msgspec's words
        ("initial_guess", "q_mid", "must be a list", None),
    ],
)
def test_a_value_of_the_wrong_type_is_refused(key, value, message, expected):
    with pytest.raises(InvalidInput) as err:
        read_ik({key: value})
    e = err.value
    assert (e.field, e.value, e.message, e.expected) == (f"ik.{key}", value, message, expected)
    assert str(e).startswith(f"ik.{key}: {message} (got {value!r}")


def _bad(name):
    """Values just outside the step's documented bounds, and the bound named in the message."""
    if name in POSITIVE:
        return [(0.0, "> 0.0"), (-1e-3, "> 0.0")]
    if name in NONNEGATIVE:
        return [(-1e-9, ">= 0.0")]
    return [(0.0, "> 0.0"), (1.0 + 1e-9, "<= 1.0")]


@pytest.mark.parametrize("name", sorted(POSITIVE | NONNEGATIVE | SHARE))
def test_a_value_out_of_range_is_refused_and_the_bound_accepted(name):
    assert POSITIVE | NONNEGATIVE | SHARE == set(ik.ConstrainedSettings.keys()) - {"rows", "clearance", "collisions"}
    for value, bound in _bad(name):
        with pytest.raises(InvalidInput) as err:
            read_ik({name: value})
        e = err.value
        assert (e.field, e.value, e.message, e.expected) == (f"ik.{name}", value, "out of range", bound)
        with pytest.raises(InvalidInput) as err:  # the Python API names the keyword
            ik.ConstrainedSettings(**{name: value})
        assert err.value.field == name and err.value.value == value
    inside = 1.0 if name in SHARE else (0.0 if name in NONNEGATIVE else 1e-12)
    assert getattr(read_ik({name: inside}), name) == inside
    assert getattr(ik.ConstrainedSettings(**{name: inside}), name) == inside


@pytest.mark.parametrize(
    "key, value, field",
    [
        ("gain_position", -1.0, "ik.gain_position"),
        ("gain_position", [1.0, -2.0, 3.0], "ik.gain_position[1]"),
        ("gain_orientation", [1.0, 2.0], "ik.gain_orientation"),
        ("gain_prismatic", -0.5, "ik.gain_prismatic"),
    ],
)
def test_a_gain_out_of_range_names_the_key(key, value, field):
    with pytest.raises(InvalidInput) as err:
        read_ik({key: value})
    assert err.value.field == field and err.value.message == "out of range" and err.value.expected


@pytest.mark.parametrize("key", ["influence", "gain_prismatic", "initial_guess"])
def test_a_number_that_is_not_finite_is_refused(key):
    value = [0.0] * 6 + [math.nan] if key == "initial_guess" else math.inf
    with pytest.raises(InvalidInput, match="must be finite") as err:
        read_ik({key: value})
    assert err.value.field.startswith(f"ik.{key}")


def test_the_table_is_frozen_and_an_ik_table_passes_through():
    table = read_ik({"rows": "axis"})
    assert isinstance(table, IKTable) and read_ik(table) is table
    with pytest.raises(AttributeError):
        table.rows = "full"  # type: ignore[misc]


def test_a_lock_of_no_joint_names_the_argument_not_a_flag(robot):
    """The library names its field (``lock``); only the CLI speaks of flags."""
    with pytest.raises(InvalidInput) as err:
        ik.ConstrainedSettings(locked={"elbow": None}).locked_mask(robot)
    assert err.value.field == "lock" and err.value.value == "elbow" and "joint1" in err.value.expected


# ---------------------------------------------------------------- through the CLI: one line, exit 2
@pytest.mark.parametrize(
    "argv, table, needle",
    [
        (["task"], {"damping": 1.0}, "ik.damping: unknown key"),
        (["ik", "--quiet"], {"damping": 1.0}, "ik.damping: unknown key"),
        (["ik", "--quiet"], {"damper_gain": 2.0}, "ik.damper_gain: out of range (got 2.0, expected <= 1.0)"),
        (["ik", "--quiet"], {"integrator": "rk45"}, "ik.integrator: not one of the accepted values (got 'rk45', expected"),
    ],
)
def test_the_cli_refuses_a_bad_ik_table_in_one_line(tmp_path, capsys, argv, table, needle):
    path = _task(tmp_path, table)
    out = tmp_path / "out.npz"
    assert main([argv[0], str(path), "-o", str(out), *argv[1:]]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error: ") and needle in err[0], err
    assert not out.exists()
