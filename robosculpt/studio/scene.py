"""The studio's 3-D scene in viser: the arm, the cavity and the patient on a placement gizmo, the paths.

The cavity, the patient and the paths are the scene description of :mod:`robosculpt.view.scene_items`
(the one the meshcat page draws, same shapes, colours and opacities), drawn by
:mod:`robosculpt.studio.viser_draw`; the arm and the gizmo are the studio's own.

Scene tree (viser names; a task's items are ``/placement/KEY`` or ``/placement/KEY_PART``):

================================  ===========================================================
``/arm/<geometry>``               the URDF's visual geometry (primitives, or meshes read with trimesh),
                                  posed by Pinocchio's FK + geometry placements at q
``/placement``                    transform gizmo at the section frame (o_s, R_s): dragging it moves
                                  everything below it together (the task's placement)
``/placement/cone``, ``section``,  a cone cavity (4.1.1): the frustum, the section disc, the opening
``opening``, ``clearance_sphere``  circle, the clearance sphere s_cl (4.21), in the section frame
``/placement/cavity_0_NAME``,     a mesh cavity and its critical structures (instead of the cone)
``critical_I_NAME``
``/placement/head``, ``table``    the patient (:class:`~robosculpt.task.PatientModel`) placed at the cavity
``/placement/desired[_layer_K]``  the desired tool-tip path p_d, one line a layer for a mesh task
``/achieved``                     the achieved tool-tip path of the last run (world frame)
``/tool``                         a triad at the tool frame
================================  ===========================================================

viser's world is z-up, as the robot's, so no axis change is needed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import schema
from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec
from ..task.patient import PatientModel
from ..view.nodes import pose
from ..view.run_view import decimate
from ..view.scene_items import Item, achieved_item, cavity_items, desired_items, patient_items
from .viser_draw import draw_items, node_name, wxyz

if TYPE_CHECKING:
    import viser

__all__ = ["StudioScene", "task_items", "cavity_meshes", "PATH_POINTS", "PLACEMENT"]

#: Most vertices of a path line.
PATH_POINTS = 1500
#: The placement gizmo's node: the task's items hang below it, in the section frame.
PLACEMENT = "/placement"


def _matrix(q: np.ndarray) -> np.ndarray:
    import viser.transforms as tf

    return np.asarray(tf.SO3(np.asarray(q, dtype=float)).as_matrix())


def cavity_meshes(spec: AnyTaskSpec) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices, faces) of a task's mesh cavity and its critical structures (world, m); [] for a cone."""
    cavity = getattr(spec, "cavity", None) or getattr(spec, "mesh", None)
    return [] if cavity is None else list(cavity.meshes())


def task_items(spec: AnyTaskSpec) -> list[Item]:
    """What the studio draws of a task (world, m): its cavity, the patient placed at it, and the desired path
    of a preview sampled at most at 50 Hz (at most :data:`PATH_POINTS` vertices)."""
    cone = spec.cone
    preview = spec.with_rate(min(spec.rate, 50.0)).sample(check=False)
    keep = decimate(preview.p.shape[0], PATH_POINTS)
    layers = preview.extras[schema.LAYER][keep] if schema.LAYER in preview.extras else None
    return (
        cavity_items(cone, cavity_meshes(spec))
        + patient_items(PatientModel.for_cone(cone, spec.patient))
        + desired_items(preview.p[keep], layers)
    )


class StudioScene:
    """The scene of one viser server.

    Args:
        server: A ``viser.ViserServer``.
        robot: The robot to draw.
        spec: The task (its cavity and patient), or None for the arm alone.
    """

    def __init__(self, server: viser.ViserServer, robot: Robot, spec: AnyTaskSpec | None) -> None:
        import pinocchio as pin

        self._pin = pin
        self.server = server
        self._meshes: dict[str, Any] = {}
        self._handles: list[viser.SceneNodeHandle] = []
        self.robot = robot
        self.spec = spec
        self.gizmo: viser.TransformControlsHandle | None = None
        self._achieved: viser.SceneNodeHandle | None = None
        self.task_nodes: dict[str, viser.SceneNodeHandle] = {}
        server.scene.set_up_direction("+z")
        self.set_robot(robot)
        if spec is not None:
            self.set_task(spec)
        self._camera()

    # ------------------------------------------------------------------ the arm
    def set_robot(self, robot: Robot) -> None:
        """Draw ``robot``'s visual geometry (replacing the last one's)."""
        pin = self._pin
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.visual = robot.geometry("visual")
        self.visual_data = pin.GeometryData(self.visual)
        with self.server.atomic():
            for handle in self._handles:
                handle.remove()
            self._handles = [self._add(obj) for obj in self.visual.geometryObjects]

    def _add(self, obj: Any) -> viser.SceneNodeHandle:  # obj: a pinocchio GeometryObject (untyped)
        """One geometry object as a viser node (its pose is set by :meth:`pose`)."""
        scene, name, geom = self.server.scene, f"/arm/{obj.name}", obj.geometry
        r, g, b = (int(round(255 * c)) for c in np.asarray(obj.meshColor)[:3])
        colour = (r, g, b)
        kind = type(geom).__name__
        if kind == "Cylinder":
            return scene.add_cylinder(name, radius=float(geom.radius), height=2.0 * float(geom.halfLength), color=colour)
        if kind == "Box":
            v, f = _box(np.asarray(geom.halfSide, dtype=float))
            return scene.add_mesh_simple(name, v, f, color=colour, flat_shading=True)
        if kind in ("Sphere", "Capsule"):  # a capsule is drawn as its sphere: rare in a visual
            return scene.add_icosphere(name, radius=float(geom.radius), color=colour)
        mesh = self._mesh(str(obj.meshPath))
        if mesh is None:
            return scene.add_frame(name, show_axes=False)
        sx, sy, sz = (float(s) for s in np.asarray(obj.meshScale))
        return scene.add_mesh_trimesh(name, mesh, scale=(sx, sy, sz))

    def _mesh(self, path: str) -> Any:
        """A mesh file read with trimesh (cached), or None when it cannot be read."""
        if path not in self._meshes:
            try:
                import trimesh

                self._meshes[path] = trimesh.load(path, force="mesh")
            except Exception:  # a mesh the reader cannot load is left out, as in the meshcat scene
                self._meshes[path] = None
        return self._meshes[path]

    def pose(self, q: np.ndarray) -> None:
        """Place every link geometry and the tool triad at q (Pinocchio FK, one batch of messages)."""
        pin = self._pin
        q = np.asarray(q, dtype=float)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.visual, self.visual_data)
        with self.server.atomic():
            for handle, M in zip(self._handles, self.visual_data.oMg, strict=True):
                handle.position = np.asarray(M.translation)
                handle.wxyz = wxyz(M.rotation)
            tool = self.data.oMf[self.robot.tool_id]
            self.server.scene.add_frame(
                "/tool", axes_length=0.02, axes_radius=0.0015, position=tool.translation, wxyz=wxyz(tool.rotation)
            )

    def positions(self) -> dict[str, np.ndarray]:
        """World positions (m) of the drawn geometry nodes, by geometry name (what the browser shows)."""
        return {obj.name: np.asarray(h.position) for obj, h in zip(self.visual.geometryObjects, self._handles, strict=True)}

    # ------------------------------------------------------------------ the task
    def set_task(self, spec: AnyTaskSpec) -> None:
        """Draw the task's items (:func:`task_items`: cavity, clearance sphere, patient, desired path) on the
        placement gizmo at its section frame, replacing the last task's."""
        self.spec = spec
        cone = spec.cone
        scene = self.server.scene
        for handle in self.task_nodes.values():
            handle.remove()
        self.gizmo = scene.add_transform_controls(
            PLACEMENT, scale=0.08, position=cone.origin, wxyz=wxyz(cone.rotation), depth_test=False
        )
        self.task_nodes = draw_items(scene, task_items(spec), PLACEMENT, pose(cone.rotation, cone.origin))

    def on_placement(self, callback: Callable[[viser.TransformControlsEvent], None]) -> None:
        """Call ``callback`` whenever the placement gizmo is dragged."""
        if self.gizmo is None:
            raise RuntimeError("no task is drawn")
        self.gizmo.on_update(callback)

    def placement(self) -> tuple[np.ndarray, np.ndarray]:
        """(o_s (m), R_s) where the gizmo is now."""
        if self.gizmo is None:
            raise RuntimeError("no task is drawn")
        return np.asarray(self.gizmo.position, dtype=float), _matrix(self.gizmo.wxyz)

    def set_achieved(self, points: np.ndarray | None) -> None:
        """The achieved tool-tip path of a run (world, m, at most :data:`PATH_POINTS` vertices), or None to remove it."""
        if self._achieved is not None:
            self._achieved.remove()
            self._achieved = None
        if points is not None and len(points) >= 2:
            line = achieved_item(np.asarray(points)[decimate(len(points), PATH_POINTS)])
            self._achieved = draw_items(self.server.scene, [line])[node_name(line)]

    def _camera(self) -> None:
        """Look at the middle of the base and the cavity from the side and above."""
        pin = self._pin
        pin.forwardKinematics(self.model, self.data, self.robot.q_mid)
        base = np.asarray(self.data.oMi[1].translation) if self.model.njoints > 1 else np.zeros(3)
        target = self.spec.cone.origin if self.spec is not None else np.asarray(self.data.oMi[-1].translation)
        centre = 0.5 * (base + target)
        reach = max(0.5, 3.0 * float(np.linalg.norm(target - base)))
        camera = self.server.initial_camera
        camera.look_at = tuple(centre)
        camera.position = tuple(centre + reach * np.array([0.9, -1.2, 0.8]) / np.linalg.norm([0.9, -1.2, 0.8]))
        camera.up = (0.0, 0.0, 1.0)


def _box(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a box of half-sides ``half`` (m), centred."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * half
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return corners, faces
