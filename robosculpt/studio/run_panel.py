"""The studio's run panel: task, formulation and rate; Run / Cancel with a progress bar; the time
scrubber and Play; Save run; and the side plots of :mod:`robosculpt.studio.plots`.

The widgets only; what a press does is the studio's (:class:`robosculpt.studio.Studio`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .plots import RunPlots
from .run import FORMULATIONS, StudioRun

__all__ = ["RunPanel", "Player", "sample_at"]

#: Frames per second of Play, and run seconds per played second.
PLAY_FPS = 20.0


def sample_at(t: np.ndarray, now: float) -> int:
    """Index of the sample nearest to time ``now`` (s)."""
    k = int(np.clip(np.searchsorted(t, now), 0, t.shape[0] - 1))
    if k > 0 and abs(t[k - 1] - now) <= abs(t[k] - now):
        k -= 1
    return k


class RunPanel:
    """The run folder's widgets in ``server.gui``.

    Args:
        server: The ``viser.ViserServer``.
        tasks: Names of the tasks offered (presets and the given file).
        task: The one selected at start.
        rate: The rate (Hz) shown at start.
        formulation: The formulation shown at start.
    """

    def __init__(self, server: Any, tasks: Sequence[str], task: str, rate: float, formulation: str) -> None:
        gui = server.gui
        with gui.add_folder("Run", expand_by_default=True):
            self.task = gui.add_dropdown("task", tuple(tasks), initial_value=task)
            self.formulation = gui.add_dropdown("formulation", FORMULATIONS, initial_value=formulation)
            self.rate = gui.add_number("rate (Hz)", float(rate), min=1.0, max=10000.0, step=1.0)
            self.run = gui.add_button("Run")
            self.cancel = gui.add_button("Cancel", disabled=True)
            self.progress = gui.add_progress_bar(0.0, animated=False)
            self.status = gui.add_markdown("status: ready")
            self.time = gui.add_slider("time (s)", 0.0, 1.0, 0.01, 0.0, disabled=True)
            self.play = gui.add_button("Play", disabled=True)
            self.save_as = gui.add_text(
                "run file", initial_value="studio_run.npz", hint="where Save run writes, in the studio's folder"
            )
            self.save = gui.add_button("Save run", disabled=True)
            with gui.add_folder("Plots", expand_by_default=True):
                self.plots = RunPlots(gui)

    def say(self, text: str) -> None:
        """Set the status line."""
        self.status.content = f"status: {text}"

    def running(self, busy: bool) -> None:
        """Enable Cancel while a run is busy, Run otherwise."""
        self.run.disabled = busy
        self.cancel.disabled = not busy

    def show(self, done: StudioRun) -> None:
        """A finished run: the scrubber over its times, Play and Save enabled, its plots."""
        t = done.run.result.t
        self.time.min, self.time.max = float(t[0]), float(max(t[-1], t[0] + 1e-6))
        self.time.step = float(max((t[-1] - t[0]) / 1000.0, 1e-4))
        self.time.value = float(t[0])
        self.time.disabled = False
        self.play.disabled = False
        self.save.disabled = False
        self.plots.show(done)


class Player:
    """Play: advance the time scrubber at :data:`PLAY_FPS` frames per second in a daemon thread.

    Args:
        slider: The time slider (setting its value runs its callbacks, which pose the arm).
        speed: Run seconds per played second.
        on_stop: Called when the play reaches the end or is stopped.
    """

    def __init__(self, slider: Any, speed: float, on_stop: Callable[[], None]) -> None:
        self.slider, self.speed, self.on_stop = slider, speed, on_stop
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def playing(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self.playing:
            return
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, args=(self._stop,), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _loop(self, stop: threading.Event) -> None:
        period = 1.0 / PLAY_FPS
        start_value, start = float(self.slider.value), time.monotonic()
        end = float(self.slider.max)
        if start_value >= end:
            start_value = float(self.slider.min)
        while not stop.wait(period):
            now = min(end, start_value + self.speed * (time.monotonic() - start))
            self.slider.value = now
            if now >= end:
                break
        self.on_stop()
