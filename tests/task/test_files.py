"""The task file (robosculpt/task/files.py): one loader dispatching on ``[cavity] kind``, and the typed tables'
errors (field, value, expected) of every table a task file has."""

import copy
import sys

import numpy as np
import pytest

import robosculpt.task.files as files
from robosculpt.errors import InvalidInput
from robosculpt.task import CAVITY_KINDS, MeshTaskSpec, TaskSpec, preset_path, spec_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib


def _doc(name):
    with preset_path(name).open("rb") as fh:
        return tomllib.load(fh)


def _error(doc, name="t", base=None):
    with pytest.raises(InvalidInput) as err:
        spec_from_dict(doc, name, base=base)
    return err.value


def _mastoid():
    return _doc("mastoid"), preset_path("mastoid").resolve().parent


# ---------------------------------------------------------------- dispatch on [cavity] kind
def test_an_unknown_cavity_kind_is_one_line_naming_the_field_the_value_and_the_kinds(tmp_path, capsys):
    from robosculpt.cli import main

    text = preset_path("task1").read_text().replace("[cone]", '[cavity]\nkind = "ultrasound"')
    (tmp_path / "t.toml").write_text(text)
    assert main(["task", str(tmp_path / "t.toml"), "-o", str(tmp_path / "t.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error: cavity.kind: unknown cavity kind")
    assert "'ultrasound'" in err[0] and "cone | mesh | label | segmentation" in err[0], err[0]
    assert not (tmp_path / "t.npz").exists()


def test_a_cavity_without_a_kind_names_the_accepted_kinds():
    doc = _doc("task1")
    doc["cavity"] = doc.pop("cone")
    e = _error(doc)
    assert (e.field, e.value, e.expected) == ("cavity.kind", None, "cone | mesh | label | segmentation")


def test_cavity_kind_cone_builds_the_same_task_as_a_cone_table():
    doc = _doc("task1")
    again = copy.deepcopy(doc)
    again["cavity"] = {"kind": "cone", **again.pop("cone")}
    a, b = spec_from_dict(doc, "a"), spec_from_dict(again, "a")
    assert isinstance(b, TaskSpec) and a.samples == b.samples
    np.testing.assert_array_equal(a.evaluate(np.linspace(0, a.duration, 7)).p, b.evaluate(np.linspace(0, b.duration, 7)).p)


def test_the_kinds_of_the_dispatch_table_are_the_kinds_a_file_may_name(monkeypatch):
    """A third kind is one entry of CAVITY_KINDS: the loader calls its builder with the file's tables."""
    seen = {}
    sentinel = object()

    def build(tables, *, name, base):
        seen.update(tables=tables, name=name, base=base)
        return sentinel

    monkeypatch.setitem(files.CAVITY_KINDS, "segmentation", files.CavityKind(build, ("critical",)))
    doc = {"cavity": {"kind": "segmentation", "file": "head.nii.gz"}, "path": {"rate": 10.0}, "critical": [{"file": "n"}]}
    assert spec_from_dict(doc, "seg", base=None) is sentinel
    assert seen["name"] == "seg" and seen["tables"]["cavity"]["file"] == "head.nii.gz"
    assert seen["tables"]["critical"] == [{"file": "n"}] and seen["tables"]["ik"] == {}
    # a table a kind does not own is refused, naming the kinds that own it
    doc["tool"] = {}
    e = _error(doc)
    assert e.field == "[tool]" and e.expected == '[cavity] kind = "mesh" or "label"'


def test_mesh_tables_belong_to_a_mesh_cavity():
    for key, value in (("critical", [{"file": "n.stl"}]), ("tool", {"burr_radius": 0.002})):
        doc = _doc("task1")
        doc[key] = value
        e = _error(doc)
        assert e.field == f"[{key}]" and e.expected == '[cavity] kind = "mesh" or "label" or "segmentation"', str(e)


def test_the_cavity_is_given_once():
    doc = _doc("task1")
    doc["cavity"] = {"kind": "cone", **doc["cone"]}
    assert _error(doc).field == "[cavity]"


def test_the_mesh_preset_loads_through_the_dispatch():
    assert set(CAVITY_KINDS) == {"cone", "mesh", "label", "segmentation"}
    doc, base = _mastoid()
    assert isinstance(spec_from_dict(doc, "m", base=base), MeshTaskSpec)


# ---------------------------------------------------------------- the typed tables' errors
def _set(doc, table, key, value):
    doc[table][key] = value
    return doc


@pytest.mark.parametrize(
    "table,key,value,field,expected",
    [
        ("cone", "section_radius", -0.01, "cone.section_radius", "> 0.0"),
        ("cone", "clearance_margin", -1.0, "cone.clearance_margin", ">= 0.0"),
        ("cone", "height", "tall", "cone.height", None),
        ("path", "duration", 0.0, "path.duration", "> 0.0"),
        ("path", "turns", True, "path.turns", None),
        ("orientation", "nominal_inclination", "pi", "orientation.nominal_inclination", None),
        ("orientation", "approach", [1.0], "orientation.approach", None),
        ("patient", "margin", -0.001, "patient.margin", ">= 0.0"),
        ("patient", "table_gap", 11.0, "patient.table_gap", "<= 10.0"),
        ("patient", "table", "no", "patient.table", None),
        ("patient", "semi_axes", [0.08, 0.1], "patient.semi_axes", "a list of 3"),
        ("patient", "table_size", [0.6, 0.0, 0.05], "patient.table_size[1]", "> 0.0"),
        ("", "name", "", "name", "of length >= 1"),
    ],
)
def test_cone_task_tables_name_field_value_expected(table, key, value, field, expected):
    doc = _doc("task1")
    doc.setdefault("patient", {})
    if table:
        _set(doc, table, key, value)
    else:
        doc[key] = value
    e = _error(doc)
    assert e.field == field, str(e)
    assert e.expected == expected or expected is None, str(e)
    shown = str(e)
    assert shown.startswith(f"{field}: ") and (expected is None or f"expected {expected}" in shown), shown


@pytest.mark.parametrize(
    "key,value,message",
    [
        ("turns", 10, None),
        ("radial_step", 1e-5, "unknown key"),  # a spiral's key on a side-to-side path
        ("layers", 3, "unknown key"),
    ],
)
def test_each_path_kind_takes_its_own_keys(key, value, message):
    doc = _doc("task1")
    doc["path"][key] = value
    if message is None:
        assert spec_from_dict(doc, "t").path.turns == 10
    else:
        e = _error(doc)
        assert (e.field, e.message) == (f"path.{key}", message)


def test_the_task_files_top_level_is_a_typed_table():
    doc = _doc("task1")
    doc["path"] = 3.0
    e = _error(doc)
    assert e.field == "path" and e.value == 3.0, str(e)
    doc = _doc("task1")
    doc["cavities"] = {}
    e = _error(doc)
    assert (e.field, e.message) == ("cavities", "unknown key")


@pytest.mark.parametrize(
    "table,key,value,field,expected",
    [
        ("cavity", "clearance_margin", -0.001, "cavity.clearance_margin", ">= 0.0"),
        ("cavity", "file", "", "cavity.file", "of length >= 1"),
        ("cavity", "label", "one", "cavity.label", None),
        ("cavity", "section_depth", 0.0, "cavity.section_depth", "> 0.0"),
        ("cavity", "colour", "red", "cavity.colour", None),
        ("tool", "burr_radius", 0.6, "tool.burr_radius", "<= 0.5"),
        ("tool", "step_over", 1.5, "tool.step_over", "<= 1.0"),
        ("tool", "feed_rate", 0.0, "tool.feed_rate", "> 0.0"),
        ("path", "rate", -200.0, "path.rate", "> 0.0"),
        ("path", "step", 1.0, "path.step", None),
        ("orientation", "max_inclination", 1.6, "orientation.max_inclination", "< 1.5707963267948966"),
        ("orientation", "smoothing", -0.5, "orientation.smoothing", ">= 0.0"),
        ("orientation", "clearance_target", 0.0, "orientation.clearance_target", "> 0.0"),
    ],
)
def test_mesh_task_tables_name_field_value_expected(table, key, value, field, expected):
    doc, base = _mastoid()
    _set(doc, table, key, value)
    e = _error(doc, base=base)
    assert e.field == field, str(e)
    if expected is not None:
        assert e.expected == expected and e.value == value, str(e)


def test_a_critical_structure_is_a_typed_table():
    doc, base = _mastoid()
    doc["critical"][0]["margin"] = -1e-4
    e = _error(doc, base=base)
    assert (e.field, e.value, e.expected) == ("critical[0].margin", -1e-4, ">= 0.0")
    doc, base = _mastoid()
    doc["critical"][0]["colour"] = "yellow"
    assert _error(doc, base=base).field == "critical[0].colour"


def test_a_mesh_tasks_self_rotation_follows_4_8():
    doc, base = _mastoid()
    doc["orientation"]["self_rotation"] = 0.3
    e = _error(doc, base=base)
    assert e.field == "orientation.self_rotation", str(e)


@pytest.mark.parametrize("kind", [["side_to_side"], 3, {"a": 1}])
def test_a_path_kind_that_is_not_a_string_is_named(kind):
    doc = _doc("task1")
    doc["path"]["kind"] = kind
    e = _error(doc)
    assert (e.field, e.value) == ("path.kind", kind) and "side_to_side | up_and_down | spiral | raster" == e.expected
    doc, base = _mastoid()
    doc["path"]["kind"] = kind
    doc["cavity"]["section_depth"] = 0.004  # not layers: a section path of the thesis on the mesh
    assert _error(doc, base=base).field == "path.kind"


@pytest.mark.parametrize("kind", [["mesh"], 3])
def test_a_cavity_kind_that_is_not_a_string_is_named(kind):
    doc = _doc("task1")
    doc["cavity"] = {"kind": kind, **doc.pop("cone")}
    e = _error(doc)
    assert (e.field, e.value, e.expected) == ("cavity.kind", kind, "cone | mesh | label | segmentation")
