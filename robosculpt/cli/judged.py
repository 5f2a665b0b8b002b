"""The patient a saved result is judged against by ``collisions``: the one the user names, never only the record.

A run file records the patient it was checked against (``patient_*``), but a record proves nothing about
the patient the user means: it is compared with the patient placed from ``--task FILE_OR_PRESET`` (or,
without it, the default ``[patient]`` at the recorded cavity), and a record that differs is refused unless
``--override-robot``, like the robot (:func:`robosculpt.cli._common.robot_for_result`).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .. import schema
from ..errors import InvalidInput
from ._common import load_task_spec

if TYPE_CHECKING:
    from ..task.patient import PatientModel

__all__ = ["JudgedPatient", "patient_for_result"]


@dataclass(frozen=True)
class JudgedPatient:
    """The patient a result is judged against, or None with the reason it is not checked.

    Attributes:
        model: The patient placed, or None.
        origin: Where it comes from (printed), or why there is none.
        overridden: A recorded patient differed and ``--override-robot`` judged the file with this one.
    """

    model: PatientModel | None
    origin: str
    overridden: bool = False


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if getattr(args, "margin", None) is not None:
        out["margin"] = args.margin
    if getattr(args, "table", False):
        out["table"] = True
    return out


def patient_for_result(args: argparse.Namespace, data: Mapping[str, Any], source: str) -> JudgedPatient:
    """The patient of ``--task`` (or the default ``[patient]`` at the file's cavity), checked against the record.

    Raises:
        InvalidInput: the recorded patient or cavity differs from the one named (unless ``--override-robot``).
    """
    import numpy as np

    from ..task.cone.cavity import Cone
    from ..task.patient import PatientModel

    override = bool(getattr(args, "override_robot", False))
    has_cone = all(k in data for k in schema.CONE)
    task = getattr(args, "task", None)
    if task is not None:
        spec = load_task_spec(task)
        cone, base, origin = spec.cone, dict(spec.patient), f"{spec.name}'s [patient] (--task {task})"
        if has_cone and not override:
            recorded_cone = Cone.from_arrays(data, source)
            for name, mine, theirs in zip(schema.CONE, cone.arrays().values(), recorded_cone.arrays().values(), strict=True):
                if not np.allclose(mine, theirs, rtol=0.0, atol=1e-9):
                    raise InvalidInput(
                        f"the file's cavity is not the one of --task {task} (add --override-robot to judge it anyway)",
                        field=f"{source}: {name}",
                        value=np.round(np.asarray(theirs, dtype=float), 6).tolist(),
                        expected=np.round(np.asarray(mine, dtype=float), 6).tolist(),
                    )
    elif has_cone and schema.PATIENT_HEAD_VERTICES in data:  # a mesh head: the record is the only copy the file names
        recorded_head = PatientModel.from_arrays(data, source)
        sha = str(data.get(schema.PATIENT_HEAD_SHA256, ""))[:12]
        origin = f"the mesh head the file records ({len(data[schema.PATIENT_HEAD_FACES])} triangles, sha256 {sha or '-'})"
        extra = _overrides(args)
        if recorded_head is not None and extra:
            from dataclasses import replace

            recorded_head = replace(recorded_head, margin=float(extra.get("margin", recorded_head.margin)))
            if extra.get("table") and recorded_head.table_centre is None:
                raise InvalidInput(
                    "a recorded mesh head has no table to add: name its task", field="--table", expected="--task FILE_OR_PRESET"
                )
        return JudgedPatient(recorded_head, origin)
    elif has_cone:
        cone, base, origin = Cone.from_arrays(data, source), {}, "the default [patient] at the recorded cavity"
    else:
        return JudgedPatient(None, "the file records no cavity: --task FILE_OR_PRESET places a task's patient")
    named = PatientModel.for_cone(cone, base)
    recorded = PatientModel.from_arrays(data, source)
    overridden = False
    if recorded is not None:
        diff = recorded.first_difference(named)
        if diff is not None and not override:
            hint = "" if task is not None else "name its task with --task FILE_OR_PRESET, or "
            raise InvalidInput(
                f"the recorded patient is not the one the file is judged against ({origin}): {hint}add --override-robot "
                "to judge it with that one",
                field=f"{source}: {diff[0]}",
                value=diff[1],
                expected=diff[2],
            )
        overridden = diff is not None
    extra = _overrides(args)
    model = PatientModel.for_cone(cone, {**base, **extra}) if extra else named
    return JudgedPatient(model, origin, overridden)
