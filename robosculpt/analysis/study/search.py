"""How a study draws its candidates: random, grid, CMA-ES (the ``cmaes`` package) or NSGA-II (optuna's), deterministically.

The search works in normalised coordinates u in [0, 1]^d (each parameter's range); a
candidate's values are ``lower + u (upper - lower)``. Candidates come in batches
(:meth:`Search.ask`), numbered in the order they are drawn; a batch is evaluated in
parallel and its loss vectors (one loss an objective) are told back in candidate order
(:meth:`Search.tell`), so the candidates do not depend on how many workers there are or which
finishes first:

* ``random``: one batch of ``budget`` candidates, u_i from ``default_rng([seed, i])``;
* ``grid``: one batch, n points per parameter with n^d <= budget (n = 1: the middle);
* ``cmaes``: one batch per generation of CMA-ES (:class:`cmaes.CMA` with the bounds [0, 1],
  mean 0.5, ``sigma``, ``seed``, ``population``; the last one cut to the budget). The losses
  follow :func:`robosculpt.analysis.study.evaluate.loss` (feasible by the objective, then by the
  constraint violation, then the failed ones); CMA-ES only uses their ranks, of the first objective;
* ``nsga2``: one batch per generation of NSGA-II (:class:`optuna.samplers.NSGAIISampler`, ``seed``,
  ``population`` (default 20), an in-memory optuna study asked and told in candidate order, u_k a
  float in [0, 1]; the last generation cut to the budget). The losses are
  :func:`robosculpt.analysis.study.evaluate.losses`: its non-dominated sorting ranks the infeasible
  candidates after every feasible one, by their violation.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .study import Study

__all__ = ["Candidate", "Search", "make_search", "candidate_count", "grid_points"]


@dataclass(frozen=True)
class Candidate:
    """A candidate: its index, normalised coordinates u (d,) and parameter values."""

    index: int
    u: np.ndarray
    values: tuple[float, ...]


class Search(Protocol):
    def ask(self) -> list[Candidate]:
        """The next batch of candidates ([] when the budget is spent)."""
        ...

    def tell(self, batch: Sequence[Candidate], losses: Sequence[tuple[float, ...]]) -> None:
        """The loss vectors (one loss an objective) of a whole batch, in the batch's order."""
        ...


def _candidate(study: Study, index: int, u: np.ndarray) -> Candidate:
    return Candidate(index, u, tuple(p.value(float(x)) for p, x in zip(study.parameters, u, strict=True)))


def grid_points(budget: int, dimension: int) -> int:
    """Points per parameter of a grid of at most ``budget`` candidates."""
    n = max(1, int(math.floor(budget ** (1.0 / dimension) + 1e-9)))
    while (n + 1) ** dimension <= budget:
        n += 1
    while n > 1 and n**dimension > budget:
        n -= 1
    return n


def candidate_count(study: Study) -> int:
    """How many candidates the study evaluates."""
    if study.search.method == "grid":
        return grid_points(study.search.budget, len(study.parameters)) ** len(study.parameters)
    return study.search.budget


class _OneBatch:
    """A search whose candidates are all known up front (random, grid)."""

    def __init__(self, candidates: list[Candidate]) -> None:
        self._batch: list[Candidate] | None = candidates

    def ask(self) -> list[Candidate]:
        batch, self._batch = self._batch or [], None
        return batch

    def tell(self, batch: Sequence[Candidate], losses: Sequence[tuple[float, ...]]) -> None:
        return None


def _random(study: Study) -> _OneBatch:
    d, seed = len(study.parameters), study.search.seed
    return _OneBatch([_candidate(study, i, np.random.default_rng([seed, i]).random(d)) for i in range(study.search.budget)])


def _grid(study: Study) -> _OneBatch:
    d = len(study.parameters)
    n = grid_points(study.search.budget, d)
    axis = np.linspace(0.0, 1.0, n) if n > 1 else np.array([0.5])
    points = [np.array(p) for p in itertools.product(axis, repeat=d)]
    return _OneBatch([_candidate(study, i, u) for i, u in enumerate(points)])


class _Cmaes:
    """CMA-ES generation by generation."""

    def __init__(self, study: Study) -> None:
        from cmaes import CMA

        d = len(study.parameters)
        s = study.search
        self._study = study
        self._cma = CMA(
            mean=np.full(d, 0.5),
            sigma=s.sigma,
            bounds=np.tile([0.0, 1.0], (d, 1)),
            seed=s.seed,
            population_size=s.population,
        )
        self._next = 0

    def ask(self) -> list[Candidate]:
        left = self._study.search.budget - self._next
        if left <= 0:
            return []
        batch = [self._cma.ask() for _ in range(self._cma.population_size)][:left]
        out = [_candidate(self._study, self._next + k, u) for k, u in enumerate(batch)]
        self._next += len(out)
        return out

    def tell(self, batch: Sequence[Candidate], losses: Sequence[tuple[float, ...]]) -> None:
        if len(batch) == self._cma.population_size:  # a cut last generation is not told: nothing follows it
            self._cma.tell([(c.u, float(v[0])) for c, v in zip(batch, losses, strict=True)])


#: NSGA-II's generation when ``[search] population`` is not given.
NSGA2_POPULATION = 20


class _Nsga2:
    """NSGA-II generation by generation: an in-memory optuna study, asked and told in candidate order."""

    def __init__(self, study: Study) -> None:
        import optuna
        from optuna.distributions import BaseDistribution, FloatDistribution

        optuna.logging.set_verbosity(optuna.logging.WARNING)  # a line a trial otherwise
        self._study = study
        self._population = study.search.population or NSGA2_POPULATION
        sampler = optuna.samplers.NSGAIISampler(population_size=self._population, seed=study.search.seed)
        self._optuna = optuna.create_study(directions=["minimize"] * len(study.objectives), sampler=sampler)
        self._space: dict[str, BaseDistribution] = {f"u{k}": FloatDistribution(0.0, 1.0) for k in range(len(study.parameters))}
        self._trials: dict[int, optuna.Trial] = {}
        self._next = 0

    def ask(self) -> list[Candidate]:
        left = self._study.search.budget - self._next
        if left <= 0:
            return []
        out = []
        for k in range(min(self._population, left)):
            trial = self._optuna.ask(self._space)
            u = np.array([trial.params[name] for name in self._space], dtype=float)
            out.append(_candidate(self._study, self._next + k, u))
            self._trials[self._next + k] = trial
        self._next += len(out)
        return out

    def tell(self, batch: Sequence[Candidate], losses: Sequence[tuple[float, ...]]) -> None:
        for c, v in zip(batch, losses, strict=True):
            self._optuna.tell(self._trials.pop(c.index), [float(x) for x in v])


def make_search(study: Study) -> Search:
    """The study's search, at its first batch."""
    if study.search.method == "random":
        return _random(study)
    if study.search.method == "grid":
        return _grid(study)
    if study.search.method == "nsga2":
        return _Nsga2(study)
    return _Cmaes(study)
