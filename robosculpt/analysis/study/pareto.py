"""The Pareto front of a study with several objectives: the feasible designs no other feasible design dominates.

Each feasible evaluation is a point of loss vectors (:func:`~robosculpt.analysis.study.evaluate.losses`:
one loss an objective, all minimised, a maximised metric negated). ``a`` dominates ``b`` when it is no
worse in every objective and better in one. The front is the feasible evaluations that no feasible
evaluation dominates; two designs of equal losses (a tie, or the same design drawn twice) dominate
neither the other, so both are on it. It is found in O(n |front|): sorted lexicographically by their
losses, a point can only be dominated by one before it, and then by one on the front of those before
it (dominance is transitive), so each point is checked against the front found so far.

``DIR/front.csv``: one row a front design, by index: ``index``, the parameters by name, each
objective's metric (its value, not its loss).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable

import numpy as np

from ...io import atomic_write_text
from .evaluate import Evaluation, losses
from .study import Study

__all__ = ["dominates", "pareto_front", "front_columns", "write_front_table"]


def dominates(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Whether loss vector ``a`` dominates ``b``: no worse in every component, better in one."""
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(x < y for x, y in zip(a, b, strict=True))


def pareto_front(study: Study, evaluations: Iterable[Evaluation]) -> tuple[Evaluation, ...]:
    """The feasible evaluations no feasible evaluation dominates (by their losses), in index order."""
    ok = [(losses(study, e), e.index, e) for e in evaluations if e.feasible]
    ok.sort(key=lambda t: (t[0], t[1]))
    kept: list[Evaluation] = []
    front = np.empty((0, len(study.objectives)))
    for vector, _, ev in ok:
        v = np.asarray(vector, dtype=float)
        if front.size and bool(np.any(np.all(front <= v, axis=1) & np.any(front < v, axis=1))):
            continue
        kept.append(ev)
        front = np.vstack([front, v])
    return tuple(sorted(kept, key=lambda e: e.index))


def front_columns(study: Study) -> list[str]:
    """``front.csv``'s header: index, the parameters, each objective's metric."""
    return ["index", *study.parameter_names, *(o.metric.name for o in study.objectives)]


def write_front_table(study: Study, front: Iterable[Evaluation], path: str | os.PathLike[str]) -> None:
    """``front.csv`` (atomically): a row a front design; numbers written with ``repr`` (they read back exactly)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(front_columns(study))
    for e in front:
        goals = (repr(float(e.metrics[o.metric.name])) for o in study.objectives)
        writer.writerow([str(e.index), *(repr(float(v)) for v in e.values), *goals])
    atomic_write_text(path, buf.getvalue())
