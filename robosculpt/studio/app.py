"""The live redesign studio: a viser page where the design, the placement and the run meet.

:class:`Studio` ties together, on one ``viser.ViserServer``:

* the scene (:mod:`robosculpt.studio.scene`): the arm, the cavity and the head on a
  placement gizmo, the paths;
* the design panel (:mod:`robosculpt.studio.design_panel`) of a DH table: every accepted
  change rebuilds the robot (``dh edit``'s code) and redraws the arm at once;
* a pose panel, one slider per joint, that poses the arm directly;
* the run panel (:mod:`robosculpt.studio.run_panel`): a background run
  (:mod:`robosculpt.studio.run`), its progress and cancel, the scrubber, Play, the plots
  and Save run.

:attr:`Studio.last_redraw` is the wall time (s) of the last design change, from the slider's
value to the arm's new pose sent (model rebuild + FK + scene update).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidInput, RobosculptError
from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec
from .design import Design, DesignState, error_line
from .design_panel import DesignPanel
from .io import SaveFolder, guarded
from .run import RunRequest, RunWorker, StudioRun
from .run_panel import Player, RunPanel, sample_at
from .scene import StudioScene

if TYPE_CHECKING:
    import viser

__all__ = ["Studio"]


class Studio:
    """The studio's state and callbacks on one viser server.

    Args:
        server: A ``viser.ViserServer`` (see :class:`~robosculpt.studio.server.StudioServer`).
        robot: The robot (for a DH table: ``design.robot``).
        tasks: The tasks offered, by name; the first is selected (a mapping may load each when first asked).
        design: The DH table being edited, or None (a URDF: no design panel).
        save_as: File stem of Save DH table / Save URDF; the run is saved as ``STEM_run.npz``. Its folder is
            the studio's folder: what the page's boxes name is saved there (:class:`~robosculpt.studio.io.SaveFolder`).
        rate: The run panel's rate (Hz) at start; formulation: its formulation.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        robot: Robot,
        tasks: Mapping[str, AnyTaskSpec],
        design: DesignState | None = None,
        save_as: str = "studio",
        rate: float = 100.0,
        formulation: str = "augmented",
    ) -> None:
        self.server, self.robot, self.tasks, self.design = server, robot, tasks, design
        self._lock = threading.RLock()
        self.last_redraw = float("nan")
        self.last_run: StudioRun | None = None
        self.task_name = next(iter(self.tasks))
        self.spec = self.tasks[self.task_name]
        self.q = np.array(robot.q_mid, dtype=float)
        self.files, stem = SaveFolder.of_stem(save_as)
        server.gui.configure_theme(control_layout="fixed", control_width="large", show_logo=False)
        self.scene = StudioScene(server, robot, self.spec)
        self.scene.on_placement(guarded(lambda event: self._placement_moved(), "the placement"))
        server.gui.add_markdown(f"saves go to `{self.files.folder}` (type an absolute path to save elsewhere)")
        self.design_panel = (
            DesignPanel(server, design, self._design_changed, self.notify, stem, self.files) if design is not None else None
        )
        if design is None:
            server.gui.add_markdown(f"robot **{robot.source}**: the design panel edits DH tables (start with `--dh`)")
        self._pose_panel()
        self.panel = RunPanel(server, list(self.tasks), self.task_name, rate, formulation)
        self.panel.save_as.value = f"{stem}_run.npz"
        self.worker = RunWorker(self._progress, self._finished, self._failed)
        self.player = Player(self.panel.time, speed=1.0, on_stop=lambda: setattr(self.panel.play, "label", "Play"))
        self._wire_run_panel()
        self.scene.pose(self.q)

    # ------------------------------------------------------------------ messages
    def notify(self, title: str, body: str, error: bool = False) -> None:
        """A notification on every connected page (errors stay until closed)."""
        for client in self.server.get_clients().values():
            client.add_notification(title, body, color="red" if error else "green", auto_close_seconds=None if error else 4.0)

    # ------------------------------------------------------------------ design and pose
    def _design_changed(self, design: Design) -> None:
        start = time.perf_counter()
        with self._lock:
            self.robot = design.robot
            self.scene.set_robot(design.robot)
            self.q = np.clip(self.q, design.robot.limits.lower, design.robot.limits.upper)
            self.scene.pose(self.q)
            self._sync_pose_limits()
        self.last_redraw = time.perf_counter() - start

    def _pose_panel(self) -> None:
        gui, robot = self.server.gui, self.robot
        self.joint_sliders: list[Any] = []  # viser's GUI handles: mypy misses their value setter
        self._posing = False
        with gui.add_folder("Pose (no run)", expand_by_default=False):
            for k, name in enumerate(robot.joint_names):
                lo, hi = self._slider_limits(k)
                handle = gui.add_slider(f"q{k + 1} {name}", lo, hi, (hi - lo) / 500.0, float(np.clip(self.q[k], lo, hi)))

                def moved(event: viser.GuiEvent[Any], k: int = k) -> None:
                    self._joint_moved(k, float(event.target.value))

                handle.on_update(guarded(moved, f"joint {k + 1}"))
                self.joint_sliders.append(handle)

    def _slider_limits(self, k: int) -> tuple[float, float]:
        """A joint slider's range: the joint's limits, revolute ones capped at +-pi (continuous joints)."""
        lo, hi = float(self.robot.limits.lower[k]), float(self.robot.limits.upper[k])
        if not self.robot.is_prismatic[k]:
            lo, hi = max(lo, -np.pi), min(hi, np.pi)
        return lo, hi

    def _sync_pose_limits(self) -> None:
        self._posing = True
        try:
            for k, handle in enumerate(self.joint_sliders):
                lo, hi = self._slider_limits(k)
                handle.min, handle.max = lo, hi
                handle.value = float(np.clip(self.q[k], lo, hi))
        finally:
            self._posing = False

    def _joint_moved(self, k: int, value: float) -> None:
        if self._posing:
            return
        lo, hi = self._slider_limits(k)
        if not lo <= value <= hi:  # the slider never sends this (NaN included): a message the studio does not apply
            raise InvalidInput("outside the joint's slider", field=f"q{k + 1}", value=value, expected=f"[{lo:g}, {hi:g}]")
        with self._lock:
            self.player.stop()
            self.q = self.q.copy()
            self.q[k] = value
            self.scene.pose(self.q)

    def _placement_moved(self) -> None:
        with self._lock:
            origin, rotation = self.scene.placement()
            try:
                self.spec = self.tasks[self.task_name].with_cone(origin=origin, rotation=rotation)
            except RobosculptError as exc:
                self.notify("placement refused", error_line(exc), True)
                return
            self.scene.set_achieved(None)

    # ------------------------------------------------------------------ runs
    def _wire_run_panel(self) -> None:
        p = self.panel
        p.run.on_click(guarded(lambda event: self.start_run(), "Run"))
        p.cancel.on_click(guarded(lambda event: self.worker.cancel(), "Cancel"))
        p.task.on_update(guarded(lambda event: self._task_chosen(str(event.target.value)), "the task"))
        p.time.on_update(guarded(lambda event: self._scrub(float(event.target.value)), "the time"))
        p.play.on_click(guarded(lambda event: self._play(), "Play"))
        p.save.on_click(guarded(lambda event: self.save_run(str(p.save_as.value)), "Save run"))

    def _task_chosen(self, name: str) -> None:
        with self._lock:
            self.spec = self.tasks[name]  # an unknown name (the dropdown never sends one) raises before anything changes
            self.task_name = name
            self.scene.set_task(self.spec)
            self.scene.on_placement(guarded(lambda event: self._placement_moved(), "the placement"))
            self.scene.set_achieved(None)

    def start_run(self) -> bool:
        """Start the run panel's run in the background; False when one is running."""
        p = self.panel
        try:
            request = RunRequest(self.spec, float(p.rate.value), str(p.formulation.value))
            request.settings()
            request.spec.with_rate(request.rate)
        except RobosculptError as exc:
            self.notify("run refused", error_line(exc), True)
            return False
        self.player.stop()
        started = self.worker.start(self.robot, request)
        if started:
            p.running(True)
            p.progress.value = 0.0
            p.say(f"running {self.task_name} at {request.rate:g} Hz ({request.formulation})")
        return started

    def _progress(self, fraction: float, stage: str) -> None:
        self.panel.progress.value = float(np.clip(100.0 * fraction, 0.0, 100.0))
        self.panel.say(f"running: {stage} ({100 * fraction:.0f} %)")

    def _finished(self, done: StudioRun) -> None:
        r = done.run.result
        with self._lock:
            self.last_run = done
            self.panel.running(False)
            self.panel.progress.value = 100.0
            self.scene.set_achieved(r.task.p[: r.n] - r.err_pos)
            self.panel.show(done)
        ep, eo, _ = r.max_errors()
        stopped = f"; stopped early: {r.failure.message}" if r.failure is not None else ""
        safety = ""
        if done.collisions is not None and not done.collisions.ok:
            safety = "; collision margin violated"
        self.panel.say(
            f"finished in {done.seconds:.2f} s: {r.n} samples, max |e_p| {ep:.3g} m, max |e_o| {eo:.3g} rad, "
            f"min sigma {r.sigma[:, -1].min():.3g}{safety}{stopped}"
        )

    def _failed(self, message: str, cancelled: bool) -> None:
        self.panel.running(False)
        self.panel.progress.value = 0.0
        self.panel.say(message)
        if not cancelled:
            self.notify("run failed", message, True)

    def _scrub(self, now: float) -> None:
        done = self.last_run
        if done is None:
            return
        r = done.run.result
        k = sample_at(r.t, now)
        with self._lock:
            if r.q.shape[1] == self.robot.nq:
                self.q = r.q[k].copy()
                self.scene.pose(self.q)
            self.panel.plots.mark(float(r.t[k]))

    def _play(self) -> None:
        if self.player.playing:
            self.player.stop()
            self.panel.play.label = "Play"
        else:
            self.panel.play.label = "Pause"
            self.player.start()

    def save_run(self, name: str) -> None:
        """Write the last run as a RUN.npz (``robosculpt ik``'s arrays, with the robot's record); ``name`` is
        the "run file" box's text (:meth:`SaveFolder.path`)."""
        done = self.last_run
        if done is None:
            self.notify("not saved", "robosculpt: error: no run yet (press Run)", True)
            return
        try:
            out = done.save(self.files.path(name, "run file"))
        except (RobosculptError, OSError) as exc:
            self.notify("not saved", error_line(exc), True)
            return
        self.notify("saved", f"wrote {out}")

    def close(self) -> None:
        """Stop Play and cancel a running run (the server is stopped by its owner)."""
        self.player.stop()
        self.worker.cancel()
        self.worker.join(timeout=5.0)
