"""A ``cut`` result file's arrays from a simulated cut and the run it simulated (``robosculpt simulate``, ``report``).

:meth:`CutResult.arrays <robosculpt.analysis.cut.CutResult.arrays>` holds what the simulation found; the file adds
what it needs to be read alone: the run file it simulated (``cut_source``, a name, never opened again), the task's
name, the layer of each sample, the cavity and critical meshes and the tool, and the robot's provenance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..errors import InvalidInput

if TYPE_CHECKING:
    from ..model.robot import Robot
    from .cut.result import CutResult

__all__ = ["cut_file_arrays", "sample_layers", "MESH_RUN_ARRAYS", "check_mesh_run"]

#: The arrays of a run that make it a mesh task's, which the simulation reads.
MESH_RUN_ARRAYS = (
    schema.CAVITY_VERTICES,
    schema.CAVITY_FACES,
    schema.CAVITY_FRAME,
    schema.TOOL_DIMS,
    schema.LAYER_HEIGHTS,
    schema.CAVITY_SKULL,
)
#: The run's arrays the cut file carries over as they are.
_CARRIED = (
    schema.TASK_NAME,
    schema.CAVITY_VERTICES,
    schema.CAVITY_FACES,
    schema.CAVITY_FRAME,
    schema.TOOL_DIMS,
    schema.CRITICAL_VERTICES,
    schema.CRITICAL_FACES,
    schema.CRITICAL_FACE_OWNER,
)


def check_mesh_run(run: Mapping[str, Any], source: str = "file") -> None:
    """Refuse a run that is not a mesh task's (a cone task's, a bare trajectory), naming the first array it lacks.

    Raises:
        InvalidInput: ``<source>: <array>``.
    """
    missing = [k for k in MESH_RUN_ARRAYS if k not in run]
    if missing:
        raise InvalidInput(
            "not a mesh task's run: only a mesh cavity's cut can be simulated (the file lacks its arrays)",
            field=f"{source}: {missing[0]}",
            value=missing,
            expected="a run of a mesh task, e.g. robosculpt ik mastoid -o RUN.npz",
        )


def sample_layers(run: Mapping[str, Any]) -> np.ndarray:
    """The layer each of the run's samples tracked: the task sample of the same index (a thesis run), or the
    nearest to the constrained run's path time; zeros when the run records no layers."""
    n = len(run[schema.T])
    if schema.LAYER not in run:
        return np.zeros(n, dtype=np.int64)
    layer = np.asarray(run[schema.LAYER], dtype=np.int64)
    m = len(layer)
    if schema.PATH_TIME in run and schema.TASK_T in run:
        at = np.rint(np.interp(np.asarray(run[schema.PATH_TIME], dtype=float), run[schema.TASK_T], np.arange(m)))
        return layer[np.clip(at, 0, m - 1).astype(np.int64)]
    return layer[np.clip(np.arange(n), 0, m - 1)]


def cut_file_arrays(result: CutResult, run: Mapping[str, Any], source: str, robot: Robot | None = None) -> dict[str, np.ndarray]:
    """The ``cut`` file of ``result``, the simulation of ``run`` (the arrays of the run file ``source``).

    Args:
        result: The simulated cut.
        run: The run's arrays.
        source: The run file's name, recorded as ``cut_source``.
        robot: The robot the run was simulated with: its provenance is recorded (None: none).
    """
    from ..model.provenance import RobotRecord

    arrays = result.arrays()
    arrays[schema.CUT_SOURCE] = np.array(str(source))
    arrays.update({k: np.asarray(run[k]) for k in _CARRIED if k in run})
    arrays[schema.LAYER] = sample_layers(run)[: len(result.t)]
    record = RobotRecord.of(robot) if robot is not None else None
    if record is not None:
        arrays.update(record.arrays())
    return arrays
