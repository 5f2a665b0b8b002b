"""One evaluation: its metrics against the design re-run without the study's code, the reasons, the constraint rule."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from oracles.study import rerun_design, write_study

from robosculpt.analysis.study.evaluate import PENALTY, Evaluation, evaluate, loss
from robosculpt.analysis.study.run import best_of
from robosculpt.analysis.study.study import Study


@pytest.fixture
def study(tmp_path: Path) -> Study:
    return Study.load(write_study(tmp_path))


def test_constraint_rule_orders_feasible_then_violation_then_failed(study: Study) -> None:
    ok = Evaluation(0, (0.07, 0.01), {"min_mu1": 5e-4}, "ok")
    better = Evaluation(1, (0.07, 0.01), {"min_mu1": 7e-4}, "ok")
    near = Evaluation(2, (0.07, 0.01), {"min_mu1": 9e-4}, "infeasible", "x", 0.1)
    far = Evaluation(3, (0.07, 0.01), {"min_mu1": 9e-4}, "infeasible", "x", 2.0)
    failed = Evaluation(4, (0.07, 0.01), {}, "failed", "x", math.inf)
    order = sorted([failed, far, ok, near, better], key=lambda e: loss(study, e))
    assert [e.index for e in order] == [1, 0, 2, 3, 4]
    assert loss(study, near) >= PENALTY
    assert best_of(study, [failed, far, ok, near, better]) is better


# ---------------------------------------------------------------- metrics against a direct re-run
def test_an_evaluation_matches_its_design_rerun_directly(study: Study, tmp_path: Path) -> None:
    ev = evaluate((study, 0, (0.08, 0.012)))
    direct = rerun_design(tmp_path, 0.08, 0.012)
    for name, value in direct.items():
        assert ev.metrics[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    assert ev.feasible == (direct["min_head_distance"] >= 0.005 and direct["max_err_pos"] <= 1e-5)


def test_an_unreachable_design_is_infeasible_with_its_reason(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path))
    ev = evaluate((study, 5, (0.06, 0.005)))
    assert ev.status == "infeasible" and "min_head_distance" in ev.reason  # c_cl = 5 mm: the thesis's unsafe run
    path = write_study(tmp_path)
    path.write_text(path.read_text().replace('name = "cavity.clearance_margin"', 'name = "cavity.origin.x"'))
    far = evaluate((Study.load(path), 0, (0.08, 5.0)))  # the cone 5 m away
    assert far.status == "failed" and far.metrics == {} and far.reason.startswith("short:"), far.reason
