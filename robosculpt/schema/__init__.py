"""Result files: each kind declared once (:mod:`.kinds`), the checks that come from it (:mod:`.checks`), the names.

``from robosculpt import schema`` gives every array name (``schema.T``, ``schema.Q``, ...), the kinds
(``schema.RUN``, ...; each a :class:`~robosculpt.schema.declare.Kind`), :func:`validate` (on reading),
:func:`check_written` (on writing) and :func:`save` (checked, then written atomically).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .checks import FAILURE_ARRAYS, MAX_JOINT_VALUE, ResultKindError, check_written, validate
from .declare import DTYPES, Array, Kind
from .kinds import CUT, KINDS, MAP, PLACEMENT, RUN, TASK, TRAJECTORY, kind_of
from .names import *  # noqa: F403  (every array's name)
from .names import __all__ as _names

__all__ = [
    *_names,
    "Array",
    "Kind",
    "DTYPES",
    "KINDS",
    "TASK",
    "RUN",
    "MAP",
    "PLACEMENT",
    "TRAJECTORY",
    "CUT",
    "kind_of",
    "validate",
    "check_written",
    "save",
    "ResultKindError",
    "MAX_JOINT_VALUE",
    "FAILURE_ARRAYS",
]


def save(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray]) -> Path:
    """Write a result file (.npz, uncompressed, atomically) once :func:`check_written` found it as declared."""
    from ..io import save_npz

    check_written(arrays)
    return save_npz(path, arrays)
