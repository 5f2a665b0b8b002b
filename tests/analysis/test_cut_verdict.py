"""The verdict's cut checks (issue 23): ok when a simulated cut keeps its limits, unsafe naming what it broke, and not
run (never ok by omission) when a mesh task's run has no simulated cut; a cone task's verdict is the thesis's."""

import json

import numpy as np
import pytest
from oracles.cut import synthetic_cut_file

from robosculpt import schema
from robosculpt.analysis.verdict import OVERCUT_TOLERANCE, cut_checks, judge, judge_cut
from robosculpt.view.text import verdict_rows

T = np.linspace(0.0, 20.0, 11)
MESH_TASK = {
    schema.T: T,
    schema.EDGE_CLEARANCE: np.full(11, 1e-3),
    schema.SHAFT_CLEARANCE: np.full(11, 5e-4),
    schema.CRITICAL_CLEARANCE: np.full(11, 8e-4),
    schema.LAYER: np.r_[np.ones(6), np.full(5, 2)].astype(int),
}
CONE_TASK = {schema.T: T, schema.EDGE_CLEARANCE: np.full(11, 1e-3)}
CUT_NAMES = {"overcut", "shaft cutting", "removed bone to facial nerve"}


def _by_name(verdict):
    return {c.name: c for c in verdict.checks}


def test_a_cut_within_its_limits_passes_each_check():
    cut = synthetic_cut_file(max_overcut=2e-5, critical=(("facial nerve", 1e-3, 4e-4),))
    checks = _by_name(judge(None, MESH_TASK, cut=cut))
    assert CUT_NAMES <= set(checks)
    assert all(checks[n].ran and checks[n].ok for n in CUT_NAMES)
    assert checks["overcut"].value == pytest.approx(2e-5) and checks["overcut"].limit == OVERCUT_TOLERANCE
    assert checks["removed bone to facial nerve"].slack == pytest.approx(1e-3 - 4e-4)
    verdict = judge_cut(cut)
    assert verdict.status == "safe"
    assert "closest: overcut 0.02 mm at t = 4.5 s (tolerance 0.1 mm)" in verdict.reason  # slack 0.08 mm < the nerve's 0.6 mm


@pytest.mark.parametrize(
    ("kwargs", "broken", "words"),
    [
        ({"max_overcut": 5e-4}, "overcut", "overcut 0.5 mm"),
        ({"max_overcut": 1.0001e-4}, "overcut", "above the 0.1 mm tolerance"),
        ({"shaft_depth": 3e-4}, "shaft cutting", "shaft cutting 0.3 mm"),
        ({"critical": (("facial nerve", 2e-4, 4e-4),)}, "removed bone to facial nerve", "0.2 mm below the 0.4 mm margin"),
    ],
)
def test_a_cut_beyond_a_limit_is_unsafe_and_named(kwargs, broken, words):
    cut = synthetic_cut_file(**kwargs)
    for verdict in (judge_cut(cut), judge(None, MESH_TASK, cut=cut)):
        assert verdict.status == "unsafe"
        assert verdict.reason.startswith(broken) and words in verdict.reason, verdict.reason
        bad = [c.name for c in verdict.checks if c.ran and not c.ok]
        assert bad == [broken]


def test_the_tolerance_is_an_upper_bound_kept_at_equality():
    cut = synthetic_cut_file(max_overcut=1e-4)
    assert judge_cut(cut, tolerance=1e-4).status == "safe"
    assert judge_cut(cut, tolerance=0.99e-4).status == "unsafe"


def test_a_mesh_run_without_a_cut_lists_the_cut_checks_as_not_run():
    verdict = judge(None, MESH_TASK)
    not_run = {c.name: c.reason for c in verdict.not_run}
    assert {"overcut", "shaft cutting", "removed bone to critical structures"} <= set(not_run)
    assert all("no cut simulated" in not_run[n] for n in ("overcut", "shaft cutting"))
    assert not any(c.ran for c in verdict.checks if c.name in CUT_NAMES)
    summary = verdict.summary()
    assert "overcut" not in {c["name"] for c in summary["checks"]}


def test_a_cone_task_keeps_the_thesis_wording():
    verdict = judge(None, CONE_TASK)
    (overcut,) = [c for c in verdict.checks if c.name == "overcut"]
    assert not overcut.ran and overcut.reason.startswith("no over-cut model")
    assert [c.name for c in verdict.checks if "cut" in c.name] == ["overcut"]


def test_a_structure_no_removed_bone_came_near_is_kept_and_jsonable():
    cut = synthetic_cut_file(critical=(("facial nerve", 1e-3, 4e-4), ("sigmoid sinus", np.inf, 1e-3)))
    verdict = judge_cut(cut)
    sinus = _by_name(verdict)["removed bone to sigmoid sinus"]
    assert sinus.ran and sinus.ok and sinus.time is None
    text = json.dumps(verdict.summary(), allow_nan=False)  # inf never reaches summary.json
    assert '"value_m": null' in text
    rows = dict(verdict_rows(verdict))
    assert rows["check removed bone to sigmoid sinus"].startswith("no removed bone within reach")


def test_a_task_without_critical_structures():
    cut = synthetic_cut_file(critical=())
    names = [(c.name, c.ran) for c in cut_checks(cut)]
    assert names == [("overcut", True), ("shaft cutting", True), ("removed bone to critical structures", False)]


def test_a_stopped_run_within_its_limits_is_stopped():
    assert judge_cut(synthetic_cut_file(), stopped="singular at t = 3 s").status == "stopped"
    assert judge_cut(synthetic_cut_file(max_overcut=1e-3), stopped="singular at t = 3 s").status == "unsafe"
