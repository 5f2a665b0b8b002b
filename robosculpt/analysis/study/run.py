"""Design studies: search the DH parameters, the base and the task placement over several tasks, on an executor.

A study (:class:`~robosculpt.analysis.study.study.Study`) draws candidates
(:mod:`~robosculpt.analysis.study.search`), evaluates each in a worker
(:func:`~robosculpt.analysis.study.evaluate.evaluate`: design -> IK of every task -> collisions ->
metrics) through an :class:`~robosculpt.analysis.executor.Executor`, and appends each finished
evaluation to ``DIR/evaluations.csv`` (:mod:`~robosculpt.analysis.study.table`), so that a killed
study resumes without redoing any. The folder::

    study.toml          the study file as run (a resumed study must be the same text; its relative paths
                        are those of the original's folder)
    inputs.json         sha256 of the robot and of each task file (a resumed study must have the same)
    evaluations.csv     one row per evaluation, in index order once the study ends
    tasks.csv           each evaluation's outcome on each task (each anatomy of a cohort): which fail and why
    summary.json        the best feasible candidate, counts, time, executor, robot and version (several
                        objectives: "front", the indices of the Pareto front)
    front.csv           several objectives: the Pareto front's designs (:mod:`~robosculpt.analysis.study.pareto`)
    front/INDEX/        several objectives: dh.toml (a DH robot) and robot.urdf of each front design

The best design is the feasible candidate of lowest loss in the first objective (ties: the lower index).
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InvalidInput
from ...io import atomic_write_text
from ...model.provenance import package_version, software_versions
from ..executor import Executor
from .design import build_robot
from .evaluate import Evaluation, evaluate, loss, losses
from .folder import StudyFolder, check_replayed
from .pareto import pareto_front, write_front_table
from .search import candidate_count, make_search
from .study import Study

__all__ = ["StudyResult", "run_study", "best_of", "time_one_evaluation", "write_best_design", "write_front"]

#: ``on_evaluation(evaluation, best so far or None, done, total)``.
OnEvaluation = Callable[[Evaluation, Evaluation | None, int, int], None]


@dataclass(frozen=True)
class StudyResult:
    """A finished study: every evaluation by index, the best feasible one (or None), timings."""

    study: Study
    evaluations: tuple[Evaluation, ...]
    best: Evaluation | None
    resumed: int
    seconds: float
    executor: str

    @property
    def feasible(self) -> int:
        return sum(e.feasible for e in self.evaluations)

    def losses(self) -> np.ndarray:
        """The search's loss of each evaluation (:func:`~robosculpt.analysis.study.evaluate.loss`), (n,)."""
        return np.array([loss(self.study, e) for e in self.evaluations], dtype=float)

    @property
    def front(self) -> tuple[Evaluation, ...]:
        """The Pareto front of the feasible evaluations (:func:`~robosculpt.analysis.study.pareto.pareto_front`)."""
        return pareto_front(self.study, self.evaluations)


def best_of(study: Study, evaluations: Iterable[Evaluation]) -> Evaluation | None:
    """The feasible evaluation of lowest loss (ties: lower index), or None."""
    ok = [e for e in evaluations if e.feasible]
    return min(ok, key=lambda e: (loss(study, e), e.index)) if ok else None


def run_study(folder: StudyFolder, executor: Executor, on_evaluation: OnEvaluation | None = None) -> StudyResult:
    """Run (or finish) the study of ``folder`` on ``executor``; write its table and summary."""
    study = folder.study
    t0 = time.perf_counter()
    folder.start()
    done, resumed = folder.done, len(folder.done)
    total = candidate_count(study)
    best = best_of(study, done.values())
    search = make_search(study)
    drawn: set[int] = set()
    while batch := search.ask():
        for c in batch:
            drawn.add(c.index)
            if c.index in done:
                check_replayed(folder, c.index, c.values)
        todo = [c for c in batch if c.index not in done]
        for _, ev in executor.map_unordered(evaluate, [(study, c.index, c.values) for c in todo]):
            folder.tasks.append(ev)  # first: a candidate in the evaluations table has its task rows
            folder.table.append(ev)
            done[ev.index] = ev
            if ev.feasible and (best is None or (loss(study, ev), ev.index) < (loss(study, best), best.index)):
                best = ev
            if on_evaluation is not None:
                on_evaluation(ev, best, len(done), total)
        search.tell(batch, [losses(study, done[c.index]) for c in batch])
    extra = sorted(set(done) - drawn)
    if extra:
        raise InvalidInput("the table has candidates the study does not draw", field=str(folder.table.path), value=extra[:5])
    evaluations = tuple(done[i] for i in sorted(done))
    folder.tasks.rewrite(evaluations)
    folder.table.rewrite(evaluations)
    result = StudyResult(study, evaluations, best, resumed, time.perf_counter() - t0, executor.description)
    if len(study.objectives) > 1:
        write_front(study, result.front, folder.folder)
    atomic_write_text(folder.folder / "summary.json", json.dumps(_summary(result), indent=2))
    return result


def write_front(study: Study, front: Iterable[Evaluation], folder: str | Path) -> None:
    """``front.csv`` and ``front/INDEX/`` (:func:`write_best_design` of each front design) in ``folder``; the
    designs are written beside and then swapped in, so that a folder never holds half of a front."""
    folder = Path(folder)
    front = tuple(front)
    new, old = folder / "front.tmp", folder / "front"
    shutil.rmtree(new, ignore_errors=True)
    new.mkdir()
    for ev in front:
        write_best_design(study, ev, new / str(ev.index))
    shutil.rmtree(old, ignore_errors=True)
    new.rename(old)
    write_front_table(study, front, folder / "front.csv")


def _summary(result: StudyResult) -> dict[str, Any]:
    study, best = result.study, result.best
    robot = study.robot
    return {
        "study": study.source,
        "study_sha256": study.sha256,
        "robot_source": robot.source,
        "search": {"method": study.search.method, "budget": study.search.budget, "seed": study.search.seed},
        "objective": {"maximize" if study.objective.maximize else "minimize": study.objective.metric.name},
        "objectives": [{"maximize" if o.maximize else "minimize": o.metric.name} for o in study.objectives],
        "evaluations": len(result.evaluations),
        "feasible": result.feasible,
        "resumed": result.resumed,
        "seconds": result.seconds,
        "executor": result.executor,
        "robosculpt_version": package_version(),
        "software_versions": list(software_versions()),
        "best": None
        if best is None
        else {
            "index": best.index,
            "parameters": dict(zip(study.parameter_names, best.values, strict=True)),
            "metrics": {k: v if math.isfinite(v) else str(v) for k, v in best.metrics.items()},  # inf: "inf" (JSON has none)
        },
        **({"front": [e.index for e in result.front]} if len(study.objectives) > 1 else {}),
    }


def time_one_evaluation(study: Study) -> Evaluation:
    """Candidate 0 evaluated in this process (``--dry-run``'s timing)."""
    first = make_search(study).ask()[0]
    return evaluate((study, first.index, first.values))


def write_best_design(study: Study, best: Evaluation, folder: str | Path) -> list[Path]:
    """``dh.toml`` (when the study's robot is a DH table) and ``robot.urdf`` of the best design."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    urdf, table = build_robot(study, best.values)
    written = []
    if table is not None:
        table.save(folder / "dh.toml")
        written.append(folder / "dh.toml")
    atomic_write_text(folder / "robot.urdf", urdf)
    written.append(folder / "robot.urdf")
    return written
