"""The studio's design panel: one folder per DH row, the base pose, undo / redo, and the save buttons.

Each row's folder holds number sliders (a slider with a number box beside it) for
d, a, alpha, theta-offset and the joint limits, labelled with the row's index
(``d3 (m)``, ``alpha3 (rad)``, ...; Craig's a_{i-1}, alpha_{i-1} in a modified table,
as the table's header says). A change is applied through :class:`DesignState`
(the code of ``dh edit``); a refused value raises a notification with the CLI's
line and the slider goes back to the model's value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..errors import RobosculptError
from .design import BASE_FIELDS, DH_FIELDS, Design, DesignState, error_line
from .io import SaveFolder, guarded

__all__ = ["DesignPanel", "slider_range"]

#: ``on_design(design, seconds)``: called after every accepted change, with the design now current.
DesignHook = Callable[[Design], None]
#: ``notify(title, body, error)``: show a notification in the browser.
Notify = Callable[[str, str, bool], None]


def slider_range(key: str, value: float, prismatic: bool) -> tuple[float, float, float]:
    """(min, max, step) of a field's slider: lengths +-0.3 m (1 mm steps), angles +-pi (limits +-2 pi of a
    revolute row, +-0.3 m of a prismatic one), always wide enough to hold the current value."""
    if key in ("d", "a") or (key in ("lower", "upper") and prismatic):
        lo, hi, step = -0.3, 0.3, 0.001
    elif key in ("lower", "upper"):
        lo, hi, step = -2 * math.pi, 2 * math.pi, 0.01
    else:
        lo, hi, step = -math.pi, math.pi, 0.01
    return min(lo, value), max(hi, value), step


class DesignPanel:
    """The design folders in ``server.gui``, bound to a :class:`DesignState`.

    Args:
        server: The ``viser.ViserServer``.
        state: The design being edited.
        on_design: Called with the new design after every accepted change, undo or redo.
        notify: Shows a notification (title, body, is_error).
        save_as: Default file stem of the saved table (``STEM.toml``) and URDF (``STEM.urdf``), in ``files``.
        files: The studio's folder: what the "save as" box names (:meth:`SaveFolder.path`).
    """

    def __init__(
        self,
        server: Any,  # viser.ViserServer: its GUI handles' value setter is invisible to mypy
        state: DesignState,
        on_design: DesignHook,
        notify: Notify,
        save_as: str,
        files: SaveFolder,
    ) -> None:
        self.server, self.state, self.on_design, self.notify, self.files = server, state, on_design, notify, files
        self.sliders: dict[tuple[str, str], Any] = {}
        self._syncing = False
        gui = server.gui
        table = state.table
        convention = "modified (Craig: a_{i-1}, alpha_{i-1})" if table.convention == "modified" else "standard (3.1)"
        with gui.add_folder("Design", expand_by_default=True):
            gui.add_markdown(f"DH table **{table.name}**, {convention} convention")
            with gui.add_folder("undo / save", expand_by_default=True):
                self.undo_button = gui.add_button("Undo", disabled=True)
                self.redo_button = gui.add_button("Redo", disabled=True)
                self.save_as = gui.add_text(
                    "save as", initial_value=save_as, hint="file stem in the studio's folder: STEM.toml, STEM.urdf"
                )
                save_table = gui.add_button("Save DH table")
                save_urdf = gui.add_button("Save URDF")
            for i, joint in enumerate(table.joints, start=1):
                with gui.add_folder(f"{joint.name} ({joint.type})", expand_by_default=i == 3):
                    prismatic = joint.type == "prismatic"
                    for key, unit in DH_FIELDS:
                        unit = ("m" if prismatic else "rad") if unit == "rad or m" else unit
                        self._slider(joint.name, key, f"{key}{i} ({unit})", prismatic)
            with gui.add_folder("base pose", expand_by_default=False):
                for key, value in zip(BASE_FIELDS, state.current.base_values(), strict=True):
                    unit = "m" if key in ("x", "y", "z") else "rad"
                    lo, hi, step = (-1.0, 1.0, 0.001) if unit == "m" else (-math.pi, math.pi, 0.01)
                    handle = gui.add_slider(f"base {key} ({unit})", lo, hi, step, float(value))
                    handle.on_update(guarded(self._base_changed, f"base {key}"))
                    self.sliders[("base", key)] = handle
        self.undo_button.on_click(guarded(lambda event: self._step(self.state.undo()), "Undo"))
        self.redo_button.on_click(guarded(lambda event: self._step(self.state.redo()), "Redo"))
        save_table.on_click(guarded(lambda event: self._save("toml"), "Save DH table"))
        save_urdf.on_click(guarded(lambda event: self._save("urdf"), "Save URDF"))

    def _slider(self, joint: str, key: str, label: str, prismatic: bool) -> None:
        value = self.state.current.value(joint, key)
        lo, hi, step = slider_range(key, value, prismatic)
        handle = self.server.gui.add_slider(label, lo, hi, step, value)
        handle.on_update(guarded(lambda event: self._field_changed(joint, key, event.target.value), label))
        self.sliders[(joint, key)] = handle

    # ------------------------------------------------------------------ changes
    def _field_changed(self, joint: str, key: str, value: float) -> None:
        if self._syncing or value == self.state.current.value(joint, key):
            return
        self._apply(lambda: self.state.set_field(joint, key, value))

    def _base_changed(self, event: Any) -> None:
        if self._syncing:
            return
        v = [float(self.sliders[("base", k)].value) for k in BASE_FIELDS]
        if tuple(v) == self.state.current.base_values():
            return
        self._apply(lambda: self.state.set_base((v[0], v[1], v[2]), (v[3], v[4], v[5])))

    def _apply(self, change: Callable[[], Design]) -> None:
        try:
            design = change()
        except RobosculptError as exc:
            self.notify("value refused", error_line(exc), True)
            self.sync()  # the sliders show the model, which stayed as it was
            return
        self._buttons()
        self.on_design(design)

    def _step(self, design: Design | None) -> None:
        if design is None:
            return
        self.sync()
        self._buttons()
        self.on_design(design)

    def _buttons(self) -> None:
        self.undo_button.disabled = not self.state.can_undo
        self.redo_button.disabled = not self.state.can_redo

    def sync(self) -> None:
        """Set every slider to the current design's value (without applying anything)."""
        design = self.state.current
        self._syncing = True
        try:
            for (joint, key), handle in self.sliders.items():
                value = design.base_values()[BASE_FIELDS.index(key)] if joint == "base" else design.value(joint, key)
                handle.value = float(value)
        finally:
            self._syncing = False

    def _save(self, kind: str) -> None:
        stem = str(self.save_as.value).strip()
        try:
            if not stem:
                from ..errors import InvalidInput

                raise InvalidInput("needs a file stem", field="save as", expected="e.g. designs/d3_130")
            path = self.files.path(f"{stem}.{kind}", "save as")
            path = self.state.save_table(path) if kind == "toml" else self.state.save_urdf(path)
        except (RobosculptError, OSError) as exc:
            self.notify("not saved", error_line(exc), True)
            return
        self.notify("saved", f"wrote {path}", False)
