"""An export's output: never over an existing path without ``force``, never half-written.

Each format writes into a temporary folder beside the target (``.NAME.PID.*.tmp``), and only a complete
output is renamed to the target: a file (CSV) or a folder (the ROS 2 bag, the Slicer folder) alike. With
``force`` an existing target is first renamed into that temporary folder, then the new output takes its
place, and the old one is deleted with the temporary folder; on any error or interrupt the target is left as
it was (the old output put back if it had been moved).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .. import _signals
from ..errors import InvalidInput

__all__ = ["check_target", "staged_output"]


def check_target(path: str | os.PathLike[str], force: bool, field: str = "output") -> Path:
    """Check, before any work, that ``path`` may be written: its folder exists and is writable, and it does not
    exist unless ``force``.

    Raises:
        InvalidInput: the output exists (without ``force``), its folder is missing or not writable.
    """
    target = Path(path)
    if (target.exists() or target.is_symlink()) and not force:
        raise InvalidInput("the output exists (add `force` to replace it)", field=field, value=str(target), expected="a new path")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field=field, value=str(folder))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InvalidInput("the output folder is not writable", field=field, value=str(folder))
    return target


@contextlib.contextmanager
def staged_output(path: str | os.PathLike[str], force: bool, field: str = "output") -> Iterator[Path]:
    """Yield a path (not yet created) beside ``path`` to write the output to, file or folder; once the block
    ends without an error, it replaces ``path`` (module docstring).

    Raises:
        InvalidInput: as :func:`check_target`.
    """
    target = check_target(path, force, field)
    folder = target.parent if str(target.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=folder))
    try:
        staged = tmp / target.name
        yield staged
        _signals.check()  # a stop signal whose KeyboardInterrupt a library swallowed: nothing committed
        if not staged.exists():
            raise RuntimeError(f"the export wrote nothing to {staged}")  # a bug of the format's writer
        with _signals.deferred():
            old = tmp / ".replaced"
            moved = False
            if target.exists() or target.is_symlink():
                check_target(target, force, field)  # still allowed
                os.rename(target, old)
                moved = True
            try:
                os.rename(staged, target)
            except BaseException:
                if moved:
                    os.rename(old, target)
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
