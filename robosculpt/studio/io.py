"""The studio's boundary with its page: where the saves go, and callbacks that never raise.

:class:`SaveFolder` decides what a file name typed in the page means. The studio's folder is
fixed when it starts: the folder of ``--save-as`` (by default the current folder). The page's
two boxes that name files, "save as" (design panel: ``STEM.toml``, ``STEM.urdf``) and "run file"
(run panel), hold

* a name or a relative path (``design``, ``runs/a_run.npz``): a file inside the studio's folder,
  whatever the process's current folder; one that leads out of it (``..``, a symbolic link to
  elsewhere) is refused, with the folder in the message;
* an absolute path (``/data/a_run.npz``, ``~/a_run.npz``): a path the user typed in the page,
  written where it says (the only way out of the folder).

:func:`guarded` wraps a GUI callback so that whatever a websocket message makes it raise is one
line on the studio's log, never a traceback in the terminal.
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import InvalidInput

__all__ = ["SaveFolder", "guarded", "LOG"]

#: The studio's log (the CLI prints it on stderr, one line a record).
LOG = logging.getLogger("robosculpt.studio")


class SaveFolder:
    """The studio's folder and what a typed file name means in it.

    Args:
        folder: The folder (made absolute now: a later ``chdir`` does not move it).
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(os.path.abspath(folder))

    @classmethod
    def of_stem(cls, save_as: str | os.PathLike[str]) -> tuple[SaveFolder, str]:
        """The folder of ``--save-as STEM`` and the stem's bare name."""
        path = Path(os.path.abspath(save_as))
        return cls(path.parent), path.name

    def path(self, text: str, field: str) -> Path:
        """The file that ``text``, typed in the box ``field``, names.

        Raises:
            InvalidInput: empty, or a relative name that leads out of the folder.
        """
        text = str(text).strip()
        if not text or text.endswith(("/", os.sep)):
            raise InvalidInput("needs a file name", field=field, value=text, expected=f"a name in {self.folder}")
        typed = Path(os.path.expanduser(text))
        if typed.is_absolute():
            return Path(os.path.normpath(typed))  # typed in the page: where it says
        out = Path(os.path.normpath(self.folder / typed))
        inside = self.folder.resolve()
        if out.resolve() == inside:
            raise InvalidInput("needs a file name", field=field, value=text, expected=f"a name in {self.folder}")
        if not out.resolve().is_relative_to(inside):
            raise InvalidInput(
                "leads out of the studio's folder",
                field=field,
                value=text,
                expected=f"a name inside {self.folder}, or an absolute path typed in full",
            )
        return out


def guarded(callback: Callable[[Any], object], what: str) -> Callable[[Any], None]:
    """``callback(event)`` that logs one line instead of raising (``what``: the widget, for the line)."""

    @functools.wraps(callback)
    def run(event: Any) -> None:
        try:
            callback(event)
        except Exception as exc:  # a message from the page the studio cannot apply: one line, serve on
            LOG.warning("ignored a change of %s the studio could not apply (%s: %s)", what, type(exc).__name__, exc)

    return run
