"""The studio's design state: a DH table edited one field at a time, with undo and redo.

Every change goes through the code of ``robosculpt dh edit`` and ``dh2urdf``:
:meth:`DHTable.with_joint` validates the row (section 3.1, Table 3.1), then
:meth:`Robot.from_dh` builds the URDF and loads it with Pinocchio. A change that
either refuses leaves the state as it was and raises the same
:class:`~robosculpt.errors.RobosculptError` the CLI would report
(:func:`error_line` gives its one line). No viser here: the panel of
:mod:`robosculpt.studio.design_panel` drives this state.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InvalidInput, RobosculptError
from ..io import atomic_write_text, check_output_file
from ..model.dh import DHTable, Placement
from ..model.robot import Robot
from ..model.urdf_gen import dh_to_urdf

__all__ = ["DesignState", "Design", "DH_FIELDS", "BASE_FIELDS", "error_line"]

#: The fields of a DH row the panel edits, with their units (those of ``dh edit``).
DH_FIELDS = (("d", "m"), ("a", "m"), ("alpha", "rad"), ("theta", "rad"), ("lower", "rad or m"), ("upper", "rad or m"))
#: The base pose's fields: translation (m) and roll-pitch-yaw (rad) of the ``[base]`` table.
BASE_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw")


def error_line(exc: RobosculptError | OSError) -> str:
    """The line the CLI prints for ``exc`` (``robosculpt: error: ...``, whitespace folded as in ``cli.main``); for a
    file that cannot be written, its name and the system's reason, as ``cli.main`` prints them."""
    if isinstance(exc, OSError):
        return f"robosculpt: error: {exc.filename}: {exc.strerror}"
    return "robosculpt: error: " + " ".join(str(exc).split())


@dataclass(frozen=True)
class Design:
    """One design: the DH table and the robot built from it (its URDF loaded by Pinocchio).

    Attributes:
        table: The DH table (standard or modified convention).
        robot: ``Robot.from_dh(table)``, the URDF of :func:`~robosculpt.model.dh_to_urdf`.
    """

    table: DHTable
    robot: Robot

    @classmethod
    def of(cls, table: DHTable) -> Design:
        """Validate ``table`` as ``dh edit`` does (it makes a URDF Pinocchio loads) and build its robot."""
        return cls(table, Robot.from_dh(table))

    def value(self, joint: str, key: str) -> float:
        """The current value of one field of row ``joint`` (m or rad)."""
        return float(getattr(self.table.joints[self.table.joint_names.index(joint)], key))

    def base_values(self) -> tuple[float, ...]:
        """(x, y, z, roll, pitch, yaw) of the base placement (m, rad)."""
        return (*self.table.base.xyz, *self.table.base.rpy)


class DesignState:
    """A design being edited: the current :class:`Design`, an undo stack and a redo stack.

    Thread-safe (viser runs callbacks on a pool of threads): every method holds one lock.

    Args:
        table: The starting DH table.
        history: Most undo steps kept.
    """

    def __init__(self, table: DHTable, history: int = 200) -> None:
        self._lock = threading.RLock()
        self._current = Design.of(table)
        self._undo: list[Design] = []
        self._redo: list[Design] = []
        self._history = history

    @property
    def current(self) -> Design:
        with self._lock:
            return self._current

    @property
    def table(self) -> DHTable:
        return self.current.table

    @property
    def robot(self) -> Robot:
        return self.current.robot

    @property
    def can_undo(self) -> bool:
        with self._lock:
            return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        with self._lock:
            return bool(self._redo)

    # ------------------------------------------------------------------ edits
    def set_field(self, joint: str, key: str, value: float) -> Design:
        """Set one field of row ``joint`` (``d``, ``a``, ``alpha``, ``theta``, ``lower``, ``upper``).

        Raises:
            InvalidInput, ModelError: the table or its URDF refuses the value (the state is unchanged).
        """
        if key not in dict(DH_FIELDS):
            raise InvalidInput("no such DH field", field=key, expected="one of " + ", ".join(k for k, _ in DH_FIELDS))
        with self._lock:
            return self._push(self._current.table.with_joint(joint, **{key: float(value)}))

    def set_base(self, xyz: tuple[float, float, float], rpy: tuple[float, float, float]) -> Design:
        """Set the base placement (world -> frame 0): translation (m) and roll-pitch-yaw (rad)."""
        with self._lock:
            placement = Placement(tuple(float(v) for v in xyz), tuple(float(v) for v in rpy))  # type: ignore[arg-type]
            return self._push(replace(self._current.table, base=placement))

    def _push(self, table: DHTable) -> Design:
        new = Design.of(table)  # raises before anything changes
        self._undo.append(self._current)
        del self._undo[: -self._history]
        self._redo.clear()
        self._current = new
        return new

    def undo(self) -> Design | None:
        """Go back one change; None when there is none."""
        with self._lock:
            if not self._undo:
                return None
            self._redo.append(self._current)
            self._current = self._undo.pop()
            return self._current

    def redo(self) -> Design | None:
        """Redo the last undone change; None when there is none."""
        with self._lock:
            if not self._redo:
                return None
            self._undo.append(self._current)
            self._current = self._redo.pop()
            return self._current

    # ------------------------------------------------------------------ files
    def save_table(self, path: str | os.PathLike[str]) -> Path:
        """Write the DH table as TOML, atomically (as ``dh edit -o``)."""
        out = check_output_file(path, "save as")
        self.table.save(out)
        return out

    def save_urdf(self, path: str | os.PathLike[str]) -> Path:
        """Write the design's URDF, atomically, after checking that Pinocchio loads it (as ``dh2urdf``)."""
        out = check_output_file(path, "save as")
        table = self.table
        text = dh_to_urdf(table)
        Robot.from_urdf_string(text, source=str(out))
        atomic_write_text(out, text)
        return out
