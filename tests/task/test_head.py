"""The head as a mesh (issue 24, item 3): its field's distances against independent oracles, and bad input."""

import coal
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.model.field_distance import SHAPE_KINDS, shape_distances
from robosculpt.task import PatientModel, load_spec
from robosculpt.task.head import FIELD_ERROR, HeadMesh, head_field
from tests.oracles.heads import (
    SEMI_AXES,
    bumped_head,
    chord_bound,
    ellipsoid_mesh,
    opening_frame_ellipsoid,
    signed_distance,
    write_head_task,
)


@pytest.fixture(scope="module")
def ellipsoid():
    mesh = ellipsoid_mesh(5)
    return mesh, head_field(HeadMesh.from_trimesh(mesh))


def _coal(shape, R, t, other=None):
    other = other if other is not None else coal.Ellipsoid(*SEMI_AXES)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    return coal.distance(other, coal.Transform3s(), shape, coal.Transform3s(R, t), req, res)


def _poses(rng, n, lo=1.05, hi=1.6):
    """Shapes about the head: centres at lo..hi times the ellipsoid along random directions, random orientations."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix(), d * SEMI_AXES * rng.uniform(lo, hi, (n, 1))


def test_a_triangulated_ellipsoid_gives_coal_ellipsoid_distances_within_the_bound(ellipsoid):
    # the oracle: coal's exact distance (GJK/EPA, signed) from each shape to the ellipsoid itself; the mesh lies inside
    # it by at most the chord bound, and the field adds at most FIELD_ERROR
    mesh, field = ellipsoid
    bound = FIELD_ERROR + chord_bound(mesh)
    rng = np.random.default_rng(7)
    shapes = [("cylinder", coal.Cylinder(0.01, 0.07), (0.01, 0.035, 0)), ("sphere", coal.Sphere(0.015), (0.015, 0, 0))]
    shapes.append(("capsule", coal.Capsule(0.012, 0.05), (0.012, 0.025, 0)))
    checked = 0
    for name, shape, size in shapes:
        R, t = _poses(rng, 150, 0.95, 1.5)
        mine, _, _, normal = shape_distances(field, np.full(150, SHAPE_KINDS[name]), np.tile(size, (150, 1)).astype(float), R, t)
        exact = np.array([_coal(shape, R[i], t[i]) for i in range(150)])
        near = exact < 0.03  # where the IK's dampers act (the grid holds 40 mm beyond the head)
        assert near.sum() > 40 and (exact[near] < 0).any()  # some inside too
        err = np.abs(mine - exact)[near]
        assert err.max() <= bound, f"{name}: {err.max() * 1e3:.3f} mm > {bound * 1e3:.3f} mm"
        assert np.allclose(np.linalg.norm(normal, axis=1), 1.0)
        checked += int(near.sum())
    assert checked > 150


def test_the_field_against_brute_force_distances_on_a_non_convex_head():
    # a head with an ear (union) and a dent (difference): points about the ear's crease and in the dent, where the
    # head is concave, and elsewhere; the oracle is the minimum point-triangle distance over every triangle
    head = bumped_head()
    field = head_field(HeadMesh.from_trimesh(head))
    rng = np.random.default_rng(11)
    ear = np.array([0.085, 0.0, 0.0]) + rng.normal(scale=0.02, size=(40, 3))
    dent = np.array([0.0, -0.095, 0.02]) + rng.normal(scale=0.012, size=(40, 3))
    d = rng.normal(size=(40, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rest = d * SEMI_AXES * rng.uniform(0.85, 1.25, (40, 1))
    points = np.vstack([ear, dent, rest])
    exact = signed_distance(head, points)
    keep = np.abs(exact) < 0.03
    err = (field(points) - exact)[keep]
    assert keep.sum() > 90
    # outside, never farther than FIELD_ERROR (the unsafe side); anywhere within sqrt(3)/2 h (about the ear's creases)
    outside = exact[keep] > 0
    assert err[outside].max() <= FIELD_ERROR, f"{err[outside].max() * 1e3:.3f} mm"
    assert np.abs(err).max() <= field.error_bound, f"{np.abs(err).max() * 1e3:.3f} mm"
    off_crease = np.linalg.norm(points[keep] - [0.085, 0.0, 0.0], axis=1) > 0.03
    assert np.abs(err[off_crease]).max() <= FIELD_ERROR
    inside = exact < -1e-3
    assert inside.sum() > 10 and np.all(field(points[inside]) < 0)  # a point inside is negative
    # the dent is concave: a point in it is nearer the dent's wall than the ellipsoid's surface would say
    assert (field(dent) < 0).any() and (field(dent) > 0).any()


def test_an_arm_inside_the_head_is_a_violation(ellipsoid):
    # a link cylinder wholly inside the head (coal's mesh distance would be positive: no penetration depth)
    # inside, the distance is minus the depth of the shape's deepest point: at most coal's penetration depth (the
    # translation that separates the two, which must carry that point out), and the normal -grad phi points the way in
    mesh, field = ellipsoid
    R = np.eye(3)[None]
    kind, size = np.array([SHAPE_KINDS["cylinder"]]), np.array([[0.01, 0.035, 0.0]])
    for depth in (0.0, 0.03, 0.06):
        t = np.array([[0.02, 0.0, 0.1 - 0.035 - 0.01 - depth]])  # off the axis (no two deepest points), well inside
        d, p1, p2, n = shape_distances(field, kind, size, R, t)
        exact = _coal(coal.Cylinder(0.01, 0.07), R[0], t[0])
        assert exact - FIELD_ERROR <= d[0] < -0.009
        assert signed_distance(mesh, p1)[0] == pytest.approx(d[0], abs=FIELD_ERROR)  # the deepest point is that deep
        moved = shape_distances(field, kind, size, R, t - 1e-3 * n)[0]  # 1 mm against the normal: out of the head
        assert moved[0] > d[0] + 5e-4


def test_the_mesh_head_is_placed_in_the_opening_frame_like_the_ellipsoid(tmp_path):
    spec = load_spec(write_head_task(tmp_path, opening_frame_ellipsoid(4)))
    mesh = PatientModel.for_cone(spec.cone, spec.patient)
    ellipsoid = PatientModel.for_cone(spec.cone, {})
    centre = mesh.surface.vertices.mean(axis=0)  # the icosphere's vertices are symmetric about its centre
    np.testing.assert_allclose(centre, ellipsoid.centre, atol=1e-9)
    local = (mesh.surface.vertices - ellipsoid.centre) @ ellipsoid.rotation
    np.testing.assert_allclose(np.abs(local).max(axis=0), SEMI_AXES, rtol=1e-9)
    # with the table: its top under the mesh's lowest point (or the base plane), as under the ellipsoid's
    tabled = PatientModel.for_cone(spec.cone, {**spec.patient, "table": True})
    low = float(tabled.surface.vertices[:, 2].min())
    top = tabled.table_centre[2] + 0.5 * tabled.table_size[2]
    assert top == pytest.approx(min(low, 0.0), abs=1e-12)
    # the record round-trips, and a different head differs
    again = PatientModel.from_arrays(mesh.arrays())
    assert again.first_difference(mesh) is None and mesh.first_difference(ellipsoid) is not None


def test_a_mesh_cavity_places_the_head_with_the_cavity_transform(tmp_path):
    # the mastoid's [cavity] origin and rotation place the head file as they place the cavity file: a head whose file
    # holds the cavity's own vertices lands on the placed cavity
    from robosculpt.task import preset_path

    spec = load_spec("mastoid")
    cav = spec.cavity
    text = preset_path("mastoid").read_text().replace('file = "mastoid/', f'file = "{preset_path("mastoid").parent}/mastoid/')
    # the head file: a box around the cavity file's own vertices (same frame and units)
    import trimesh

    cavity_file = trimesh.load(str(preset_path("mastoid").parent / "mastoid" / "cavity.stl"))
    box = trimesh.creation.box(extents=[80.0, 80.0, 80.0])
    box.apply_translation(cavity_file.center_mass)  # the volume's centroid: moved rigidly with the volume
    box.export(tmp_path / "head.stl")
    (tmp_path / "t.toml").write_text(text + '\n[patient]\nkind = "mesh"\nfile = "head.stl"\n')
    placed = load_spec(tmp_path / "t.toml")
    head = PatientModel.for_cone(cav.frame_cone(0.005, 0.001), placed.patient).surface
    world_box_centre = head.vertices.mean(axis=0)
    np.testing.assert_allclose(world_box_centre, trimesh.Trimesh(cav.vertices, cav.faces).center_mass, atol=1e-9)


def _bad(tmp_path, capsys, patient):
    (tmp_path / "t.toml").write_text(
        preset_text() + "\n[patient]\n" + patient,
    )
    code = main(["task", str(tmp_path / "t.toml"), "-o", str(tmp_path / "t.npz")])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def preset_text():
    from robosculpt.task import preset_path

    return preset_path("task1").read_text()


def test_bad_head_input_exits_2_with_one_line(tmp_path, capsys):
    head = opening_frame_ellipsoid(3)
    head.apply_scale(1e3)
    head.export(tmp_path / "head.stl")
    open_mesh = head.copy()
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) > 0)
    open_mesh.export(tmp_path / "open.stl")
    cases = [
        ('kind = "mesh"\nfile = "missing.stl"\n', "patient.file"),
        ('kind = "mesh"\nfile = "open.stl"\n', "not closed"),
        ('kind = "mesh"\nfile = "head.stl"\nunits = "m"\n', "patient.units"),
        ('kind = "mesh"\nfile = "head.stl"\nunits = "inch"\n', "patient.units"),
        ('kind = "mesh"\n', "patient.file"),
        ('file = "head.stl"\n', "patient.file"),
    ]
    for patient, word in cases:
        code, err = _bad(tmp_path, capsys, patient)
        assert code == 2 and len(err) == 1 and err[0].startswith("robosculpt: error:") and word in err[0], (patient, err)
    assert not (tmp_path / "t.npz").exists()


def test_a_mesh_head_without_its_file_is_refused():
    spec = load_spec("task1")
    with pytest.raises(InvalidInput, match="read with its task file"):
        PatientModel.for_cone(spec.cone, {"kind": "mesh", "file": "head.stl"})


def test_the_head_moves_with_the_cavity_and_keeps_its_field(tmp_path):
    # placement studies and the studio's gizmo move the cavity (with_cone): the head goes with it, rigidly, and
    # its field (built in the head's frame) is the same object, not rebuilt
    from robosculpt.model import rot_z
    from robosculpt.studio.scene import task_items
    from robosculpt.view.scene_items import Mesh

    spec = load_spec(write_head_task(tmp_path, opening_frame_ellipsoid(3)))
    here = PatientModel.for_cone(spec.cone, spec.patient)
    turn = rot_z(0.3)
    moved_spec = spec.with_cone(origin=spec.cone.origin + [0.01, -0.02, 0.03], rotation=turn @ spec.cone.rotation)
    there = PatientModel.for_cone(moved_spec.cone, moved_spec.patient)
    a, b = here.surface.vertices, there.surface.vertices
    expected = moved_spec.cone.opening_centre + (a - spec.cone.opening_centre) @ turn.T
    np.testing.assert_allclose(b, expected, atol=1e-12)
    assert here.obstacles()[0].field.values is there.obstacles()[0].field.values
    head = next(i for i in task_items(moved_spec) if i.key == "head")
    assert isinstance(head, Mesh)
    np.testing.assert_allclose(head.vertices, b, atol=1e-12)


def test_a_cylinders_distance_is_the_fields_minimum_over_its_surface(ellipsoid):
    # the axis search against brute force on the same field: phi at 72 x 71 points of the lateral surface and both
    # caps' discs; the search's value must be that minimum (a search on phi extrapolated to the rim, phi - r |grad_perp|,
    # picked the wrong end of a link and let the run's distance jump 0.26 mm in one step)
    _, field = ellipsoid
    rng = np.random.default_rng(5)
    R, t = _poses(rng, 60, 1.0, 1.3)
    r, half = 0.01, 0.0325
    ang = np.linspace(0.0, 2.0 * np.pi, 72, endpoint=False)
    ring = np.c_[np.cos(ang), np.sin(ang), np.zeros_like(ang)]
    s = np.linspace(-half, half, 71)
    lateral = (r * ring[None, :, :] + s[:, None, None] * np.array([0.0, 0.0, 1.0])).reshape(-1, 3)
    caps = np.vstack([(rho * ring + [0.0, 0.0, z]) for z in (-half, half) for rho in np.linspace(0.0, r, 6)])
    local = np.vstack([lateral, caps])
    d, _, _, _ = shape_distances(field, np.full(60, SHAPE_KINDS["cylinder"]), np.tile([r, half, 0.0], (60, 1)), R, t)
    checked = 0
    for i in range(60):
        dense = field(t[i] + local @ R[i].T).min()
        if -0.005 < dense < 0.03:  # where the dampers act (deep inside, near the medial axis, only the sign matters)
            assert d[i] == pytest.approx(dense, abs=3e-5), i
            checked += 1
    assert checked > 20
