"""Analyses over many configurations or runs (chapter 6, beyond 7.2): maps, grids, placement, collisions.

* :func:`sample_workspace` and :class:`Filter`: manipulability maps (6.3)-(6.6), by the numba
  engine or Pinocchio (:data:`ENGINES`, :func:`pick_engine`);
* :func:`grid_measure`: gridded measures (figure 6.3);
* :func:`compare_placements`, :func:`search_placements`: a task at several cavity poses;
* :class:`CollisionScene`, :func:`collision_report`: arm-head, arm-table and self distances
  (coal through Pinocchio);
* :func:`run_study`, :class:`StudyFolder`: design and placement studies over several tasks
  (issue 15) on an executor of :mod:`~robosculpt.analysis.executor` (in-process, processes, Dask).
"""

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
from .optimize import StudyFolder, StudyResult, run_study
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
from .workspace import (
    BLOCK,
    ENGINES,
    PRESETS,
    THESIS_FILTER,
    Filter,
    ManipulabilityMap,
    SamplingBox,
    pick_engine,
    sample_workspace,
    save_map,
)

__all__ = [
    "GROUPS",
    "CollisionReport",
    "CollisionScene",
    "GroupSummary",
    "PatientModel",
    "PATIENT_KEYS",
    "collision_report",
    "collision_violation",
    "distances_along",
    "Grid",
    "grid_measure",
    "TEST2_OFFSET",
    "CollisionCheck",
    "PlacementRun",
    "compare_placements",
    "placement_arrays",
    "run_placement",
    "search_placements",
    "thesis_placement_pair",
    "BLOCK",
    "ENGINES",
    "pick_engine",
    "PRESETS",
    "THESIS_FILTER",
    "Filter",
    "ManipulabilityMap",
    "SamplingBox",
    "sample_workspace",
    "save_map",
    "Executor",
    "SerialExecutor",
    "ProcessExecutor",
    "ThreadExecutor",
    "DaskExecutor",
    "open_executor",
    "StudyFolder",
    "StudyResult",
    "run_study",
]
