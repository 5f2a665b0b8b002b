"""Every option of a constrained run means what it says (issue 25 item 5).

* ``integrator = "accurate"`` with the constrained formulation was silently run as forward Euler; it is
  refused naming the field, from the task's ``[ik]`` table (``ik.integrator``), from the keyword and from
  the CLI (one line, exit 2, no output file);
* a constrained run that misses its tracking goal (tip 1e-5 m, axis 1e-4 rad) says so in its verdict:
  the goal checks against values built by hand, and a real run tracked with low gains at 100 Hz.
"""

import subprocess
import sys

import numpy as np
import pytest

from robosculpt import ik, schema
from robosculpt.analysis.tracking import AXIS_GOAL, TIP_GOAL, judge_run, tracking_checks
from robosculpt.analysis.verdict import judge
from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec, preset_path
from robosculpt.view.text import verdict_rows


def constrained_accurate(spec):
    return spec.with_ik({**spec.ik, "formulation": "constrained", "integrator": "accurate"})


def test_accurate_from_the_table_is_refused_naming_the_field(robot, task1_spec):
    with pytest.raises(InvalidInput) as info:
        ik.run_spec(robot, constrained_accurate(task1_spec))
    assert (info.value.field, info.value.value) == ("ik.integrator", "accurate")
    assert "thesis" in str(info.value.expected)
    with pytest.raises(InvalidInput) as info:
        ik.run_spec(robot, task1_spec, formulation="constrained", integrator="accurate")
    assert (info.value.field, info.value.value) == ("integrator", "accurate")


@pytest.mark.subprocess
def test_the_cli_refuses_constrained_accurate_in_one_line(tmp_path):
    text = preset_path("task1").read_text()
    assert 'integrator = "thesis"' in text
    task = tmp_path / "task.toml"
    task.write_text(text.replace('integrator = "thesis"', 'integrator = "accurate"\nformulation = "constrained"'))
    out = tmp_path / "run.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "robosculpt", "ik", str(task), "-o", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robosculpt: error:") and "ik.integrator" in lines[0], proc.stderr
    assert not out.exists()


def run_arrays(integrator, tip, axis):
    t = np.arange(len(tip)) * 0.01
    err = np.zeros((len(tip), 3))
    err[:, 1] = tip  # along y: |e_p| is tip
    return {schema.INTEGRATOR: np.array(integrator), schema.T: t, schema.ERR_POS: err, schema.ERR_AXIS: np.asarray(axis)}


def test_goal_checks_against_values_by_hand():
    tip = np.array([0.0, 2e-6, 3e-5, 1e-6, 4e-5, 0.0])  # above 1e-5 m first at sample 2, worst at 4
    axis = np.array([0.0, -5e-5, 9e-5, 2e-4, 1e-5, 0.0])  # above 1e-4 rad only at sample 3 (|.|)
    arrays = run_arrays("constrained", tip, axis)
    checks = {c.name: c for c in tracking_checks(arrays)}
    tip_check, axis_check = checks["tip tracking"], checks["axis tracking"]
    assert (tip_check.value, tip_check.limit, tip_check.time, tip_check.first_violation) == (4e-5, TIP_GOAL, 0.04, 0.02)
    assert (axis_check.value, axis_check.limit, axis_check.time, axis_check.first_violation) == (2e-4, AXIS_GOAL, 0.03, 0.03)
    assert not tip_check.ok and tip_check.goal == "m"
    assert "MISSED" not in judge(None, tracking=list(checks.values())).reason  # judge lists goals, judges margins
    verdict = judge_run(arrays, None)
    assert verdict.status == "incomplete"  # a goal does not decide the status (the patient did: not checked)
    assert "TRACKING GOAL MISSED" in verdict.reason and "tip tracking 4e-05 m above the goal 1e-05 m" in verdict.reason
    assert "axis tracking 0.0002 rad" in verdict.reason
    rows = dict(verdict_rows(verdict))
    assert "MISSED, first at t = 0.02 s" in rows["check tip tracking"]
    assert verdict.summary()["checks"][-1]["unit"] == "rad"


def test_a_run_within_its_goal_and_a_thesis_run_say_nothing_of_it():
    small = np.full(4, 1e-6)
    arrays = run_arrays("constrained", small, small)
    assert [c.ok for c in tracking_checks(arrays)] == [True, True]
    verdict = judge_run(arrays, None)
    assert "MISSED" not in verdict.reason
    assert "met" in dict(verdict_rows(verdict))["check axis tracking"]
    assert tracking_checks(run_arrays("thesis", 10 * small + 1.0, small)) == []  # thesis mode: judged by margins only
    free = tracking_checks(run_arrays("constrained", small, np.full(4, 1.0)), rows="position")
    assert [c.name for c in free] == ["tip tracking"]  # the axis is free: no axis goal


def test_a_real_run_with_low_gains_misses_its_goal(robot):
    spec = load_spec("task1").with_rate(100.0).for_robot(robot)
    task = spec.sample()
    settings = ik.ConstrainedSettings(rows="axis", clearance="inequality", collisions=False)
    gains = ik.Gains.uniform(1.0)
    start = ik.qp.constrained_start(robot, task, settings, gains)
    run = ik.solve_constrained(robot, task, start.q, gains, settings, on_failure="return")  # K = 1 at 100 Hz lags the path
    arrays = run.arrays()
    tip = np.linalg.norm(arrays[schema.ERR_POS], axis=1)
    checks = {c.name: c for c in tracking_checks(arrays, settings.rows)}
    assert checks["tip tracking"].value == pytest.approx(tip.max(), rel=0, abs=0)
    assert tip.max() > TIP_GOAL  # the oracle: the recorded errors themselves
    assert not checks["tip tracking"].ok
    assert "TRACKING GOAL MISSED: tip tracking" in judge_run(arrays, None, rows=settings.rows).reason
