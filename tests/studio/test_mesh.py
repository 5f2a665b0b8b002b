"""The studio with a mesh cavity (issues 14 and 16): the cavity and the nerve drawn, the placement moving them."""

from __future__ import annotations

import numpy as np
import pytest

from robosculpt.model.rotations import rot_x
from robosculpt.studio.scene import StudioScene
from robosculpt.studio.server import StudioServer
from robosculpt.task import load_spec


@pytest.fixture(scope="module")
def mastoid_spec():
    return load_spec("mastoid")


def test_the_studio_draws_the_mesh_cavity_and_its_critical_structure(mastoid_spec, robot):
    with StudioServer(port=8290) as studio_server:
        scene = StudioScene(studio_server.server, robot, mastoid_spec)
        cone = mastoid_spec.cone
        nerve = mastoid_spec.cavity.critical[0]
        critical = [name for name in scene.task_nodes if name.startswith("/placement/critical")]
        assert len(critical) == 1
        np.testing.assert_allclose(
            scene.task_nodes[critical[0]].vertices, (nerve.vertices - cone.origin) @ cone.rotation, atol=1e-6
        )  # in the section frame: the gizmo carries it
        assert "/placement/clearance_sphere" not in scene.task_nodes  # a mesh cavity has no clearance sphere
        scene.set_task(load_spec("task1"))  # a cone task again: the nerve goes, the cone comes
        assert not [name for name in scene.task_nodes if "critical" in name or "cavity" in name]
        assert {"/placement/cone", "/placement/clearance_sphere", "/placement/head"} <= set(scene.task_nodes)


def test_moving_a_mesh_cavity_moves_its_task_rigidly(mastoid_spec):
    spec = mastoid_spec.with_rate(50.0)
    c = spec.cone
    moved = spec.with_cone(origin=c.origin + np.array([0.0, 0.01, 0.02]), rotation=c.rotation @ rot_x(0.1))
    a, b = spec.sample(check=False), moved.sample(check=False)
    # the same task in the moved access frame: local positions, q7_d and clearances unchanged
    np.testing.assert_allclose(moved.cavity.to_local(b.p), spec.cavity.to_local(a.p), atol=1e-12)
    np.testing.assert_allclose(b.q7, a.q7, atol=1e-12)
    np.testing.assert_allclose(b.edge_clearance, a.edge_clearance, atol=1e-9)
    np.testing.assert_allclose(moved.cone.origin, c.origin + np.array([0.0, 0.01, 0.02]), atol=1e-12)
    # and the head follows the cavity (it is placed at the frame cone)
    wider = spec.with_cone(clearance_margin=0.020).sample(check=False)
    assert np.all(wider.q7 > a.q7)  # a larger c_cl puts frame 6 farther out


def test_the_studio_draws_a_mesh_head_where_its_file_puts_it(tmp_path, robot):
    """A ``[patient] kind = "mesh"`` head (issue 24) is drawn as that surface, not the ellipsoid: the head node's
    vertices, carried by the gizmo in the section frame, are the file's (opening frame, o_b and R_s) placed at the
    cavity, to viser's float32."""
    from scipy.spatial import cKDTree

    from tests.oracles.heads import opening_frame_ellipsoid, write_head_task

    head = opening_frame_ellipsoid(3)
    head.apply_translation([0.004, -0.003, 0.0])  # off the default ellipsoid's place: the file's own vertices count
    spec = load_spec(write_head_task(tmp_path, head))
    cone = spec.cone
    with StudioServer(port=8296) as studio_server:
        scene = StudioScene(studio_server.server, robot, spec)
        drawn = cone.origin + np.asarray(scene.task_nodes["/placement/head"].vertices, dtype=float) @ cone.rotation.T
    expected = cone.opening_centre + np.asarray(head.vertices) @ cone.rotation.T
    assert len(drawn) == len(expected)
    assert cKDTree(expected).query(drawn)[0].max() < 1e-7
    assert cKDTree(drawn).query(expected)[0].max() < 1e-7
