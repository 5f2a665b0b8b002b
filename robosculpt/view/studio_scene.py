"""The studio's 3-D scene in viser: the arm, the cavity and the patient on a placement gizmo, the paths.

Scene tree (viser names):

==========================  =================================================================
``/arm/<geometry>``         the URDF's visual geometry (primitives, or meshes read with trimesh),
                            posed by Pinocchio's FK + geometry placements at q
``/placement``              transform gizmo at the section frame (o_s, R_s): dragging it moves
                            everything below it together (the task's placement)
``/placement/cone``         the cavity (4.1.1): :meth:`Cone.mesh`, in the section frame
``/placement/sphere``       the clearance sphere s_cl (4.21) around o_s
``/placement/head``         the head ellipsoid of :class:`~robosculpt.task.PatientModel`
``/placement/desired``      the desired tool-tip path p_d (section frame)
``/achieved``               the achieved tool-tip path of the last run (world frame)
``/tool``                   a triad at the tool frame
==========================  =================================================================

viser's world is z-up, as the robot's, so no axis change is needed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.robot import Robot
from ..task.arrays import AnyTaskSpec
from ..task.patient import PatientModel
from .nodes import COLOURS

__all__ = ["StudioScene", "rgb", "wxyz"]

#: Most vertices of a path line.
PATH_POINTS = 1500


def rgb(colour: int) -> tuple[int, int, int]:
    """0xRRGGBB as an (r, g, b) tuple of 0-255."""
    return ((colour >> 16) & 255, (colour >> 8) & 255, colour & 255)


def wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    import viser.transforms as tf

    return np.asarray(tf.SO3.from_matrix(np.asarray(R, dtype=float)).wxyz)


def _matrix(q: Any) -> np.ndarray:
    import viser.transforms as tf

    return np.asarray(tf.SO3(np.asarray(q, dtype=float)).as_matrix())


def cavity_meshes(spec: Any) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, vertices, faces) of a task's mesh cavity and its critical structures (world, m); [] for a cone."""
    cavity = getattr(spec, "cavity", None) or getattr(spec, "mesh", None)
    return [] if cavity is None else cavity.meshes()


def _polyline(points: np.ndarray) -> np.ndarray:
    """(N, 3) points as (N - 1, 2, 3) line segments, at most PATH_POINTS vertices."""
    stride = max(1, -(-points.shape[0] // PATH_POINTS))
    kept = np.vstack([points[::stride], points[-1:]])
    return np.stack([kept[:-1], kept[1:]], axis=1)


class StudioScene:
    """The scene of one viser server.

    Args:
        server: A ``viser.ViserServer``.
        robot: The robot to draw.
        spec: The task (its cavity and patient), or None for the arm alone.
    """

    def __init__(self, server: Any, robot: Robot, spec: AnyTaskSpec | None) -> None:
        import pinocchio as pin

        self._pin = pin
        self.server = server
        self._meshes: dict[str, Any] = {}
        self._handles: list[Any] = []
        self.robot = robot
        self.spec = spec
        self.gizmo: Any = None
        self._achieved: Any = None
        self._critical: list[Any] = []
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

    def _add(self, obj: Any) -> Any:
        """One geometry object as a viser node (its pose is set by :meth:`pose`)."""
        scene, name, geom = self.server.scene, f"/arm/{obj.name}", obj.geometry
        colour = tuple(int(round(255 * c)) for c in np.asarray(obj.meshColor)[:3])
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
        scale = tuple(float(s) for s in np.asarray(obj.meshScale))
        return scene.add_mesh_trimesh(name, mesh, scale=scale)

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
        """Draw the cavity, the clearance sphere, the head and the desired path on the placement gizmo."""
        self.spec = spec
        cone = spec.cone
        scene = self.server.scene
        self.gizmo = scene.add_transform_controls(
            "/placement", scale=0.08, position=cone.origin, wxyz=wxyz(cone.rotation), depth_test=False
        )
        local = lambda p: (np.asarray(p) - cone.origin) @ cone.rotation  # noqa: E731  world -> section frame
        for handle in self._critical:
            handle.remove()
        self._critical = []
        meshes = cavity_meshes(spec)
        if meshes:  # a mesh cavity: its mesh in the cone's place, the critical structures beside it
            (_, vertices, faces), critical = meshes[0], meshes[1:]
            for i, (_, v, f) in enumerate(critical):
                self._critical.append(
                    scene.add_mesh_simple(f"/placement/critical_{i}", local(v), f, color=rgb(COLOURS["critical"]), opacity=0.9)
                )
        else:
            vertices, faces = cone.mesh()
        scene.add_mesh_simple("/placement/cone", local(vertices), faces, color=rgb(COLOURS["cone"]), opacity=0.6, side="double")
        scene.add_icosphere(
            "/placement/sphere",
            radius=float(cone.sphere_radius),
            color=rgb(COLOURS["clearance_sphere"]),
            opacity=0.15,
            visible=not meshes,
        )
        head = PatientModel.for_cone(cone, spec.patient)
        scene.add_icosphere(
            "/placement/head",
            radius=1.0,
            scale=tuple(float(s) for s in head.semi_axes),
            position=local(head.centre),
            color=rgb(COLOURS["head"]),
            opacity=0.3,
        )
        preview = spec.with_rate(min(spec.rate, 50.0)).sample(check=False)
        scene.add_line_segments("/placement/desired", _polyline(local(preview.p)), rgb(COLOURS["desired"]), thickness=0.0008)

    def placement(self) -> tuple[np.ndarray, np.ndarray]:
        """(o_s (m), R_s) where the gizmo is now."""
        if self.gizmo is None:
            raise RuntimeError("no task is drawn")
        return np.asarray(self.gizmo.position, dtype=float), _matrix(self.gizmo.wxyz)

    def set_achieved(self, points: np.ndarray | None) -> None:
        """The achieved tool-tip path of a run (world, m), or None to remove it."""
        if self._achieved is not None:
            self._achieved.remove()
            self._achieved = None
        if points is not None and len(points) >= 2:
            self._achieved = self.server.scene.add_line_segments(
                "/achieved", _polyline(points), rgb(COLOURS["achieved"]), thickness=0.0008
            )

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
