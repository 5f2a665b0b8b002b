"""The searches: random candidates from their index, the grid within the budget, CMA-ES deterministic."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from oracles.study import write_study

from robosculpt.analysis.study.search import candidate_count, grid_points, make_search
from robosculpt.analysis.study.study import Study


@pytest.fixture
def study(tmp_path: Path) -> Study:
    return Study.load(write_study(tmp_path))


def test_random_candidates_come_from_their_index(tmp_path: Path) -> None:
    study = Study.load(write_study(tmp_path, method="random", budget=7))
    batch = make_search(study).ask()
    assert [c.index for c in batch] == list(range(7))
    u3 = np.random.default_rng([3, 4]).random(2)  # seed 3, candidate 4
    assert batch[4].values == pytest.approx((0.06 + 0.04 * u3[0], 0.005 + 0.015 * u3[1]), abs=0)


def test_grid_has_at_most_budget_points() -> None:
    assert [grid_points(b, 2) for b in (1, 3, 4, 8, 9, 200)] == [1, 1, 2, 2, 3, 14]
    assert grid_points(1000, 3) == 10 and grid_points(999, 3) == 9


def test_cmaes_is_deterministic_and_depends_on_the_losses(study: Study) -> None:
    def generations(score: object) -> list[tuple[float, ...]]:
        search, out = make_search(study), []
        while batch := search.ask():
            out += [c.values for c in batch]
            search.tell(batch, [(score(c.values),) for c in batch])  # type: ignore[operator]
        return out

    a = generations(lambda v: (v[0] - 0.09) ** 2)
    assert len(a) == candidate_count(study) == 12
    assert a == generations(lambda v: (v[0] - 0.09) ** 2)
    assert a != generations(lambda v: (v[1] - 0.01) ** 2)
