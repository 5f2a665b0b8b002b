"""The per-process plan cache (robosculpt.task.mesh.plan_cache, issue 26): a study's candidates re-read the same
task file and get the plan those inputs make, bit for bit, planned once.

Oracles: the uncached planner itself (``make_plan``, run again on a fresh copy of the task) compared array by
array with ``np.array_equal``; the sampled task of a cached and of an uncached plan compared the same way; a
change of any planning input (the tool's step-over, c_cl) must not hit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracles import cavities

from robosculpt.task import load_spec
from robosculpt.task.mesh import plan_cache
from robosculpt.task.mesh.spec import LayerPlan


@pytest.fixture
def made(tmp_path):
    plan_cache.clear()
    yield cavities.nerve_pocket(tmp_path, step_over=0.8)
    plan_cache.clear()


def arrays(obj, prefix=""):
    """Every array and number reachable through ``obj``'s dataclass fields and tuples, by path."""
    out = {}
    if isinstance(obj, np.ndarray):
        out[prefix] = obj
    elif isinstance(obj, (int, float)):
        out[prefix] = np.asarray(obj)
    elif isinstance(obj, (tuple, list)):
        for i, item in enumerate(obj):
            out |= arrays(item, f"{prefix}[{i}]")
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            out |= arrays(getattr(obj, f.name), f"{prefix}.{f.name}")
    elif hasattr(obj, "wkb"):  # shapely
        out[prefix] = np.frombuffer(obj.wkb, dtype=np.uint8)
    return out


def assert_same(a, b):
    fa, fb = arrays(a), arrays(b)
    assert fa.keys() == fb.keys()
    for key in fa:
        assert fa[key].dtype == fb[key].dtype and np.array_equal(fa[key], fb[key]), key


def test_a_reread_task_gets_the_same_plan_planned_once(made):
    first, again = load_spec(made.toml), load_spec(made.toml)
    assert first is not again and first.cavity is not again.cavity  # two reads of the file, as two candidates make
    plan = first.layer_plan
    assert plan_cache.stats() == {"hits": 0, "misses": 1, "uncached": 0, "derived_hits": 0, "kept": 1}
    assert again.layer_plan is plan
    assert plan_cache.stats()["hits"] == 1
    fresh = load_spec(made.toml).make_plan()  # planned anew, no cache
    assert isinstance(fresh, LayerPlan) and fresh is not plan
    assert len(arrays(plan)) > 10
    assert_same(plan, fresh)


def test_cached_and_uncached_plans_sample_the_same_task(made):
    cached = load_spec(made.toml)
    cached.sample()  # planned and its axes searched: misses
    reread = load_spec(made.toml)
    assert reread.layer_plan is cached.layer_plan and reread.axes is cached.axes  # hits
    uncached = dataclasses.replace(load_spec(made.toml), plan=load_spec(made.toml).make_plan())
    a, b = reread.sample(), uncached.sample()
    assert uncached.axes is not reread.axes  # another plan's objects: searched anew
    for name in ("t", "p", "R", "v", "w", "q7", "q7dot", "edge_clearance", "crossing_depth", "theta", "phi", "alpha"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.extras.keys() == b.extras.keys()
    for key in a.extras:
        assert np.array_equal(a.extras[key], b.extras[key]), key


def test_a_moved_cavity_keeps_its_searched_axes(made):
    """A study's cavity parameters move the cavity (with_cone): the axes are local, searched once."""
    from robosculpt.task.mesh.axis_search import search_axes

    spec = load_spec(made.toml)
    moved = spec.with_cone(origin=spec.cone.origin + np.array([0.01, 0.0, -0.005]), clearance_margin=0.02)
    assert moved.axes is spec.axes
    assert plan_cache.stats()["derived_hits"] == 1
    t = np.linspace(0.0, spec.duration, 97)
    fresh = search_axes(spec.layer_plan.fields, spec.tool, spec.timed.position, spec.duration, spec.search)
    assert np.array_equal(fresh.axis(t), moved.axes.axis(t))
    assert spec.with_rate(spec.rate * 2).axes is not spec.axes  # another rate: another search


def test_another_tool_or_clearance_margin_is_planned_again(made):
    spec = load_spec(made.toml)
    plan = spec.layer_plan
    coarser = dataclasses.replace(spec, tool=dataclasses.replace(spec.tool, step_over=1.0))
    wider = dataclasses.replace(
        spec, cavity=dataclasses.replace(spec.cavity, clearance_margin=spec.cavity.clearance_margin + 1e-3)
    )
    assert coarser.layer_plan is not plan and len(coarser.layer_plan.toolpath.points) < len(plan.toolpath.points)
    assert wider.layer_plan is not plan
    np.testing.assert_allclose(wider.layer_plan.sphere_radii, plan.sphere_radii + 1e-3, rtol=0, atol=1e-15)
    assert plan_cache.stats()["misses"] == 3


def test_the_cached_plan_cannot_be_changed_in_place(made):
    plan = load_spec(made.toml).layer_plan
    with pytest.raises(ValueError, match="read-only"):
        plan.toolpath.points[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        plan.fields.bone[0, 0, 0] = 1.0


def test_the_fingerprint_is_exact_and_refuses_what_it_does_not_know():
    x = np.array([0.1, 0.2])
    assert plan_cache.fingerprint(x) == plan_cache.fingerprint(x.copy())
    assert plan_cache.fingerprint(x) != plan_cache.fingerprint(x + np.spacing(x))  # one ulp
    assert plan_cache.fingerprint(x) != plan_cache.fingerprint(x.astype(np.float32))
    assert plan_cache.fingerprint(1.0) != plan_cache.fingerprint(1)
    assert plan_cache.fingerprint((1, 2)) != plan_cache.fingerprint([1, 2])
    with pytest.raises(plan_cache.Unhashable):
        plan_cache.fingerprint(object())


def test_the_cache_keeps_the_most_recent_plans(made, monkeypatch):
    monkeypatch.setattr(plan_cache, "MAX_PLANS", 2)
    made_plans = [plan_cache.cached_plan((i,), lambda i=i: np.full(3, float(i))) for i in range(3)]
    assert plan_cache.stats()["kept"] == 2
    assert plan_cache.cached_plan((2,), lambda: np.zeros(3)) is made_plans[2]  # kept
    assert plan_cache.cached_plan((0,), lambda: np.zeros(3)) is not made_plans[0]  # dropped: made again
