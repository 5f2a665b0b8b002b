"""Design studies: search the DH parameters, the base and the task placement over several tasks, on an executor.

A study (:class:`~robosculpt.analysis.study_file.Study`) draws candidates
(:mod:`~robosculpt.analysis.study_search`), evaluates each in a worker
(:func:`~robosculpt.analysis.study_eval.evaluate`: design -> IK of every task -> collisions ->
metrics) through an :class:`~robosculpt.analysis.executor.Executor`, and appends each finished
evaluation to ``DIR/evaluations.csv`` (:mod:`~robosculpt.analysis.study_table`), so that a killed
study resumes without redoing any. The folder::

    study.toml          the study file as run (a resumed study must be the same text; its relative paths
                        are those of the original's folder)
    inputs.json         sha256 of the robot and of each task file (a resumed study must have the same)
    evaluations.csv     one row per evaluation, in index order once the study ends
    summary.json        the best feasible candidate, counts, time, executor, robot and version

The best design is the feasible candidate of lowest loss (ties: the lower index).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import MAX_TOML_BYTES, read_text
from ..errors import InvalidInput
from ..io import atomic_write_text
from ..model.provenance import package_version, software_versions
from .executor import Executor
from .study_design import build_design
from .study_eval import Evaluation, evaluate, loss
from .study_file import Study
from .study_search import candidate_count, make_search
from .study_table import EvaluationTable

__all__ = ["StudyFolder", "StudyResult", "run_study", "best_of", "time_one_evaluation", "write_best_design"]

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
        """The search's loss of each evaluation (:func:`~robosculpt.analysis.study_eval.loss`), (n,)."""
        return np.array([loss(self.study, e) for e in self.evaluations], dtype=float)


def best_of(study: Study, evaluations: Any) -> Evaluation | None:
    """The feasible evaluation of lowest loss (ties: lower index), or None."""
    ok = [e for e in evaluations if e.feasible]
    return min(ok, key=lambda e: (loss(study, e), e.index)) if ok else None


class StudyFolder:
    """A study's output folder, checked before any work: new, or resumed with the same study.

    Raises:
        InvalidInput: the folder holds another study's table, or a table without ``--resume``.
    """

    def __init__(self, folder: str | Path, study: Study, resume: bool = False) -> None:
        self.folder = Path(folder)
        self.study = study
        self.table = EvaluationTable(self.folder / "evaluations.csv", study)
        self.done: dict[int, Evaluation] = {}
        copy = self.folder / "study.toml"
        if resume:
            if not self.table.path.is_file() or not copy.is_file():
                raise InvalidInput("nothing to resume", field="--resume", value=str(self.folder), expected="a study folder")
            if read_text(copy, "--resume", MAX_TOML_BYTES, "study copy") != study.text:
                raise InvalidInput(
                    "the folder holds another study (its study.toml differs)",
                    field="--resume",
                    value=str(self.folder),
                    expected=f"the study of {copy}",
                )
            before = _recorded_inputs(self.folder / "inputs.json")
            changed = [k for k, v in study.inputs().items() if before.get(k) != v]
            if changed:
                raise InvalidInput(
                    f"the study's {changed[0]} changed since its evaluations were made",
                    field="--resume",
                    value=str(self.folder),
                    expected="the same robot and task files (or a new folder)",
                )
            self.done = self.table.read()
        elif self.table.path.exists():
            raise InvalidInput(
                "the folder already holds a study", field="--output", value=str(self.folder), expected="--resume or a new folder"
            )
        self.resume = resume

    def start(self) -> None:
        """Create the folder, the study's copy and (new study) the empty table."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if not self.resume:
            import json

            atomic_write_text(self.folder / "study.toml", self.study.text)
            atomic_write_text(self.folder / "inputs.json", json.dumps(self.study.inputs(), indent=1) + "\n")
            self.table.create()


def _recorded_inputs(path: Path) -> dict[str, Any]:
    """The sha256 of the robot and task files a study folder's evaluations were made with (``inputs.json``).

    Raises:
        InvalidInput: the file is missing (then nothing tells whether a task file changed: resuming would mix
            two versions of a task), not UTF-8, not JSON, or not an object of texts.
    """
    if not path.is_file():
        raise InvalidInput(
            "the folder has no inputs.json: it cannot be told whether the robot or a task file changed",
            field="--resume",
            value=str(path),
            expected="the inputs.json the study wrote (or a new folder)",
        )
    text = read_text(path, "--resume", MAX_TOML_BYTES, "inputs.json")
    try:
        recorded = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError; deep nesting recurses
        raise InvalidInput(f"inputs.json is not valid JSON: {str(exc)[:80]}", field="--resume", value=str(path)) from None
    if not isinstance(recorded, dict) or not all(isinstance(v, str) for v in recorded.values()):
        raise InvalidInput(
            "inputs.json is not this study's record", field="--resume", value=str(path), expected="names -> sha256"
        )
    return recorded


def _check_replayed(folder: StudyFolder, index: int, values: tuple[float, ...]) -> None:
    recorded = folder.done[index].values
    if recorded != values:
        raise InvalidInput(
            "the table's candidate differs from the one the study draws (was it written by another version?)",
            field=f"{folder.table.path}: index {index}",
            value=list(recorded),
            expected=str(list(values)),
        )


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
                _check_replayed(folder, c.index, c.values)
        todo = [c for c in batch if c.index not in done]
        for _, ev in executor.map_unordered(evaluate, [(study, c.index, c.values) for c in todo]):
            folder.table.append(ev)
            done[ev.index] = ev
            if ev.feasible and (best is None or (loss(study, ev), ev.index) < (loss(study, best), best.index)):
                best = ev
            if on_evaluation is not None:
                on_evaluation(ev, best, len(done), total)
        search.tell(batch, [loss(study, done[c.index]) for c in batch])
    extra = sorted(set(done) - drawn)
    if extra:
        raise InvalidInput("the table has candidates the study does not draw", field=str(folder.table.path), value=extra[:5])
    evaluations = tuple(done[i] for i in sorted(done))
    folder.table.rewrite(evaluations)
    result = StudyResult(study, evaluations, best, resumed, time.perf_counter() - t0, executor.description)
    atomic_write_text(folder.folder / "summary.json", json.dumps(_summary(result), indent=2))
    return result


def _summary(result: StudyResult) -> dict[str, Any]:
    study, best = result.study, result.best
    robot = study.robot
    return {
        "study": study.source,
        "study_sha256": study.sha256,
        "robot_source": robot.source,
        "search": {"method": study.search.method, "budget": study.search.budget, "seed": study.search.seed},
        "objective": {"maximize" if study.objective.maximize else "minimize": study.objective.metric.name},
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
    }


def time_one_evaluation(study: Study) -> Evaluation:
    """Candidate 0 evaluated in this process (``--dry-run``'s timing)."""
    first = make_search(study).ask()[0]
    return evaluate((study, first.index, first.values))


def write_best_design(study: Study, best: Evaluation, folder: str | Path) -> list[Path]:
    """``dh.toml`` (when the study's robot is a DH table) and ``robot.urdf`` of the best design."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    design = build_design(study, best.values)
    written = []
    if design.table is not None:
        design.table.save(folder / "dh.toml")
        written.append(folder / "dh.toml")
    atomic_write_text(folder / "robot.urdf", design.urdf)
    written.append(folder / "robot.urdf")
    return written
