"""Several objectives: the file's rules, the loss vectors, the Pareto front against brute force (every pair),
NSGA-II's candidates (deterministic for a seed, a front that improves on ZDT1) and a study's front written."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from oracles.study import write_study

from robosculpt.analysis.study.evaluate import PENALTY, Evaluation, judge, loss, losses
from robosculpt.analysis.study.pareto import pareto_front
from robosculpt.analysis.study.search import make_search
from robosculpt.analysis.study.study import Study
from robosculpt.errors import InvalidInput

TWO = 'maximize = ["min_mu1", "min_head_distance"]'
THREE = 'maximize = ["min_mu1", "min_head_distance"]\nminimize = "max_qdot"'


def _study(tmp_path: Path, objective: str, method: str = "random", budget: int = 12, extra: str = "") -> Study:
    path = write_study(tmp_path, method=method, budget=budget)
    text = path.read_text()
    assert 'maximize = "min_mu1"' in text
    path.write_text(text.replace('maximize = "min_mu1"', objective).replace("seed = 3", "seed = 3" + extra))
    return Study.load(path)


# ---------------------------------------------------------------- the file
def test_objectives_keep_the_files_order_maximize_first(tmp_path: Path) -> None:
    study = _study(tmp_path, 'minimize = ["max_qdot", "max_err_pos"]\nmaximize = ["min_mu1", "min_head_distance"]')
    assert [(o.metric.name, o.maximize) for o in study.objectives] == [
        ("min_mu1", True),
        ("min_head_distance", True),
        ("max_qdot", False),
        ("max_err_pos", False),
    ]
    assert study.objective is study.objectives[0]
    one = _study(tmp_path, 'minimize = "max_qdot"')
    assert len(one.objectives) == 1 and one.objective.metric.name == "max_qdot" and not one.objective.maximize


@pytest.mark.parametrize(
    ("objective", "method", "field"),
    [
        ('maximize = ["min_mu1", "min_mu1"]', "random", "objective.maximize[1]"),
        ('maximize = ["min_mu1"]\nminimize = "min_mu1"', "random", "objective.minimize"),
        ('maximize = "min_mu1"\nminimize = ["max_qdot", "min_mu1"]', "random", "objective.minimize[1]"),
        ('maximize = ["min_mu1", "min_mu9"]', "random", "objective.maximize[1]"),
        ("maximize = []", "random", "objective"),
        (TWO, "cmaes", "search.method"),
    ],
)
def test_each_mistake_of_several_objectives_names_its_field(tmp_path: Path, objective: str, method: str, field: str) -> None:
    with pytest.raises(InvalidInput) as err:
        _study(tmp_path, objective, method=method)
    assert err.value.field == field, err.value
    if method == "cmaes":
        assert err.value.expected == '"nsga2", "random" or "grid" for several objectives'


# ---------------------------------------------------------------- losses and feasibility
def test_losses_follow_the_constraint_rule_on_every_component(tmp_path: Path) -> None:
    study = _study(tmp_path, THREE)
    ok = Evaluation(0, (0.07, 0.01), {"min_mu1": 5e-4, "min_head_distance": 0.01, "max_qdot": 0.6}, "ok")
    near = Evaluation(1, (0.07, 0.01), ok.metrics, "infeasible", "x", 0.25)
    failed = Evaluation(2, (0.07, 0.01), {}, "failed", "x", math.inf)
    assert losses(study, ok) == (-5e-4, -0.01, 0.6)
    assert losses(study, near) == (PENALTY * 1.25,) * 3
    assert losses(study, failed) == (PENALTY**2,) * 3
    assert [loss(study, e) for e in (ok, near, failed)] == [losses(study, e)[0] for e in (ok, near, failed)]


def test_every_objective_must_be_finite_to_be_feasible(tmp_path: Path) -> None:
    """A NaN in the third objective, all constraints met: infeasible (the first objective alone was checked before)."""
    study = _study(tmp_path, THREE)
    metrics = {"min_mu1": 5e-4, "min_head_distance": 0.01, "max_err_pos": 1e-6, "max_qdot": math.nan}
    status, reason, violation = judge(study, metrics)
    assert status == "infeasible" and reason.startswith("max_qdot") and violation == math.inf
    assert judge(study, {**metrics, "max_qdot": 0.6}) == ("ok", "", 0.0)


# ---------------------------------------------------------------- the front against brute force
def _brute_front(study: Study, evaluations: list[Evaluation]) -> set[int]:
    """Every pair checked on the metrics themselves (>= for a maximised one, <= for a minimised one)."""

    def no_worse(a: Evaluation, b: Evaluation, o: object) -> bool:
        name, up = o.metric.name, o.maximize  # type: ignore[attr-defined]
        return a.metrics[name] >= b.metrics[name] if up else a.metrics[name] <= b.metrics[name]

    ok = [e for e in evaluations if e.status == "ok"]
    out = set()
    for e in ok:
        beaten = any(
            all(no_worse(f, e, o) for o in study.objectives)
            and any(f.metrics[o.metric.name] != e.metrics[o.metric.name] for o in study.objectives)
            for f in ok
        )
        if not beaten:
            out.add(e.index)
    return out


@pytest.mark.parametrize("objective", [TWO, THREE])
def test_front_is_the_brute_force_one_on_small_grids_with_ties_and_duplicates(tmp_path: Path, objective: str) -> None:
    study = _study(tmp_path, objective)
    names = [o.metric.name for o in study.objectives]
    rng = np.random.default_rng(7)
    sizes = []
    for trial in range(300):
        n = int(rng.integers(1, 25))
        levels = rng.integers(0, 4, size=(n, len(names))) * 0.25  # a 4-level grid: many ties and duplicates
        status = rng.choice(["ok", "ok", "ok", "infeasible", "failed"], size=n)
        evs = [
            Evaluation(i, (0.07, 0.01), dict(zip(names, map(float, row), strict=True)), str(s), "", 0.0 if s == "ok" else 1.0)
            for i, (row, s) in enumerate(zip(levels, status, strict=True))
        ]
        got = [e.index for e in pareto_front(study, list(rng.permutation(evs)))]  # type: ignore[arg-type]
        assert got == sorted(got) and set(got) == _brute_front(study, evs), trial
        sizes.append(len(got))
    assert max(sizes) >= 5 and min(sizes) == 0  # fronts of many points and none (no feasible) were met


def test_equal_designs_are_both_on_the_front(tmp_path: Path) -> None:
    study = _study(tmp_path, TWO)
    m = {"min_mu1": 5e-4, "min_head_distance": 0.01}
    evs = [Evaluation(3, (0.07, 0.01), m), Evaluation(1, (0.07, 0.01), m), Evaluation(2, (0.07, 0.01), {**m, "min_mu1": 4e-4})]
    assert [e.index for e in pareto_front(study, evs)] == [1, 3]


# ---------------------------------------------------------------- NSGA-II on a cheap objective pair
#: Three more design variables (for drawing candidates only: nothing is evaluated): ZDT1 in 5 dimensions.
MORE = "".join(f'[[parameter]]\nname = "{n}"\nlower = 0.0\nupper = 0.1\n' for n in ("joint4.d", "joint5.d", "base.xyz.x"))


def _nsga2(tmp_path: Path, budget: int, population: int, seed: int = 3, more: bool = False) -> Study:
    study = _study(tmp_path, TWO, method="nsga2", budget=budget, extra=f"\npopulation = {population}")
    if seed != 3 or more:
        path = Path(tmp_path / "study.toml")
        path.write_text((MORE if more else "") + path.read_text().replace("seed = 3", f"seed = {seed}"))
        study = Study.load(path)
    return study


def _unit(study: Study, values: tuple[float, ...]) -> np.ndarray:
    return np.array([(v - p.lower) / (p.upper - p.lower) for p, v in zip(study.parameters, values, strict=True)])


def _zdt1(study: Study, values: tuple[float, ...]) -> tuple[float, float]:
    """ZDT1 of the normalised parameters u (the first is f1); its front: every other u = 0, f2 = 1 - sqrt(f1)."""
    u = _unit(study, values)
    g = 1.0 + 9.0 * float(np.mean(u[1:]))
    return float(u[0]), g * (1.0 - math.sqrt(u[0] / g))


def _drawn(study: Study, flip: bool = False) -> list[list[tuple[float, ...]]]:
    """Each generation's candidates, told ZDT1 (or its negative) in candidate order."""
    search, out = make_search(study), []
    while batch := search.ask():
        start = sum(map(len, out))
        assert [c.index for c in batch] == list(range(start, start + len(batch)))
        out.append([c.values for c in batch])
        search.tell(batch, [tuple(-x if flip else x for x in _zdt1(study, c.values)) for c in batch])
    return out


def _hypervolume(points: list[tuple[float, float]], ref: tuple[float, float]) -> float:
    """The area dominated by ``points`` (both minimised) up to ``ref``: a sweep in the first coordinate."""
    area, best = 0.0, ref[1]
    for x, y in sorted(p for p in points if p[0] < ref[0] and p[1] < ref[1]):
        if y < best:
            area += (ref[0] - x) * (best - y)
            best = y
    return area


def test_nsga2_draws_the_same_candidates_for_a_seed_in_generations_of_its_population(tmp_path: Path) -> None:
    study = _nsga2(tmp_path, 50, 8)
    a = _drawn(study)
    assert [len(g) for g in a] == [8] * 6 + [2]  # generations of the population, the last cut to the budget
    assert a == _drawn(study) == _drawn(_nsga2(tmp_path, 50, 8))  # the same search, and the same file read again
    assert _drawn(_nsga2(tmp_path, 50, 8, seed=4))[0] != a[0]
    flipped = _drawn(study, flip=True)  # the same first generation (random), then other parents
    assert flipped[0] == a[0] and flipped[1:] != a[1:]
    for p, column in zip(study.parameters, np.array([v for g in a for v in g]).T, strict=True):
        assert p.lower <= column.min() and column.max() <= p.upper


_DRAW = """
import sys
from pathlib import Path
from robosculpt.analysis.study.search import make_search
from robosculpt.analysis.study.study import Study
study = Study.load(sys.argv[1])
search, out = make_search(study), []
while batch := search.ask():
    out += [c.values for c in batch]
    search.tell(batch, [(float(sum(c.values)), float(c.values[0] - c.values[1])) for c in batch])
print(repr(out))
"""


@pytest.mark.subprocess
def test_nsga2_draws_the_same_candidates_in_another_process_whatever_its_hash_seed(tmp_path: Path) -> None:
    """A resumed study re-draws its candidates in a new process: optuna's draws must not follow set or dict order."""
    import os
    import subprocess
    import sys

    study = _nsga2(tmp_path, 60, 10, more=True)
    search, here = make_search(study), []
    while batch := search.ask():
        here += [c.values for c in batch]
        search.tell(batch, [(float(sum(c.values)), float(c.values[0] - c.values[1])) for c in batch])
    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, PYTHONPATH=os.pathsep.join(sys.path))
        run = subprocess.run([sys.executable, "-c", _DRAW, str(tmp_path / "study.toml")], env=env, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        assert run.stdout.strip() == repr(here)


def test_nsga2_front_improves_on_zdt1_where_random_search_finds_none(tmp_path: Path) -> None:
    """ZDT1 in 5 dimensions, 1000 candidates: a random search of the same budget covers under 30 % of the
    hypervolume near the true front (ref (1.1, 1.1)); NSGA-II over 60 %, generation after generation (seeds
    0-7 of both: NSGA-II 0.61-0.80, random 0.03-0.23, of 0.877)."""
    nsga = _nsga2(tmp_path, 1000, 20, more=True)
    assert len(nsga.parameters) == 5
    scored = [[_zdt1(nsga, v) for v in g] for g in _drawn(nsga)]
    ref = (1.1, 1.1)
    ideal = _hypervolume([(x, 1.0 - math.sqrt(x)) for x in np.linspace(0, 1, 4001)], ref)  # the true front, densely
    by_generation = [_hypervolume([p for g in scored[: k + 1] for p in g], ref) for k in range(len(scored))]
    random = _study(tmp_path, TWO, method="random", budget=1000)
    path = tmp_path / "study.toml"
    path.write_text(MORE + path.read_text())
    random = Study.load(path)
    random_hv = _hypervolume([_zdt1(random, c.values) for c in make_search(random).ask()], ref)
    assert by_generation[0] <= random_hv < 0.3 * ideal, (random_hv, ideal)
    assert 0.6 * ideal < by_generation[-1] <= ideal + 1e-9, (by_generation[-1], ideal)
    assert by_generation[len(scored) // 2] < by_generation[-1]  # still improving in the second half
