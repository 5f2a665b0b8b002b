"""The study's tasks (``[[task]]``, ``[[cohort]]``'s anatomies): each task file's document, rate, ``[ik]`` keys, stride."""

from __future__ import annotations

import glob
import re
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..._resources import preset_path
from ..._tables import parse
from ..._validate import MAX_TOML_BYTES, parse_toml, read_text
from ...errors import InvalidInput
from ...ik.table import IK_KEYS
from ...task.arrays import AnyTaskSpec
from ...task.files import spec_from_dict
from .file import CohortKeys, TaskKeys, study_path

#: Task specs read in this process, most recent last (:meth:`StudyTask.spec`).
SPEC_CACHE_SIZE = 32
_SPECS: OrderedDict[str, AnyTaskSpec] = OrderedDict()

__all__ = ["StudyTask", "study_task", "cohort_tasks", "MAX_COHORT"]


@dataclass(frozen=True)
class StudyTask:
    """One task of the study: its file's document, rate (Hz), ``[ik]`` overrides, collision stride."""

    label: str
    doc: dict[str, Any]
    name: str
    rate: float | None
    ik: dict[str, Any]
    stride: int
    base: Path | None = None  # the task file's folder: a mesh cavity's files are relative to it
    anatomy: bool = False  # one of a [[cohort]]'s anatomies (judged on its own, counted in feasible_fraction)

    def spec(self) -> AnyTaskSpec:
        """The task as the study runs it (before the cavity parameters move it).

        Read once per process (the last :data:`SPEC_CACHE_SIZE`): a worker evaluates every candidate on the same
        tasks, and a segmentation's task re-meshes its images when read. The spec is frozen; a candidate's
        parameters make new specs from it (``with_cone``, ...), never change it.
        """
        import json

        key = json.dumps([self.doc, self.name, str(self.base), self.rate, self.ik], sort_keys=True, default=str)
        spec = _SPECS.pop(key, None)
        if spec is None:
            spec = spec_from_dict(self.doc, self.name, base=self.base)
            if self.rate is not None:
                spec = spec.with_rate(self.rate)
            spec = spec.with_ik({**spec.ik, **self.ik})
        _SPECS[key] = spec
        while len(_SPECS) > SPEC_CACHE_SIZE:
            _SPECS.popitem(last=False)
        return spec


def study_task(i: int, row: dict[str, Any], folder: Path, *, where: str = "", anatomy: bool = False) -> StudyTask:
    """Row ``i`` of ``[[task]]``: its keys parsed (the ``[ik]`` ones kept aside), its task file read, its IK checked.

    Args:
        i: The row's index.
        row: Its keys, as read.
        folder: The study file's folder (relative file names are relative to it).
        where: The row's name in messages (default ``task[i]``); ``anatomy``: a cohort's anatomy.

    Raises:
        InvalidInput: an unknown or malformed key, a task file that does not load, or ``[ik]`` settings the
            task's run would refuse (named ``task[i].KEY``).
    """
    where = where or f"task[{i}]"
    ik = {k: v for k, v in row.items() if k in IK_KEYS}
    try:
        keys = parse(TaskKeys, {k: v for k, v in row.items() if k not in IK_KEYS}, where=where)
    except InvalidInput as exc:
        if exc.message != "unknown key":
            raise
        raise InvalidInput(
            exc.message, field=exc.field, expected=f"{exc.expected} or an [ik] key ({', '.join(sorted(IK_KEYS))})"
        ) from None
    path = preset_path(study_path(keys.file, f"{where}.file", folder))
    text = read_text(path, f"{where}.file", MAX_TOML_BYTES, "task file")
    doc = parse_toml(text, f"{where}.file {path}")
    label = keys.name if keys.name is not None else path.stem
    if not re.fullmatch(r"[\w.-]{1,64}", label):
        raise InvalidInput("must be a short name", field=f"{where}.name", value=label, expected="letters, digits, _ . -")
    task = StudyTask(label, doc, path.stem, keys.rate, ik, keys.stride, path.resolve().parent, anatomy)
    try:
        _check_ik(task.spec())
    except InvalidInput as exc:
        key = (exc.field or "").removeprefix("ik.")  # a [task] row takes the [ik] keys themselves
        raise InvalidInput(exc.message, field=f"{where}.{key}", value=exc.value, expected=exc.expected) from exc
    return task


#: Most anatomies of one study (a cohort of 10^4 patients is a registry, not a study).
MAX_COHORT = 10_000


def cohort_tasks(i: int, row: dict[str, Any], folder: Path) -> tuple[StudyTask, ...]:
    """Row ``i`` of ``[[cohort]]``: one task a matching file, in name order, each an anatomy.

    Raises:
        InvalidInput: an unknown key, a glob that matches no file or more than :data:`MAX_COHORT`, or a task file
            that does not load (named ``cohort[i] FILE``).
    """
    where = f"cohort[{i}]"
    ik = {k: v for k, v in row.items() if k in IK_KEYS}
    keys = parse(CohortKeys, {k: v for k, v in row.items() if k not in IK_KEYS}, where=where)
    pattern = keys.files if Path(keys.files).is_absolute() else str(folder / keys.files)
    matches = sorted(p for p in glob.glob(pattern, recursive=True) if Path(p).is_file())
    if not matches:
        raise InvalidInput(
            "matches no file", field=f"{where}.files", value=keys.files, expected=f"task files (relative to {folder})"
        )
    if len(matches) > MAX_COHORT:
        raise InvalidInput("too many anatomies", field=f"{where}.files", value=len(matches), expected=f"at most {MAX_COHORT}")
    base = {"rate": keys.rate, "stride": keys.stride, **ik}
    base = {k: v for k, v in base.items() if v is not None}
    return tuple(study_task(i, {"file": m, **base}, folder, where=f"{where} {Path(m).name}", anatomy=True) for m in matches)


def _check_ik(spec: AnyTaskSpec) -> None:
    """The task's IK settings, as :func:`robosculpt.ik.run_spec` will read them."""
    from ...ik.qp import ConstrainedSettings, check_formulation
    from ...ik.settings import check_integrator, gains_from_task

    formulation = check_formulation(spec.ik.get("formulation", "augmented"))
    gains_from_task(spec)
    if formulation == "constrained":
        ConstrainedSettings.from_table(spec.ik)
        if spec.ik.get("integrator", "thesis") != "thesis":
            raise InvalidInput(
                "the constrained formulation steps q += qdot dt itself",
                field="integrator",
                value=spec.ik.get("integrator"),
                expected="none",
            )
    else:
        check_integrator(spec.ik.get("integrator", "thesis"))
