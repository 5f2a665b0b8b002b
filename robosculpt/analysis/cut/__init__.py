"""What the burr really cuts (issue 23): the burr's ball and the shaft's capsule swept along a run's achieved tool
poses through a column (dexel) model of the bone around the cavity, judged against the cavity, the bone and the
critical structures.

Modules: :mod:`.scene` (the cut's geometry read from a mesh task's arrays), :mod:`.simulate` (``simulate_run``,
``simulate_cut``, ``achieved_poses``), :mod:`.columns` (the column model), :mod:`.measures` (the measures on exact
geometry and on a coarser grid), :mod:`.result` (the ``cut`` result). Only the result is imported here: the simulation
brings numba.
"""

from __future__ import annotations

from .result import CutResult

__all__ = ["CutResult"]
