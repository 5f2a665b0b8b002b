"""The meshcat scene: arm, cavity, clearance sphere, head, paths, frames and animation (issues 6 and 7).

The arm is drawn by Pinocchio's ``MeshcatVisualizer`` from the URDF's visual
geometry; this module adds, under the meshcat path ``/meshcat/robosculpt``:

==============================  ===============================================================
``cavity/cone``                 the cone (4.1.1): opening radius r_b, radius at depth h_c, height h_c
``cavity/section``              the section disc of radius r_s at o_s
``cavity/opening``              the opening circle (radius r_b, at o_b)
``cavity/clearance_sphere``     the sphere of radius s_cl (4.21) around o_s (toggle in the GUI)
``patient/head``                the head ellipsoid of :mod:`robosculpt.collisions`, translucent
``paths/desired``               desired tool-tip path p_d, one vertex per kept sample
``paths/achieved``              achieved tool-tip path (FK of q), same samples
``paths/tool_axes``             desired tool-axis traces (figures 4.19-4.20): segments p_d - L z_d .. p_d
``frames/o_s``, ``tool``,       triads of the section frame, the tool frame and frame 6
``frame6``
``collisions/witness``          the closest pair's witness segment, at each animation frame
``arm/visuals/<geom>/violation``  a red copy of each link, shown while it is within the margin
==============================  ===============================================================

Decimation (documented, tested): the two path lines keep the samples
``decimate(N, options.path_points)`` (every k-th sample with k = ceil(N / path_points),
plus the last), the tool axes ``options.tool_axes`` evenly spaced samples, and the
animation one frame every 1/fps s of run time (nearest sample), plus the last sample.

The whole scene is shifted by -c (c: centre of the arm and cavity at the first
sample) so that meshcat's camera, which always looks at the world origin, frames
it; the axes are shifted with it, so they stay at the robot base (the grid is hidden).

:class:`MeshcatServer` runs a meshcat server on 127.0.0.1 only and stops it
(process and children) on exit; :func:`export_html` writes a self-contained page
that replays the baked animation offline; :func:`read_static_html` decodes such a
page back into its scene nodes (used by the tests, handy for users).
"""

from __future__ import annotations

import base64
import contextlib
import html as html_lib
import io
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ._validate import finite_number, positive_int
from .cavity import Cone
from .errors import InvalidInput, ViewerError
from .model import Robot

__all__ = [
    "RunView",
    "SceneOptions",
    "Scene",
    "MeshcatServer",
    "SceneExport",
    "export_html",
    "serve",
    "play",
    "decimate",
    "read_static_html",
    "PATHS",
]

ROOT = "robosculpt"
ARM = f"{ROOT}/arm"
PATHS = {
    "cone": f"{ROOT}/cavity/cone",
    "section": f"{ROOT}/cavity/section",
    "opening": f"{ROOT}/cavity/opening",
    "clearance_sphere": f"{ROOT}/cavity/clearance_sphere",
    "head": f"{ROOT}/patient/head",
    "table": f"{ROOT}/patient/table",
    "desired": f"{ROOT}/paths/desired",
    "achieved": f"{ROOT}/paths/achieved",
    "tool_axes": f"{ROOT}/paths/tool_axes",
    "o_s": f"{ROOT}/frames/o_s",
    "tool": f"{ROOT}/frames/tool",
    "frame6": f"{ROOT}/frames/frame6",
    "witness": f"{ROOT}/collisions/witness",
    "visuals": f"{ARM}/visuals",
}

#: Colours (0xRRGGBB). The cone's orange and the links' blue are what the browser test looks for.
COLOURS = {
    "cone": 0xE8740C,
    "section": 0xB34700,
    "opening": 0x222222,
    "clearance_sphere": 0x2CA02C,
    "head": 0x9FB7C9,
    "table": 0x8C8C8C,
    "desired": 0x111111,
    "achieved": 0x9467BD,
    "tool_axes": 0x7F7F7F,
    "witness": 0xFFC400,
    "violation": 0xFF0000,
}
_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # three.js y -> world z


def decimate(n: int, max_points: int) -> np.ndarray:
    """Indices of the kept samples: every k-th with k = ceil(n / max_points), and the last one."""
    n = int(n)
    max_points = positive_int(max_points, "max_points")
    if n <= 0:
        return np.zeros(0, dtype=int)
    stride = max(1, -(-n // max_points))
    return np.unique(np.r_[np.arange(0, n, stride), n - 1])


# ------------------------------------------------------------------------------------ inputs
@dataclass(frozen=True)
class RunView:
    """A joint trajectory with its task, as the scene needs it.

    Attributes:
        name: task name (page title).
        t: times (s), (N,); q: joint values (rad, m), (N, 7).
        p_desired: desired tool-tip positions (m), (N, 3); R_desired: desired orientations, (N, 3, 3).
        cone: the cavity.
        patient: the task's ``[patient]`` table (head size, margin), {} for the defaults.
        failure: why the run stopped early, or None.
        info: (label, value) rows shown in the page's legend.
    """

    name: str
    t: np.ndarray
    q: np.ndarray
    p_desired: np.ndarray
    R_desired: np.ndarray
    cone: Cone
    patient: dict = field(default_factory=dict)
    failure: str | None = None
    info: tuple = ()

    def __post_init__(self) -> None:
        for name in ("t", "q", "p_desired", "R_desired"):
            try:
                object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
            except (TypeError, ValueError) as exc:
                raise InvalidInput(f"not a numeric array: {exc}", field=name) from None
        object.__setattr__(self, "patient", dict(self.patient or {}))
        n = self.t.shape[0] if self.t.ndim == 1 else -1
        checks = (
            ("t", self.t, (n,)),
            ("q", self.q, (n, 7)),
            ("p", self.p_desired, (n, 3)),
            ("R", self.R_desired, (n, 3, 3)),
        )
        for name, arr, shape in checks:
            if n < 1 or arr.shape[1:] != shape[1:] or arr.shape[0] < 1:
                raise InvalidInput("array has the wrong shape", field=name, value=arr.shape, expected=str(shape))
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))[0])
                raise InvalidInput("array holds NaN or inf", field=name, value=f"sample {bad}", expected="finite values")
        if n > 1 and not np.all(np.diff(self.t) > 0):
            k = int(np.flatnonzero(np.diff(self.t) <= 0)[0])
            raise InvalidInput("times must increase", field="t", value=f"t[{k + 1}] = {self.t[k + 1]:g} after {self.t[k]:g}")
        if not (self.q.shape[0] == self.p_desired.shape[0] == self.R_desired.shape[0] == n):
            raise InvalidInput(
                "q, p and R must have one row per time",
                field="q",
                value=(self.q.shape[0], self.p_desired.shape[0], self.R_desired.shape[0]),
                expected=str(n),
            )

    @property
    def n(self) -> int:
        return self.t.shape[0]

    def between(self, start: float, end: float) -> RunView:
        """The samples with start <= t <= end (s), e.g. to look at a collision closely."""
        keep = (self.t >= start) & (self.t <= end)
        if not keep.any():
            raise InvalidInput(
                "no samples in this time window",
                field="time window",
                value=(start, end),
                expected=f"within [{self.t[0]:g}, {self.t[-1]:g}] s",
            )
        info = tuple((k, v) for k, v in self.info if k != "samples")
        info = (("samples", f"{int(keep.sum())} of {self.n}, t = {start:g} to {end:g} s"),) + info
        return replace(
            self, t=self.t[keep], q=self.q[keep], p_desired=self.p_desired[keep], R_desired=self.R_desired[keep], info=info
        )

    @classmethod
    def from_result(cls, result, patient: dict | None = None) -> RunView:
        """From an :class:`~robosculpt.ik.IKResult` (its task's first N samples)."""
        task = result.task
        n = result.n
        ep, eo, _ = result.max_errors()
        info = (
            ("samples", f"{n} ({result.integrator} at {result.rate:g} Hz)"),
            ("max |e_p|", f"{ep:.3g} m"),
            ("max |e_o|", f"{eo:.3g} rad"),
        )
        return cls(
            task.spec.name,
            result.t,
            result.q,
            task.p[:n],
            task.R[:n],
            task.cone,
            dict(patient if patient is not None else task.spec.patient),
            None if result.failure is None else f"{result.failure.message} at t = {result.failure.time:.6g} s",
            info,
        )

    @classmethod
    def from_arrays(cls, data: dict, source: str = "file") -> RunView:
        """From the arrays of a ``robosculpt ik`` file (the head takes the default ``[patient]`` sizes)."""
        need = ("t", "q", "p", "R")  # the cavity's arrays are checked by Cone.from_arrays
        missing = [k for k in need if k not in data]
        if missing:
            raise InvalidInput(
                "not an IK result: the file lacks arrays", field=source, value=missing, expected="a RUN.npz of robosculpt ik"
            )
        cone = Cone.from_arrays(data, source)
        n = data["t"].shape[0]
        patient = {"margin": float(data["collision_margin"])} if "collision_margin" in data else {}
        info = [("samples", str(n))]
        if "err_pos" in data:
            info.append(("max |e_p|", f"{np.linalg.norm(data['err_pos'], axis=1).max():.3g} m"))
        if "err_ori" in data:
            info.append(("max |e_o|", f"{np.linalg.norm(data['err_ori'], axis=1).max():.3g} rad"))
        failure = None
        if "failure_message" in data:
            failure = f"{data['failure_message']} at t = {float(data['failure_time']):.6g} s"
        name = str(data["task_name"]) if "task_name" in data else Path(source).stem
        return cls(name, data["t"], data["q"], data["p"][:n], data["R"][:n], cone, patient, failure, tuple(info))


@dataclass(frozen=True)
class SceneOptions:
    """What the scene draws and how the run is replayed.

    Attributes:
        path_points: most vertices per path line (see :func:`decimate`).
        tool_axes: number of desired tool-axis traces.
        tool_axis_length: length L of each trace (m); None: the cone height h_c.
        fps: animation frames per second of playback.
        speed: run seconds per playback second.
        show_arm, show_cavity, show_sphere, show_head: initial visibility of the arm, the cavity
            (cone, section, opening), the clearance sphere and the head (all toggle in meshcat's GUI).
        collisions: compute the witness segment and the red links (needs coal).
        triad_scale: length of the frame triads (m).
    """

    path_points: int = 4000
    tool_axes: int = 40
    tool_axis_length: float | None = None
    fps: float = 20.0
    speed: float = 1.0
    show_arm: bool = True
    show_cavity: bool = True
    show_sphere: bool = True
    show_head: bool = True
    collisions: bool = True
    triad_scale: float = 0.02

    def __post_init__(self) -> None:
        positive_int(self.path_points, "path_points")
        positive_int(self.tool_axes, "tool_axes")
        finite_number(self.fps, "fps", positive=True)
        finite_number(self.speed, "speed", positive=True)
        finite_number(self.triad_scale, "triad_scale", positive=True)
        if self.tool_axis_length is not None:
            finite_number(self.tool_axis_length, "tool_axis_length", positive=True)


# ------------------------------------------------------------------------------------ server
def _set_parent_death_signal() -> None:  # runs in the child before exec (Linux): die with the parent
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class MeshcatServer:
    """A meshcat server on 127.0.0.1, as a context manager that always stops it.

    Attributes:
        pid: the server's process id (its own session, so it can be checked and killed as a group).
        zmq_url, web_url: where it listens (loopback only); web_url is meshcat's viewer.
        page_url: the viewer full-window with the legend of :meth:`set_legend`.
    """

    def __init__(self, timeout: float = 20.0) -> None:
        self.timeout = finite_number(timeout, "timeout", positive=True)
        self.proc: subprocess.Popen | None = None
        self.zmq_url = self.web_url = self.page_url = ""
        self._visualizer = None
        self._legend: str | None = None

    def set_legend(self, html_fragment: str) -> None:
        """HTML shown over the viewer at :attr:`page_url` (e.g. ``Scene.legend_html()`` in a div)."""
        from .dh import atomic_write_text

        if self._legend is None:
            raise ViewerError("the meshcat server is not running", field="server")
        atomic_write_text(self._legend, html_fragment)

    @property
    def pid(self) -> int:
        if self.proc is None:
            raise ViewerError("the meshcat server is not running", field="server")
        return self.proc.pid

    def start(self) -> MeshcatServer:
        errlog = tempfile.TemporaryFile()
        fd, self._legend = tempfile.mkstemp(prefix="robosculpt-legend-", suffix=".html")
        os.close(fd)
        try:
            self.proc = self._spawn(errlog)
        except OSError as exc:
            errlog.close()
            self.stop()
            raise ViewerError(f"cannot start the meshcat server: {exc}", field="server") from None
        try:
            self.zmq_url = self._read_line("zmq_url=")
            self.web_url = self._read_line("web_url=")
            self.page_url = self.web_url.replace("/static/", "/robosculpt/")
        except BaseException:
            errlog.seek(0)
            tail = errlog.read().decode(errors="replace").strip().splitlines()[-1:]
            self.stop()
            if tail:
                raise ViewerError(f"the meshcat server did not start: {tail[0]}", field="server") from None
            raise
        finally:
            errlog.close()
        return self

    def _spawn(self, errlog) -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-u", "-m", "robosculpt._meshcat_server", "--legend", self._legend],
            bufsize=0,  # unbuffered: select() on the pipe then sees every line not yet read
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=errlog,
            start_new_session=True,
            preexec_fn=_set_parent_death_signal,
        )

    def _read_line(self, prefix: str) -> str:
        deadline = time.monotonic() + self.timeout
        out = self.proc.stdout
        while time.monotonic() < deadline:
            ready, _, _ = select.select([out], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            line = out.readline().decode(errors="replace").strip()
            if line.startswith(prefix):
                return line[len(prefix) :]
            if not line and self.proc.poll() is not None:
                raise ViewerError("the meshcat server exited while starting", field="server", value=self.proc.returncode)
        raise ViewerError(f"the meshcat server did not start within {self.timeout:g} s", field="server")

    def visualizer(self):
        """A ``meshcat.Visualizer`` connected to this server (meshcat's banner silenced)."""
        import meshcat

        if self._visualizer is None:
            with contextlib.redirect_stdout(io.StringIO()):
                self._visualizer = meshcat.Visualizer(zmq_url=self.zmq_url)
        return self._visualizer

    def stop(self) -> None:
        """Stop the server and anything in its session; safe to call twice."""
        if self._visualizer is not None:
            with contextlib.suppress(Exception):
                self._visualizer.window.zmq_socket.close(linger=0)
            self._visualizer = None
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
        if self._legend is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self._legend)
            self._legend = None

    def __enter__(self) -> MeshcatServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


# ------------------------------------------------------------------------------------ scene
def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _pose(R, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transform of a unit cylinder along y (three.js) onto the segment a-b (scaled along y)."""
    d = b - a
    length = float(np.linalg.norm(d))
    y = d / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y * max(length, 1e-6), z
    T[:3, 3] = 0.5 * (a + b)
    return T


class _Safety:
    """Closest pair and per-link violations at the animation frames (robosculpt.collisions)."""

    def __init__(self, robot: Robot, run: RunView, visual_names: list[str], frames: np.ndarray) -> None:
        from .collisions import CollisionScene, PatientModel

        self.patient = PatientModel.for_cone(run.cone, run.patient)
        scene = CollisionScene(robot, self.patient)
        n_pairs = len(scene.pairs)
        self.margin = scene.margin
        index = {name: i for i, name in enumerate(scene.names)}
        incidence = np.zeros((n_pairs, len(visual_names)), dtype=bool)
        for g, name in enumerate(visual_names):
            i = index.get(name)
            if i is None:
                continue
            for k, (a, b) in enumerate(scene.pairs):
                incidence[k, g] = a == i or b == i
        F = frames.shape[0]
        self.distance = np.empty(F)
        self.pair = []
        self.witness = np.empty((F, 2, 3))
        self.violated = np.zeros((F, len(visual_names)), dtype=bool)
        for f, k in enumerate(frames):
            d = scene.distances_unchecked(run.q[k])
            j = int(np.argmin(d))
            self.distance[f] = d[j]
            self.pair.append(scene.pair_names(j))
            self.witness[f] = scene.witness(j)
            self.violated[f] = (incidence & (d < self.margin)[:, None]).any(axis=0)


class Scene:
    """The robosculpt scene in a meshcat viewer.

    Args:
        visualizer: a ``meshcat.Visualizer`` (e.g. ``MeshcatServer().visualizer()``).
        robot: the robot; its URDF file gives the visual geometry.
        run: the trajectory and its task.
        options: what to draw.

    Attributes:
        frames: sample index of each animation frame, (F,).
        path_samples: sample indices of the path lines' vertices.
        axis_samples: sample indices of the tool-axis traces.
        centre: c (m), the world point shown at the scene origin.
    """

    def __init__(self, visualizer, robot: Robot, run: RunView, options: SceneOptions | None = None) -> None:
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        if robot.source is None or robot.source == "<string>" or not Path(robot.source).is_file():
            raise InvalidInput("the scene needs the robot loaded from a URDF file", field="urdf", value=robot.source)
        self._pin = pin
        self.vis = visualizer
        self.robot = robot
        self.run = run
        self.options = options or SceneOptions()
        self.model = robot.model
        self.data = robot.model.createData()
        self.visual_model = pin.buildGeomFromUrdf(robot.model, robot.source, pin.GeometryType.VISUAL)
        self.visual_data = pin.GeometryData(self.visual_model)
        self.visual_names = [o.name for o in self.visual_model.geometryObjects]
        self._frame6 = robot.model.getFrameId("frame6") if robot.model.existFrame("frame6") else robot.tool_id
        self.frames = self._frame_samples()
        self.path_samples = decimate(run.n, self.options.path_points)
        self.axis_samples = np.unique(np.linspace(0, run.n - 1, self.options.tool_axes).round().astype(int))
        self.safety = _Safety(robot, run, self.visual_names, self.frames) if self.options.collisions else None
        self._viz = MeshcatVisualizer(robot.model, None, self.visual_model, data=self.data)
        self._viz.initViewer(viewer=visualizer)
        self._viz.loadViewerModel(rootNodeName=ARM)
        self._start_points = self._joint_origins(run.q[0])
        self.centre = self._centre()
        self._draw()

    # ------------------------------------------------------------------ sampling
    def _frame_samples(self) -> np.ndarray:
        t = self.run.t
        step = self.options.speed / self.options.fps
        count = int(np.floor((t[-1] - t[0]) / step)) + 1
        times = t[0] + step * np.arange(count)
        idx = np.clip(np.searchsorted(t, times), 0, t.shape[0] - 1)
        prev = np.clip(idx - 1, 0, None)
        idx = np.where(np.abs(t[prev] - times) <= np.abs(t[idx] - times), prev, idx)
        return np.r_[idx, t.shape[0] - 1] if idx[-1] != t.shape[0] - 1 else idx

    def poses(self, q) -> dict[str, np.ndarray]:
        """World 4x4 transforms of every moving node (link geometries, tool and frame-6 triads) at q."""
        pin = self._pin
        q = np.asarray(q, dtype=float)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        out = {}
        for i, obj in enumerate(self.visual_model.geometryObjects):
            T = self.visual_data.oMg[i].homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
            out[f"{PATHS['visuals']}/{obj.name}"] = T
        out[PATHS["tool"]] = self.data.oMf[self.robot.tool_id].homogeneous.copy()
        out[PATHS["frame6"]] = self.data.oMf[self._frame6].homogeneous.copy()
        return out

    def _joint_origins(self, q) -> np.ndarray:
        """World positions (m) of the joint frames at q, (njoints, 3); row 0 is the world origin."""
        self._pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return np.array([m.translation for m in self.data.oMi])

    def _tool_position(self, q) -> np.ndarray:
        """Tool-tip position (m) at q: FK and the tool frame only (no geometry placements)."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, q)
        return np.array(pin.updateFramePlacement(self.model, self.data, self.robot.tool_id).translation)

    def _centre(self) -> np.ndarray:
        cone = self.run.cone
        rim = cone.opening_centre + cone.opening_radius * cone.x_axis
        pts = np.vstack([self._start_points, cone.origin, cone.opening_centre, rim])
        return 0.5 * (pts.min(axis=0) + pts.max(axis=0))

    def _radius(self) -> float:
        pts = np.vstack([self._start_points, self.run.cone.origin])
        return float(np.linalg.norm(pts - self.centre, axis=1).max()) + self.run.cone.opening_radius

    # ------------------------------------------------------------------ drawing
    def _draw(self) -> None:
        import meshcat.geometry as g

        vis, run, cone, opt = self.vis, self.run, self.run.cone, self.options
        shift = _translation(-self.centre)
        vis.set_transform(shift)
        vis["/Axes"].set_transform(shift @ np.diag([0.1, 0.1, 0.1, 1.0]))  # world axes at the base, 5 cm long
        vis["/Grid"].set_property("visible", False)
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [0.86, 0.88, 0.91])

        def translucent(colour, opacity):
            return g.MeshLambertMaterial(color=colour, opacity=opacity, transparent=True, depthWrite=False)

        bottom = cone.radius_at_depth(cone.height)
        vis[PATHS["cone"]].set_object(
            g.Cylinder(cone.height, radiusTop=cone.opening_radius, radiusBottom=float(bottom)), translucent(COLOURS["cone"], 0.45)
        )
        vis[PATHS["cone"]].set_transform(_pose(cone.rotation, cone.opening_centre - 0.5 * cone.height * cone.z_axis) @ _Y_UP)
        vis[PATHS["section"]].set_object(
            g.Cylinder(0.0005, radius=cone.section_radius), g.MeshLambertMaterial(color=COLOURS["section"], opacity=0.8)
        )
        vis[PATHS["section"]].set_transform(_pose(cone.rotation, cone.origin) @ _Y_UP)
        self._line(PATHS["opening"], cone.circle("opening"), COLOURS["opening"], loop=True)
        vis[PATHS["clearance_sphere"]].set_object(g.Sphere(cone.sphere_radius), translucent(COLOURS["clearance_sphere"], 0.12))
        vis[PATHS["clearance_sphere"]].set_transform(_translation(cone.origin))
        vis[PATHS["clearance_sphere"]].set_property("visible", bool(opt.show_sphere))
        self._draw_patient(g)
        self._line(PATHS["desired"], run.p_desired[self.path_samples], COLOURS["desired"])
        achieved = np.array([self._tool_position(run.q[k]) for k in self.path_samples])
        self._line(PATHS["achieved"], achieved, COLOURS["achieved"])
        length = opt.tool_axis_length or cone.height
        tips = run.p_desired[self.axis_samples]
        tails = tips - length * run.R_desired[self.axis_samples][:, :, 2]
        self._line(PATHS["tool_axes"], np.stack([tails, tips], axis=1).reshape(-1, 3), COLOURS["tool_axes"], segments=True)
        for key in ("o_s", "tool", "frame6"):
            vis[PATHS[key]].set_object(g.triad(opt.triad_scale))
        vis[PATHS["o_s"]].set_transform(_pose(cone.rotation, cone.origin))
        if self.safety is not None:
            vis[PATHS["witness"]].set_object(g.Cylinder(1.0, radius=0.0007), g.MeshLambertMaterial(color=COLOURS["witness"]))
            red = g.MeshLambertMaterial(color=COLOURS["violation"], opacity=0.9, transparent=True)
            for obj in self.visual_model.geometryObjects:
                shape = self._viz.loadPrimitive(obj)
                if shape is None:
                    continue
                node = vis[f"{PATHS['visuals']}/{obj.name}/violation"]
                node.set_object(shape, red)
                node.set_transform(np.diag([1.15, 1.15, 1.15, 1.0]))
                node.set_property("visible", False)
        vis[ARM].set_property("visible", bool(opt.show_arm))
        vis[f"{ROOT}/cavity"].set_property("visible", bool(opt.show_cavity))
        self._camera()
        self.display(0)

    def _draw_patient(self, g) -> None:
        from .collisions import PatientModel

        patient = self.safety.patient if self.safety is not None else PatientModel.for_cone(self.run.cone, self.run.patient)
        head = self.vis[PATHS["head"]]
        head.set_object(
            g.Ellipsoid(patient.semi_axes),
            g.MeshLambertMaterial(color=COLOURS["head"], opacity=0.22, transparent=True, depthWrite=False),
        )
        head.set_transform(_pose(patient.rotation, patient.centre))
        head.set_property("visible", bool(self.options.show_head))
        if patient.table_centre is not None:
            table = self.vis[PATHS["table"]]
            table.set_object(g.Box(patient.table_size), g.MeshLambertMaterial(color=COLOURS["table"], opacity=0.5))
            table.set_transform(_translation(patient.table_centre))

    def _line(self, path: str, points: np.ndarray, colour: int, loop: bool = False, segments: bool = False) -> None:
        import meshcat.geometry as g

        kind = g.LineSegments if segments else (g.LineLoop if loop else g.Line)
        geometry = g.PointsGeometry(np.ascontiguousarray(points, dtype=np.float32).T)
        self.vis[path].set_object(kind(geometry, g.LineBasicMaterial(color=colour, linewidth=2)))

    def _camera(self) -> None:
        fov = np.deg2rad(75.0)
        distance = 1.4 * self._radius() / np.sin(0.5 * fov)
        towards_cone = self.run.cone.opening_centre - self._start_points[1]
        horizontal = np.array([towards_cone[0], towards_cone[1], 0.0])
        norm = float(np.linalg.norm(horizontal))
        horizontal = horizontal / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        side = np.cross([0.0, 0.0, 1.0], horizontal)
        view = side + 0.9 * np.array([0.0, 0.0, 1.0]) - 0.5 * horizontal
        dx, dy, dz = distance * view / np.linalg.norm(view)
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [float(dx), float(dz), float(-dy)])

    # ------------------------------------------------------------------ state
    def _frame_state(self, f: int) -> dict:
        """Transforms and visibilities of animation frame f."""
        k = int(self.frames[f])
        state = {"transforms": self.poses(self.run.q[k]), "visible": {}}
        if self.safety is not None:
            a, b = self.safety.witness[f]
            state["transforms"][PATHS["witness"]] = _segment_transform(a, b)
            for g, name in enumerate(self.visual_names):
                state["visible"][f"{PATHS['visuals']}/{name}/violation"] = bool(self.safety.violated[f, g])
        return state

    def display(self, f: int) -> None:
        """Show animation frame f (sample ``frames[f]``) in the viewer."""
        f = int(f)
        if not -len(self.frames) <= f < len(self.frames):
            raise InvalidInput("no such animation frame", field="frame", value=f, expected=f"0..{len(self.frames) - 1}")
        state = self._frame_state(f % len(self.frames))
        for path, T in state["transforms"].items():
            self.vis[path].set_transform(T)
        for path, shown in state["visible"].items():
            self.vis[path].set_property("visible", shown)

    def play(self, speed: float | None = None, frames: slice | None = None) -> float:
        """Replay the run live in the viewer at ``speed`` run seconds per second; returns the wall time (s)."""
        speed = finite_number(speed if speed is not None else self.options.speed, "speed", positive=True)
        period = self.options.speed / (self.options.fps * speed)
        start = time.perf_counter()
        for n, f in enumerate(range(len(self.frames))[frames or slice(None)]):
            delay = start + n * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.display(f)
        return time.perf_counter() - start

    def animation(self):
        """The run as a meshcat ``Animation`` (one frame per 1/fps s, see the module docstring)."""
        from meshcat.animation import Animation, AnimationClip, AnimationTrack
        from scipy.spatial.transform import Rotation

        fps = self.options.fps
        states = [self._frame_state(f) for f in range(len(self.frames))]
        frames = list(range(len(states)))
        anim = Animation(default_framerate=fps)
        for path in states[0]["transforms"]:
            T = np.array([s["transforms"][path] for s in states])
            scale = np.linalg.norm(T[:, :3, :3], axis=1)
            quat = Rotation.from_matrix(T[:, :3, :3] / scale[:, None, :]).as_quat()  # x, y, z, w as three.js
            tracks = {
                "position": AnimationTrack("position", "vector3", frames, T[:, :3, 3].tolist()),
                "quaternion": AnimationTrack("quaternion", "quaternion", frames, quat.tolist()),
            }
            if not np.allclose(scale, scale[0]):
                tracks["scale"] = AnimationTrack("scale", "vector3", frames, scale.tolist())
            anim.clips[self.vis[path].path] = AnimationClip(tracks, fps=fps)
        for path in states[0]["visible"]:
            shown = [s["visible"][path] for s in states]
            if any(shown):
                track = AnimationTrack("visible", "boolean", frames, shown)
                anim.clips[self.vis[path].path] = AnimationClip({"visible": track}, fps=fps)
        return anim

    def bake(self, play: bool = True) -> None:
        """Send the animation to the viewer: the browser (and a saved page) replays it."""
        self.vis.set_animation(self.animation(), play=play, repetitions=1)

    def legend_html(self) -> str:
        """The page's legend: task name, rows of ``run.info``, colours, the collision summary."""

        def swatch(key, label):
            return f'<span style="color:#{COLOURS[key]:06x}">&#9632;</span> {html_lib.escape(label)}'

        rows = [f"<b>{html_lib.escape(self.run.name)}</b>"]
        rows += [f"{html_lib.escape(k)}: {html_lib.escape(v)}" for k, v in self.run.info]
        if self.run.failure:
            rows.append(f'<span style="color:#c00">stopped: {html_lib.escape(self.run.failure)}</span>')
        if self.safety is not None:
            f = int(np.argmin(self.safety.distance))
            a, b = self.safety.pair[f]
            rows.append(
                f"closest pair {html_lib.escape(a)} - {html_lib.escape(b)}: {self.safety.distance[f] * 1e3:.2f} mm "
                f"at t = {self.run.t[self.frames[f]]:.4g} s (margin {self.safety.margin * 1e3:g} mm)"
            )
        rows += [
            swatch("cone", "cone (r_b, r_s, h_c)"),
            swatch("clearance_sphere", "clearance sphere s_cl"),
            swatch("desired", "desired path"),
            swatch("achieved", "achieved path"),
            swatch("tool_axes", "desired tool axes"),
            swatch("witness", "closest-pair witness"),
            swatch("violation", "link within the margin"),
        ]
        return "<br>".join(rows)

    def static_html(self) -> str:
        """The self-contained page (meshcat's viewer, the scene, the animation, the legend)."""
        page = self.vis.static_html()
        title = html_lib.escape(f"robosculpt - {self.run.name}")
        page = page.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)
        return page.replace("</body>", self.legend_div() + "\n</body>", 1)

    def legend_div(self) -> str:
        """:meth:`legend_html` in a box at the bottom left that lets the mouse through to the viewer."""
        return (
            '<div id="robosculpt-legend" style="position:absolute;left:8px;bottom:8px;padding:6px 9px;'
            "background:rgba(255,255,255,0.85);font:12px/1.45 sans-serif;border-radius:4px;"
            f'pointer-events:none;z-index:10">{self.legend_html()}</div>'
        )


# ------------------------------------------------------------------------------------ one-shot helpers
@dataclass(frozen=True)
class SceneExport:
    """What :func:`export_html` wrote: the file, its size, the animation frames and path vertices."""

    path: Path
    bytes: int
    frames: int
    path_vertices: int
    duration_s: float
    seconds: float


def export_html(robot: Robot, run: RunView, path: str | os.PathLike, options: SceneOptions | None = None) -> SceneExport:
    """Write the scene with its baked animation as one HTML file that opens offline (atomic write)."""
    from .dh import atomic_write_text

    start = time.perf_counter()
    path = Path(path)
    with MeshcatServer() as server:
        scene = Scene(server.visualizer(), robot, run, options)
        scene.bake(play=True)
        page = scene.static_html()
    atomic_write_text(path, page)
    duration = len(scene.frames) / scene.options.fps
    return SceneExport(
        path, len(page.encode()), len(scene.frames), len(scene.path_samples), duration, time.perf_counter() - start
    )


def play(visualizer, robot: Robot, run: RunView, options: SceneOptions | None = None, speed: float | None = None) -> Scene:
    """Draw the scene in a live viewer and replay ``run`` in it (``speed`` run seconds per second); returns the scene."""
    scene = Scene(visualizer, robot, run, options)
    scene.play(speed)
    return scene


def serve(
    robot: Robot,
    run: RunView,
    options: SceneOptions | None = None,
    seconds: float | None = None,
    on_ready=None,
) -> None:
    """Serve the scene live on 127.0.0.1 until ``seconds`` pass (None: until interrupted), then stop the server.

    ``on_ready(server, scene)`` is called once the scene is loaded (e.g. to print the URL).
    """
    with MeshcatServer() as server:
        scene = Scene(server.visualizer(), robot, run, options)
        scene.bake(play=True)
        server.set_legend(scene.legend_div())
        if on_ready is not None:
            on_ready(server, scene)
        deadline = None if seconds is None else time.monotonic() + float(seconds)
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.1 if deadline is None else max(0.0, min(0.1, deadline - time.monotonic())))


# ------------------------------------------------------------------------------------ reading pages back
_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')
_EXT = {0x12: np.uint8, 0x15: np.int32, 0x16: np.uint32, 0x17: np.float32}


def read_static_html(page: str | os.PathLike) -> dict[str, dict]:
    """Decode a saved meshcat page into its nodes: ``{path: {"object", "transform", "properties", "animation"}}``.

    ``object`` is the three.js JSON of ``set_object`` (typed arrays as numpy arrays),
    ``transform`` the 4x4 matrix of ``set_transform``, ``properties`` a dict of
    ``set_property`` values; the key ``""`` holds ``animation`` (the clips by path).
    """
    import umsgpack

    text = page if isinstance(page, str) and "<html" in page[:2000].lower() else Path(page).read_text(encoding="utf-8")
    handlers = {code: (lambda ext, dt=dt: np.frombuffer(ext.data, dtype=dt)) for code, dt in _EXT.items()}
    nodes: dict[str, dict] = {}
    for blob in _COMMAND.findall(text):
        cmd = umsgpack.unpackb(base64.b64decode(blob), ext_handlers=handlers)
        kind = cmd["type"]
        path = cmd.get("path", "").strip("/")
        if path.startswith("meshcat/"):
            path = path[len("meshcat/") :]
        node = nodes.setdefault(path, {"object": None, "transform": None, "properties": {}, "animation": None})
        if kind == "set_object":
            node["object"] = cmd["object"]
        elif kind == "set_transform":
            node["transform"] = np.array(cmd["matrix"], dtype=float).reshape(4, 4).T
        elif kind == "set_property":
            node["properties"][cmd["property"]] = cmd["value"]
        elif kind == "set_animation":
            clips = {}
            for a in cmd["animations"]:
                p = a["path"].strip("/")
                clips[p[len("meshcat/") :] if p.startswith("meshcat/") else p] = a["clip"]
            node["animation"] = clips
    return nodes
