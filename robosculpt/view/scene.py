"""The meshcat scene: arm, cavity, clearance sphere, head, paths, frames and animation.

The arm is drawn by Pinocchio's ``MeshcatVisualizer`` from the URDF's visual
geometry; this module adds, under the meshcat path ``/meshcat/robosculpt``:

==============================  ===============================================================
``cavity/cone``                 the cone (4.1.1): opening radius r_b, radius at depth h_c, height h_c
``cavity/section``              the section disc of radius r_s at o_s
``cavity/opening``              the opening circle (radius r_b, at o_b)
``cavity/clearance_sphere``     the sphere of radius s_cl (4.21) around o_s (toggle in the GUI)
``patient/head``                the head ellipsoid of :mod:`robosculpt.analysis.collisions`, translucent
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

What is drawn of the cavity, the patient, the paths and the section frame is the scene description
of :mod:`robosculpt.view.scene_items` (:meth:`Scene.items`), sent by :mod:`robosculpt.view.meshcat_draw`;
the studio's viser scene draws the same description. The arm, its animation and the collision
visuals are this module's own. The node paths and colours are in :mod:`robosculpt.view.nodes`;
:mod:`robosculpt.view.static_page` writes the self-contained page and serves the
scene live through :mod:`robosculpt.view.meshcat_server`.
"""

from __future__ import annotations

import html as html_lib
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .._validate import finite_number
from ..errors import InvalidInput
from ..model.robot import Robot
from .meshcat_draw import draw_items
from .nodes import ARM, COLOURS, PATHS, ROOT, segment_transform, translation
from .run_view import RunView, SceneOptions, decimate
from .safety import SafetyTrack
from .scene_items import Item, achieved_item, cavity_items, desired_items, patient_items, section_frame_item, tool_axes_item

__all__ = ["Scene", "FrameState", "MAX_FRAMES"]

#: Most animation frames a scene bakes (the Task 1 page has 1201 and weighs 3.6 MB).
MAX_FRAMES = 20_000


@dataclass(frozen=True)
class FrameState:
    """One animation frame: the world 4x4 transform of each moving node and the visibility of each toggled one, by path."""

    transforms: dict[str, np.ndarray]
    visible: dict[str, bool]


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

    def __init__(self, visualizer: Any, robot: Robot, run: RunView, options: SceneOptions | None = None) -> None:
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        self._pin = pin
        self.vis = visualizer
        self.robot = robot
        self.run = run
        self.options = options or SceneOptions()
        self.model = robot.model
        self.data = robot.model.createData()
        self.visual_model = robot.geometry("visual")
        self.visual_data = pin.GeometryData(self.visual_model)
        self.visual_names = [o.name for o in self.visual_model.geometryObjects]
        self._frame6 = robot.model.getFrameId("frame6") if robot.model.existFrame("frame6") else robot.tool_id
        self.frames = self._frame_samples()
        self.path_samples = decimate(run.n, self.options.path_points)
        self.axis_samples = np.unique(np.linspace(0, run.n - 1, self.options.tool_axes).round().astype(int))
        self.safety = SafetyTrack(robot, run, self.visual_names, self.frames) if self.options.collisions else None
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
        if count > MAX_FRAMES:
            raise InvalidInput(
                "too many animation frames (duration * fps / speed)",
                field="fps",
                value=count,
                expected=f"at most {MAX_FRAMES} (lower --fps or raise --speed)",
            )
        times = t[0] + step * np.arange(count)
        idx = np.clip(np.searchsorted(t, times), 0, t.shape[0] - 1)
        prev = np.clip(idx - 1, 0, None)
        idx = np.where(np.abs(t[prev] - times) <= np.abs(t[idx] - times), prev, idx)
        return np.r_[idx, t.shape[0] - 1] if idx[-1] != t.shape[0] - 1 else idx

    def poses(self, q: npt.ArrayLike) -> dict[str, np.ndarray]:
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

    def _joint_origins(self, q: npt.ArrayLike) -> np.ndarray:
        """World positions (m) of the joint frames at q, (njoints, 3); row 0 is the world origin."""
        self._pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return np.array([m.translation for m in self.data.oMi])

    def _tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool-tip position (m) at q: FK and the tool frame only (no geometry placements)."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, q)
        return np.array(pin.updateFramePlacement(self.model, self.data, self.robot.tool_id).translation)

    def _centre(self) -> np.ndarray:
        cone = self.run.cone
        pts = [self._start_points]
        if cone is not None:
            pts += [cone.origin[None], cone.opening_centre[None], (cone.opening_centre + cone.opening_radius * cone.x_axis)[None]]
        else:
            pts.append(self._tool_position(self.run.q[0])[None])
        stacked = np.vstack(pts)
        return 0.5 * (stacked.min(axis=0) + stacked.max(axis=0))

    def _radius(self) -> float:
        cone = self.run.cone
        pts = np.vstack([self._start_points] + ([cone.origin[None]] if cone is not None else []))
        return float(np.linalg.norm(pts - self.centre, axis=1).max()) + (cone.opening_radius if cone is not None else 0.05)

    def items(self) -> list[Item]:
        """The scene's description (:mod:`robosculpt.view.scene_items`): the cavity, the patient, the paths
        through the kept samples, the tool axes and the section frame, in world coordinates (m)."""
        run, cone, opt = self.run, self.run.cone, self.options
        patient = self.safety.patient if self.safety is not None else run.patient_model()
        items = cavity_items(cone, run.meshes, opt.show_sphere) + patient_items(patient, opt.show_head)
        keep = self.path_samples
        if run.p_desired is not None:
            items += desired_items(run.p_desired[keep], None if run.layers is None else run.layers[keep])
        items.append(achieved_item(np.array([self._tool_position(run.q[k]) for k in keep])))
        if run.p_desired is not None and run.R_desired is not None:
            length = opt.tool_axis_length or (cone.height if cone is not None else 0.06)
            items.append(tool_axes_item(run.p_desired[self.axis_samples], run.R_desired[self.axis_samples][:, :, 2], length))
        if cone is not None:
            items.append(section_frame_item(cone, opt.triad_scale))
        return items + list(run.extras)

    # ------------------------------------------------------------------ drawing
    def _draw(self) -> None:
        import meshcat.geometry as g

        vis, opt = self.vis, self.options
        shift = translation(-self.centre)
        vis.set_transform(shift)
        vis["/Axes"].set_transform(shift @ np.diag([0.1, 0.1, 0.1, 1.0]))  # world axes at the base, 5 cm long
        vis["/Grid"].set_property("visible", False)
        vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
        vis["/Background"].set_property("bottom_color", [0.86, 0.88, 0.91])

        draw_items(vis, self.items())
        for key in ("tool", "frame6"):  # the moving triads: posed by display()
            vis[PATHS[key]].set_object(g.triad(opt.triad_scale))
        if self.safety is not None:
            self._draw_violations(g)
        vis[ARM].set_property("visible", bool(opt.show_arm))
        vis[f"{ROOT}/cavity"].set_property("visible", bool(opt.show_cavity))
        self._camera()
        self.display(0)

    def _draw_violations(self, g: Any) -> None:
        """The witness segment and a red copy of every link (shown while it is within the margin)."""
        vis = self.vis
        vis[PATHS["witness"]].set_object(g.Cylinder(1.0, radius=0.0007), g.MeshLambertMaterial(color=COLOURS["witness"]))
        red = g.MeshLambertMaterial(color=COLOURS["violation"], opacity=0.9, transparent=True)
        for obj in self.visual_model.geometryObjects:
            with warnings.catch_warnings():  # a mesh format meshcat cannot load gets no red copy, silently
                warnings.simplefilter("ignore")
                shape = self._viz.loadPrimitive(obj)  # primitives (the generated links' cylinders) first
                if shape is None and not obj.meshPath.lower().endswith(".dae"):  # COLLADA carries its own materials
                    shape = self._viz.loadMeshFromFile(obj)
            if shape is None:
                continue
            node = vis[f"{PATHS['visuals']}/{obj.name}/violation"]
            node.set_object(shape, red)
            node.set_transform(np.diag([1.15, 1.15, 1.15, 1.0]))
            node.set_property("visible", False)

    def _camera(self) -> None:
        fov = np.deg2rad(75.0)
        distance = 1.4 * self._radius() / np.sin(0.5 * fov)
        target = self.run.cone.opening_centre if self.run.cone is not None else self._tool_position(self.run.q[0])
        towards_cone = target - self._start_points[1]
        horizontal = np.array([towards_cone[0], towards_cone[1], 0.0])
        norm = float(np.linalg.norm(horizontal))
        horizontal = horizontal / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        side = np.cross([0.0, 0.0, 1.0], horizontal)
        view = side + 0.9 * np.array([0.0, 0.0, 1.0]) - 0.5 * horizontal
        dx, dy, dz = distance * view / np.linalg.norm(view)
        self.vis["/Cameras/default"].set_transform(np.eye(4))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [float(dx), float(dz), float(-dy)])

    # ------------------------------------------------------------------ state
    def _frame_state(self, f: int) -> FrameState:
        """Transforms and visibilities of animation frame f."""
        k = int(self.frames[f])
        state = FrameState(self.poses(self.run.q[k]), {})
        if self.safety is not None:
            a, b = self.safety.witness[f]
            state.transforms[PATHS["witness"]] = segment_transform(a, b)
            for g, name in enumerate(self.visual_names):
                state.visible[f"{PATHS['visuals']}/{name}/violation"] = bool(self.safety.violated[f, g])
        return state

    def display(self, f: int) -> None:
        """Show animation frame f (sample ``frames[f]``) in the viewer."""
        f = int(f)
        if not -len(self.frames) <= f < len(self.frames):
            raise InvalidInput("no such animation frame", field="frame", value=f, expected=f"0..{len(self.frames) - 1}")
        state = self._frame_state(f % len(self.frames))
        for path, T in state.transforms.items():
            self.vis[path].set_transform(T)
        for path, shown in state.visible.items():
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

    def animation(self) -> Any:
        """The run as a meshcat ``Animation`` (one frame per 1/fps s, see the module docstring)."""
        from meshcat.animation import Animation, AnimationClip, AnimationTrack
        from scipy.spatial.transform import Rotation

        fps = self.options.fps
        states = [self._frame_state(f) for f in range(len(self.frames))]
        frames = list(range(len(states)))
        anim = Animation(default_framerate=fps)
        for path in states[0].transforms:
            T = np.array([s.transforms[path] for s in states])
            scale = np.linalg.norm(T[:, :3, :3], axis=1)
            quat = Rotation.from_matrix(T[:, :3, :3] / scale[:, None, :]).as_quat()  # x, y, z, w as three.js
            tracks = {
                "position": AnimationTrack("position", "vector3", frames, T[:, :3, 3].tolist()),
                "quaternion": AnimationTrack("quaternion", "quaternion", frames, quat.tolist()),
            }
            if not np.allclose(scale, scale[0]):
                tracks["scale"] = AnimationTrack("scale", "vector3", frames, scale.tolist())
            anim.clips[self.vis[path].path] = AnimationClip(tracks, fps=fps)
        for path in states[0].visible:
            shown = [s.visible[path] for s in states]
            if any(shown):
                track = AnimationTrack("visible", "boolean", frames, shown)
                anim.clips[self.vis[path].path] = AnimationClip({"visible": track}, fps=fps)
        return anim

    def bake(self, play: bool = True) -> None:
        """Send the animation to the viewer: the browser (and a saved page) replays it."""
        self.vis.set_animation(self.animation(), play=play, repetitions=1)

    def legend_html(self) -> str:
        """The page's legend: task name, rows of ``run.info``, colours, the collision summary."""

        def swatch(key: str, label: str) -> str:
            colours = COLOURS[key] if isinstance(COLOURS[key], tuple) else (COLOURS[key],)
            marks = "".join(f'<span style="color:#{c:06x}">&#9632;</span>' for c in colours)
            return f"{marks} {html_lib.escape(label)}"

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
        task = self.run.cone is not None
        keys = [("cone", "cone (r_b, r_s, h_c)"), ("clearance_sphere", "clearance sphere s_cl"), ("desired", "desired path")]
        if self.run.meshes:
            keys = [("cone", "cavity"), ("critical", "critical structures"), ("desired", "desired path")]
        keys = (keys if task else []) + [("achieved", "achieved path")] + ([("tool_axes", "desired tool axes")] if task else [])
        if any(getattr(item, "key", "") == "residual" for item in self.run.extras):
            keys += [("removed", "removed volume (cut)"), ("residual", "residual material: thin (cyan) .. thick (violet)")]
        keys += [("witness", "closest-pair witness"), ("violation", "link within the margin")]
        rows += [swatch(key, label) for key, label in keys]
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
