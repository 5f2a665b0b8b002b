"""One scene description (robosculpt.view.scene_items), two renderers: the meshcat page and the studio's viser scene.

The description's shapes are checked against the cone's own geometry (Cone.radius_at_depth, the
task's semi-axes, the mesh cavity's file); then what reaches each renderer is read back from the
renderer itself (the meshcat page's decoded commands, the viser server's node handles) and compared
with that same geometry and colour, so a renderer that decided a shape or a colour on its own fails.
"""

from __future__ import annotations

import numpy as np
import pytest

from robosculpt import schema
from robosculpt.task import TaskSpec, load_spec
from robosculpt.view import COLOURS, PATHS, RunView, SceneOptions, export_html, read_static_html
from robosculpt.view.scene_items import Cylinder, Ellipsoid, Mesh, Polyline, cavity_items, patient_items


def test_a_cylinder_tessellates_onto_its_frustum():
    """Every vertex of Cylinder.mesh lies on the frustum its radii and height define (the linear wall)."""
    rng = np.random.default_rng(22)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, rng.normal(size=3)
    c = Cylinder("cone", 0.06, 0.03, 0.01, T, None)  # type: ignore[arg-type]
    v, f = c.mesh(segments=24)
    local = (v - T[:3, 3]) @ R
    z, r = local[:, 2], np.linalg.norm(local[:, :2], axis=1)
    wall = r > 1e-12  # the two cap centres are on the axis
    assert np.allclose(r[wall], 0.01 + (0.03 - 0.01) * (z[wall] + 0.03) / 0.06, atol=1e-12)
    assert z.max() == pytest.approx(0.03, abs=1e-12) and z.min() == pytest.approx(-0.03, abs=1e-12)
    assert f.shape == (4 * 24, 3) and f.min() == 0 and f.max() == len(v) - 1


def test_a_loop_closes_and_segments_pair_up():
    p = np.arange(12.0).reshape(4, 3)
    loop = Polyline("opening", p, None, "loop").segments()  # type: ignore[arg-type]
    assert loop.shape == (4, 2, 3) and np.array_equal(loop[-1], [p[3], p[0]])
    assert Polyline("tool_axes", p, None, "segments").segments().shape == (2, 2, 3)  # type: ignore[arg-type]


def _still_run(spec: TaskSpec, robot) -> RunView:
    """The task's samples with the arm held at q_mid: a run view without an IK run."""
    task = spec.with_rate(5.0).sample(check=False)
    meshes = tuple(spec.cavity.meshes()) if hasattr(spec, "cavity") else ()
    layers = task.extras.get(schema.LAYER)
    q = np.tile(robot.q_mid, (task.t.shape[0], 1))
    return RunView(spec.name, task.t, q, task.p, task.R, task.cone, dict(spec.patient), meshes=meshes, layers=layers)


@pytest.fixture(scope="module")
def drawn(robot, tmp_path_factory):
    """For Task 1 and the mastoid: (spec, the meshcat page's nodes, the studio scene's node handles)."""
    from robosculpt.studio.scene import StudioScene
    from robosculpt.studio.server import StudioServer

    out = {}
    folder = tmp_path_factory.mktemp("one_scene")
    with StudioServer(port=8295) as server:
        for name in ("task1", "mastoid"):
            spec = load_spec(name)
            export_html(robot, _still_run(spec, robot), folder / f"{name}.html", SceneOptions(collisions=False, fps=1.0))
            out[name] = spec, read_static_html(folder / f"{name}.html"), dict(StudioScene(server.server, robot, spec).task_nodes)
    return out


def _rgb(colour: int) -> tuple[int, int, int]:
    return (colour >> 16) & 255, (colour >> 8) & 255, colour & 255


@pytest.mark.subprocess
def test_both_renderers_draw_the_cone_of_the_description(drawn):
    spec, nodes, viser = drawn["task1"]
    cone = spec.cone
    item = next(i for i in cavity_items(cone) if i.key == "cone")
    assert item.radius_top == cone.opening_radius and item.radius_bottom == pytest.approx(
        float(cone.radius_at_depth(cone.height))
    )
    # meshcat: the primitive, the description's radii and look
    obj = nodes[PATHS["cone"]]["object"]
    geom, material = obj["geometries"][0], obj["materials"][0]
    assert (geom["radiusTop"], geom["radiusBottom"], geom["height"]) == (item.radius_top, item.radius_bottom, item.height)
    assert material["color"] == COLOURS["cone"] == item.look.colour and material["opacity"] == item.look.opacity == 0.45
    # viser: a mesh below the gizmo (section frame) whose vertices lie on the same frustum, same colour and opacity
    handle = viser["/placement/cone"]
    assert tuple(int(c) for c in handle.color) == _rgb(COLOURS["cone"]) and handle.opacity == pytest.approx(0.45)
    v = np.asarray(handle.vertices, dtype=float)  # section frame: z along z_s, o_s at 0
    depth = cone.section_depth - v[:, 2]  # below the opening
    wall = np.linalg.norm(v[:, :2], axis=1) > 1e-9
    assert np.allclose(np.linalg.norm(v[wall, :2], axis=1), cone.radius_at_depth(depth[wall]), atol=1e-6)
    assert depth.min() == pytest.approx(0.0, abs=1e-6) and depth.max() == pytest.approx(cone.height, abs=1e-6)
    # the section disc, the opening ring and the clearance sphere reach both
    for key, viser_name in (
        ("section", "/placement/section"),
        ("opening", "/placement/opening"),
        ("clearance_sphere", "/placement/clearance_sphere"),
    ):
        assert nodes[PATHS[key]]["object"] is not None and viser_name in viser, key
    assert viser["/placement/clearance_sphere"].radius == pytest.approx(
        nodes[PATHS["clearance_sphere"]]["object"]["geometries"][0]["radius"]
    )


@pytest.mark.subprocess
def test_both_renderers_draw_the_head_of_the_description(drawn):
    from robosculpt.task import PatientModel

    spec, nodes, viser = drawn["task1"]
    head = next(i for i in patient_items(PatientModel.for_cone(spec.cone, spec.patient)) if isinstance(i, Ellipsoid))
    assert np.allclose(head.semi_axes, [0.08, 0.10, 0.12])  # the default [patient] semi_axes
    obj = nodes[PATHS["head"]]["object"]
    assert np.allclose(np.diag(np.array(obj["object"]["matrix"]).reshape(4, 4))[:3], head.semi_axes)
    assert obj["materials"][0]["opacity"] == head.look.opacity
    handle = viser["/placement/head"]
    assert np.allclose(handle.scale, head.semi_axes) and handle.opacity == pytest.approx(head.look.opacity)
    assert tuple(int(c) for c in handle.color) == _rgb(COLOURS["head"]) == _rgb(obj["materials"][0]["color"])


@pytest.mark.subprocess
def test_both_renderers_draw_the_mesh_cavity_of_the_description(drawn):
    spec, nodes, viser = drawn["mastoid"]
    (name, vertices, faces), *critical = spec.cavity.meshes()
    items = [i for i in cavity_items(spec.cone, spec.cavity.meshes()) if isinstance(i, Mesh)]
    assert [i.key for i in items] == ["cavity"] + ["critical"] * len(critical) and critical
    meshcat = nodes[f"{PATHS['cavity_mesh']}/0_{name.replace(' ', '_')}"]["object"]
    positions = np.asarray(meshcat["geometries"][0]["data"]["attributes"]["position"]["array"]).reshape(-1, 3)
    handle = viser[f"/placement/cavity_0_{name.replace(' ', '_')}"]
    assert positions.shape == handle.vertices.shape == vertices.shape  # the same vertices reach both
    cone = spec.cone
    assert np.allclose(positions, vertices, atol=1e-6)  # world
    assert np.allclose(handle.vertices @ cone.rotation.T + cone.origin, vertices, atol=1e-6)  # section frame -> world
    assert meshcat["materials"][0]["color"] == COLOURS["cone"] and tuple(int(c) for c in handle.color) == _rgb(COLOURS["cone"])
    assert meshcat["materials"][0]["opacity"] == pytest.approx(handle.opacity) == items[0].look.opacity
    assert PATHS["cone"] not in nodes and "/placement/cone" not in viser  # the mesh is drawn instead of the cone
