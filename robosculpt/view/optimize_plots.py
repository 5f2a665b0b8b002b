"""The figures of a design study (``DIR/figures/``): convergence, each parameter against the objective,
the feasible/infeasible map of the two most influential parameters, and (several objectives) the Pareto
front: every feasible design grey, the front's highlighted, in the first two objectives (more: a panel a pair).

A parameter's influence is the absolute Spearman rank correlation between its values and the
search's loss (:meth:`robosculpt.analysis.study.run.StudyResult.losses`: the objective for feasible
candidates, then the constraint violation, then the failures), so it counts for both the
objective and feasibility.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .figure_base import pyplot, save

if TYPE_CHECKING:
    from ..analysis.study.run import StudyResult

__all__ = ["plot_study", "influence", "STUDY_FIGURES"]

#: Stem -> caption of each study figure.
STUDY_FIGURES = {
    "convergence": "objective of each evaluation (dots: feasible; crosses: infeasible, at the axis) and the best feasible so far",
    "parameters": "each parameter against the objective (feasible candidates)",
    "feasibility": "feasible / infeasible / failed candidates over the two most influential parameters",
    "front": "several objectives: the feasible designs (grey) and their Pareto front (highlighted), a panel a pair of objectives",
}


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    return r


def influence(result: StudyResult) -> np.ndarray:
    """|Spearman correlation| of each parameter with the loss (0 for a constant column), (d,)."""
    values = np.array([e.values for e in result.evaluations], dtype=float).reshape(len(result.evaluations), -1)
    losses = result.losses()
    if len(losses) < 3:
        return np.zeros(values.shape[1])
    rl = _ranks(losses) - 0.5 * (len(losses) - 1)
    out = []
    for k in range(values.shape[1]):
        rv = _ranks(values[:, k]) - 0.5 * (len(losses) - 1)
        den = float(np.sqrt((rv**2).sum() * (rl**2).sum()))
        out.append(abs(float((rv * rl).sum())) / den if den > 0 else 0.0)
    return np.array(out)


def _objective(result: StudyResult) -> tuple[np.ndarray, np.ndarray, str]:
    name = result.study.objective.metric.name
    value = np.array([e.metrics.get(name, np.nan) for e in result.evaluations])
    ok = np.array([e.feasible for e in result.evaluations])
    return value, ok, name


def _convergence(result: StudyResult) -> object:
    plt = pyplot()
    value, ok, name = _objective(result)
    index = np.array([e.index for e in result.evaluations])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(index[ok], value[ok], ".", color="C0", label="feasible")
    bad = ~ok & np.isfinite(value)
    if bad.any():
        ax.plot(index[bad], value[bad], "x", color="C3", alpha=0.6, label="infeasible")
    if ok.any():
        best = np.full(len(index), np.nan)
        sign = 1.0 if result.study.objective.maximize else -1.0
        running = -np.inf
        for k in range(len(index)):
            if ok[k]:
                running = max(running, sign * value[k])
            best[k] = sign * running if np.isfinite(running) else np.nan
        ax.step(index, best, where="post", color="k", label="best feasible so far")
    ax.set_xlabel("evaluation (candidate index)")
    ax.set_ylabel(name)
    ax.set_title(f"{result.study.name}: convergence ({result.study.search.method})")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def _parameters(result: StudyResult) -> object:
    plt = pyplot()
    value, ok, name = _objective(result)
    params = result.study.parameters
    values = np.array([e.values for e in result.evaluations], dtype=float).reshape(len(result.evaluations), -1)
    fig, axes = plt.subplots(1, len(params), figsize=(3.6 * len(params), 3.4), squeeze=False)
    for k, (ax, p) in enumerate(zip(axes[0], params, strict=True)):
        ax.plot(values[ok, k], value[ok], ".", color="C0")
        ax.set_xlabel(p.name)
        ax.set_xlim(p.lower, p.upper)
        if k == 0:
            ax.set_ylabel(name)
    fig.suptitle(f"{result.study.name}: parameters against {name}")
    fig.tight_layout()
    return fig


def _feasibility(result: StudyResult) -> object:
    plt = pyplot()
    params = result.study.parameters
    values = np.array([e.values for e in result.evaluations], dtype=float).reshape(len(result.evaluations), -1)
    order = np.argsort(-influence(result), kind="stable")
    i, j = (int(order[0]), int(order[1])) if len(params) > 1 else (0, 0)
    status = np.array([e.status for e in result.evaluations])
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for s, style, label in (("ok", "o", "feasible"), ("infeasible", "x", "infeasible"), ("failed", "s", "failed")):
        sel = status == s
        if sel.any():
            y = values[sel, j] if len(params) > 1 else np.zeros(int(sel.sum()))
            ax.plot(values[sel, i], y, style, label=label, alpha=0.7, mfc="none" if s != "infeasible" else None)
    if result.best is not None:
        b = result.best.values
        ax.plot(b[i], b[j] if len(params) > 1 else 0.0, "*", color="k", ms=14, label="best")
    ax.set_xlabel(params[i].name)
    ax.set_ylabel(params[j].name if len(params) > 1 else "")
    ax.set_title(f"{result.study.name}: feasibility")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def _front(result: StudyResult) -> object:
    plt = pyplot()
    goals = result.study.objectives
    ok = [e for e in result.evaluations if e.feasible]
    front = result.front
    pairs = [(0, 1)] if len(goals) == 2 else [(i, j) for i in range(len(goals)) for j in range(i + 1, len(goals))]
    cols = min(3, len(pairs))
    rows = -(-len(pairs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.0 * rows), squeeze=False)
    for ax in axes.flat[len(pairs) :]:
        ax.set_visible(False)
    for ax, (i, j) in zip(axes.flat, pairs, strict=False):
        xi, xj = goals[i].metric.name, goals[j].metric.name
        ax.plot([e.metrics[xi] for e in ok], [e.metrics[xj] for e in ok], ".", color="0.7", label="feasible")
        pts = sorted((e.metrics[xi], e.metrics[xj]) for e in front)
        style = "o-" if len(goals) == 2 else "o"  # two objectives: the front is a monotone staircase, joined
        ax.plot([p[0] for p in pts], [p[1] for p in pts], style, color="C3", mfc="none", label=f"Pareto front ({len(front)})")
        ax.set_xlabel(f"{xi} ({'max' if goals[i].maximize else 'min'})")
        ax.set_ylabel(f"{xj} ({'max' if goals[j].maximize else 'min'})")
        ax.locator_params(nbins=5)
        ax.ticklabel_format(style="sci", scilimits=(-2, 3))  # mu1 ~ 1e-4: an axis multiplier, not 10-digit ticks
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{result.study.name}: Pareto front ({len(front)} of {len(ok)} feasible, {result.study.search.method})")
    fig.tight_layout()
    return fig


def plot_study(result: StudyResult, folder: str | os.PathLike[str]) -> list[Path]:
    """Write the study figures (PNG + PDF) into ``folder`` (created); return the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out: list[Path] = []
    if not result.evaluations:
        return out
    for stem, make in (("convergence", _convergence), ("parameters", _parameters), ("feasibility", _feasibility)):
        out += save(make(result), folder, stem)  # type: ignore[arg-type]
    if len(result.study.objectives) > 1:
        out += save(_front(result), folder, "front")  # type: ignore[arg-type]
    return out
