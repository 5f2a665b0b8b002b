"""A study's output folder (``DIR``): checked before any work, new or resumed with the same study, robot and tasks.

The folder::

    study.toml          the study file as run (a resumed study must be the same text; its relative paths
                        are those of the original's folder)
    inputs.json         sha256 of the robot and of each task file (a resumed study must have the same)
    evaluations.csv     one row per evaluation (:mod:`~robosculpt.analysis.study.table`)
    tasks.csv           each evaluation's outcome on each task (:mod:`~robosculpt.analysis.study.task_table`)
    summary.json        written by :func:`~robosculpt.analysis.study.run.run_study`
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ..._validate import MAX_TOML_BYTES, read_text
from ...errors import InvalidInput
from ...io import atomic_write_text
from .evaluate import Evaluation
from .study import Study
from .table import EvaluationTable
from .task_table import TaskTable

__all__ = ["StudyFolder", "check_replayed"]


class StudyFolder:
    """A study's output folder, checked before any work: new, or resumed with the same study.

    Raises:
        InvalidInput: the folder holds another study's table, or a table without ``resume``; names the argument
            (``folder`` or ``resume``): the CLI names its flag.
    """

    def __init__(self, folder: str | Path, study: Study, resume: bool = False) -> None:
        self.folder = Path(folder)
        self.study = study
        self.table = EvaluationTable(self.folder / "evaluations.csv", study)
        self.tasks = TaskTable(self.folder / "tasks.csv", study)
        self.done: dict[int, Evaluation] = {}
        copy = self.folder / "study.toml"
        if resume:
            if not self.table.path.is_file() or not copy.is_file() or not self.tasks.path.is_file():
                raise InvalidInput("nothing to resume", field="resume", value=str(self.folder), expected="a study folder")
            if read_text(copy, "resume", MAX_TOML_BYTES, "study copy") != study.text:
                raise InvalidInput(
                    "the folder holds another study (its study.toml differs)",
                    field="resume",
                    value=str(self.folder),
                    expected=f"the study of {copy}",
                )
            before = _recorded_inputs(self.folder / "inputs.json")
            now = study.inputs()
            changed = [k for k, v in now.items() if before.get(k) != v] + [k for k in before if k not in now]
            if changed:
                raise InvalidInput(
                    f"the study's {changed[0]} changed since its evaluations were made",
                    field="resume",
                    value=str(self.folder),
                    expected="the same robot and task files (or a new folder)",
                )
            done = self.table.read()
            outcomes = self.tasks.read(done)
            self.done = {i: dataclasses.replace(ev, outcomes=outcomes.get(i, ())) for i, ev in done.items()}
        elif self.table.path.exists():
            raise InvalidInput(
                "the folder already holds a study", field="folder", value=str(self.folder), expected="`resume` or a new folder"
            )
        self.resume = resume

    def start(self) -> None:
        """Create the folder, the study's copy and (new study) the empty table."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if not self.resume:
            atomic_write_text(self.folder / "study.toml", self.study.text)
            atomic_write_text(self.folder / "inputs.json", json.dumps(self.study.inputs(), indent=1) + "\n")
            self.table.create()
            self.tasks.create()


def _recorded_inputs(path: Path) -> dict[str, str]:
    """The sha256 of the robot and task files a study folder's evaluations were made with (``inputs.json``).

    Raises:
        InvalidInput: the file is missing (then nothing tells whether a task file changed: resuming would mix
            two versions of a task), not UTF-8, not JSON, or not an object of texts.
    """
    if not path.is_file():
        raise InvalidInput(
            "the folder has no inputs.json: it cannot be told whether the robot or a task file changed",
            field="resume",
            value=str(path),
            expected="the inputs.json the study wrote (or a new folder)",
        )
    text = read_text(path, "resume", MAX_TOML_BYTES, "inputs.json")
    try:
        recorded = json.loads(text)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError; deep nesting recurses
        raise InvalidInput(f"inputs.json is not valid JSON: {str(exc)[:80]}", field="resume", value=str(path)) from None
    if not isinstance(recorded, dict) or not all(isinstance(v, str) for v in recorded.values()):
        raise InvalidInput("inputs.json is not this study's record", field="resume", value=str(path), expected="names -> sha256")
    out: dict[str, str] = recorded
    return out


def check_replayed(folder: StudyFolder, index: int, values: tuple[float, ...]) -> None:
    recorded = folder.done[index].values
    if recorded != values:
        raise InvalidInput(
            "the table's candidate differs from the one the study draws (was it written by another version?)",
            field=f"{folder.table.path}: index {index}",
            value=list(recorded),
            expected=str(list(values)),
        )
