"""Analyses over many configurations or runs (chapter 6, beyond 7.2): maps, grids, placement, collisions.

* :func:`sample_workspace` and :class:`Filter`: manipulability maps (6.3)-(6.6), by the numba
  engine or Pinocchio (:data:`ENGINES`, :func:`pick_engine`);
* :func:`grid_measure`: gridded measures (figure 6.3);
* :func:`compare_placements`, :func:`search_placements`: a task at several cavity poses;
* :class:`CollisionScene`, :func:`collision_report`: arm-head, arm-table and self distances
  (coal through Pinocchio);
* :func:`run_study`, :class:`StudyFolder`, :class:`Study`: design and placement studies over several tasks
  (issue 15) on an executor of :mod:`~robosculpt.analysis.executor` (in-process, processes, Dask); the
  subpackage :mod:`~robosculpt.analysis.study`.

Each name is imported on first use (:mod:`robosculpt._lazy`).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from ..task.patient import PATIENT_KEYS, PatientModel
    from .collisions import (
        GROUPS,
        CollisionReport,
        CollisionScene,
        GroupSummary,
        collision_report,
        collision_violation,
        distances_along,
    )
    from .executor import DaskExecutor, Executor, ProcessExecutor, SerialExecutor, ThreadExecutor, open_executor
    from .grid import Grid, grid_measure
    from .placement import (
        TEST2_OFFSET,
        CollisionCheck,
        PlacementRun,
        compare_placements,
        placement_arrays,
        run_placement,
        search_placements,
        thesis_placement_pair,
    )
    from .sampling import PRESETS, THESIS_FILTER, Filter, SamplingBox
    from .study import Study, StudyFolder, StudyResult, run_study
    from .workspace import (
        BLOCK,
        ENGINES,
        ManipulabilityMap,
        pick_engine,
        sample_workspace,
        save_map,
    )

#: Each name and the module that defines it, imported on first use.
_EXPORTS = {
    "GROUPS": ".collisions",
    "CollisionReport": ".collisions",
    "CollisionScene": ".collisions",
    "GroupSummary": ".collisions",
    "PatientModel": "..task.patient",
    "PATIENT_KEYS": "..task.patient",
    "collision_report": ".collisions",
    "collision_violation": ".collisions",
    "distances_along": ".collisions",
    "Grid": ".grid",
    "grid_measure": ".grid",
    "TEST2_OFFSET": ".placement",
    "CollisionCheck": ".placement",
    "PlacementRun": ".placement",
    "compare_placements": ".placement",
    "placement_arrays": ".placement",
    "run_placement": ".placement",
    "search_placements": ".placement",
    "thesis_placement_pair": ".placement",
    "BLOCK": ".workspace",
    "ENGINES": ".workspace",
    "pick_engine": ".workspace",
    "PRESETS": ".sampling",
    "THESIS_FILTER": ".sampling",
    "Filter": ".sampling",
    "ManipulabilityMap": ".workspace",
    "SamplingBox": ".sampling",
    "sample_workspace": ".workspace",
    "save_map": ".workspace",
    "Executor": ".executor",
    "SerialExecutor": ".executor",
    "ProcessExecutor": ".executor",
    "ThreadExecutor": ".executor",
    "DaskExecutor": ".executor",
    "open_executor": ".executor",
    "Study": ".study.study",
    "StudyFolder": ".study.folder",
    "StudyResult": ".study.run",
    "run_study": ".study.run",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
