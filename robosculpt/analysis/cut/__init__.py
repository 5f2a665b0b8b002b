"""What the burr really cuts (issue 23): the burr's ball and the shaft's capsule swept along a run's achieved tool
poses through a column (dexel) model of the bone around the cavity, judged against the cavity, the bone and the
critical structures."""

from __future__ import annotations

from .result import CutResult

__all__ = ["CutResult"]
