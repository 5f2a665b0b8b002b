"""Mesh cavities (issue 14): the layered path, the axis search and the clearances, against trimesh's exact geometry.

Oracles: trimesh's closest points and containment on the cavity and nerve meshes (not the distance
fields the planner uses), an independent voxel grid for the coverage, the thesis's cone task for the
cross-check, the sphere equation for q7_d, and the feed and acceleration limits.
"""

import numpy as np
import pytest
import trimesh
from oracles import nearest_faces
from oracles.task_docs import layered_doc as layered_doc_of

from robosculpt import schema
from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec, spec_from_dict

RNG = np.random.default_rng(14)


def wall_distance(spec, points_world):
    """Exact signed distance of points to the bone (+ inside the cavity), from the cavity's wall faces (cap excluded)."""
    cav = spec.cavity
    local = cav.local_vertices
    cap = local[cav.faces][:, :, 2].min(axis=1) > -2e-5
    wall = trimesh.Trimesh(cav.vertices, cav.faces[~cap], process=False)
    _, dist, _ = nearest_faces.closest_point(wall, points_world)
    inside = cav.trimesh().contains(points_world)
    above = cav.to_local(points_world)[:, 2] > -1e-9  # on or above the opening plane: air over the opening
    return np.where(inside | above, dist, -dist)


@pytest.fixture(scope="module")
def mastoid():
    spec = load_spec("mastoid")
    return spec, spec.sample()


def test_mastoid_burr_centres_stay_a_burr_radius_inside_the_wall(mastoid):
    spec, task = mastoid
    pick = np.arange(0, task.n, 15)
    d = wall_distance(spec, task.p[pick])
    assert d.min() >= spec.tool.burr_radius - 1e-4, d.min()
    assert len(np.unique(task.extras[schema.LAYER])) >= 8  # a 12 mm deep cavity in 1 mm layers


def test_mastoid_coverage_of_an_independent_voxel_grid(mastoid):
    spec, task = mastoid
    mesh = spec.cavity.trimesh()
    lo, hi = mesh.bounds
    axes = [np.arange(lo[k] + 2e-4, hi[k], 4e-4) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    voxels = grid[mesh.contains(grid)]
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(task.p).query(voxels, distance_upper_bound=spec.tool.burr_radius)
    share = np.isfinite(dist).mean()
    assert share >= 0.95, share
    assert abs(spec.coverage(task.p) - share) < 0.02  # the planner's own figure agrees


def test_mastoid_shaft_clearance_nonnegative_and_matches_exact_geometry(mastoid):
    spec, task = mastoid
    shaft = task.extras[schema.SHAFT_CLEARANCE]
    assert shaft.min() >= 0.0
    pick = RNG.choice(task.n, 200, replace=False)
    lam = np.linspace(spec.tool.burr_radius, spec.tool.shaft_length, 13)  # from where the shaft leaves the burr
    pts = task.p[pick, None, :] - lam[None, :, None] * task.R[pick, None, :, 2]
    exact = wall_distance(spec, pts.reshape(-1, 3)).reshape(len(pick), -1).min(axis=1) - spec.tool.shaft_radius
    assert exact.min() >= 0.0
    assert np.abs(exact - shaft[pick]).max() < 3.5e-4  # the distance field's documented accuracy (pitch 0.2 mm)


def test_mastoid_keeps_the_nerve_beyond_its_margin(mastoid):
    spec, task = mastoid
    nerve = spec.cavity.critical[0]
    mesh = nerve.trimesh()
    pick = np.arange(0, task.n, 60)
    burr = -nearest_faces.signed_distance(mesh, task.p[pick]) - spec.tool.burr_radius
    lam = np.linspace(spec.tool.burr_radius, spec.tool.shaft_length, 7)
    pts = (task.p[pick, None, :] - lam[None, :, None] * task.R[pick, None, :, 2]).reshape(-1, 3)
    shaft = -nearest_faces.signed_distance(mesh, pts) - spec.tool.shaft_radius
    assert burr.min() >= nerve.margin
    assert shaft.min() >= nerve.margin
    assert task.extras[schema.CRITICAL_CLEARANCE].min() >= 0.0


def test_mastoid_q7_puts_frame6_on_the_layer_sphere_and_the_timing_obeys_the_limits(mastoid):
    spec, task = mastoid
    e = task.extras
    frame6 = task.p - task.q7[:, None] * task.R[:, :, 2]
    np.testing.assert_allclose(np.linalg.norm(frame6 - e[schema.SPHERE_CENTRE], axis=1), e[schema.SPHERE_RADIUS], atol=1e-12)
    assert np.abs(np.diff(task.q7)).max() < 1e-4  # continuous across the layer changes (blended spheres)
    speed = np.linalg.norm(task.v, axis=1)
    assert speed.max() <= spec.tool.feed_rate * 1.02
    accel = np.linalg.norm(np.diff(task.v, axis=0), axis=1) * spec.rate
    assert np.percentile(accel, 99.9) <= 1.05 * spec.tool.accel_limit  # the time law's bound
    assert accel.max() <= 1.6 * spec.tool.accel_limit  # and s(t)'s spline overshooting where the path turns back
    # omega_d: the exact rate agrees with the forward difference (5.26) to O(dt)
    assert np.abs(task.w - task.w_exact)[:-1].max() < 0.02


@pytest.mark.slow
def test_mastoid_plot_and_csv(mastoid, tmp_path):
    from robosculpt.cli import main

    assert main(["task", "mastoid", "-o", str(tmp_path / "t.npz"), "--csv", str(tmp_path / "p.csv")]) == 0
    rows = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    spec, task = mastoid
    assert rows.shape == (task.n, 9)
    np.testing.assert_allclose(rows[:, 1:4], task.p, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(rows[:, 4:7], axis=1), 1.0, atol=1e-8)
    assert main(["plot", str(tmp_path / "t.npz"), "-o", str(tmp_path)]) == 0
    assert (tmp_path / "layers.png").stat().st_size > 10_000


def slanted_cavity(tmp_path):
    """A bowl leaning 35 degrees: seen along z its far wall overhangs, so a vertical shaft would scrape it."""
    bowl = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    bowl.apply_scale([6.0, 5.0, 14.0])
    bowl = trimesh.intersections.slice_mesh_plane(bowl, [0, 0, -1], [0, 0, 0], cap=True)  # the lower half
    bowl.apply_transform(trimesh.transformations.rotation_matrix(np.radians(35), [1, 0, 0]))
    top = bowl.bounds[1][2]
    bowl = trimesh.intersections.slice_mesh_plane(bowl, [0, 0, -1], [0, 0, top - 3.0], cap=True)
    bowl.apply_translation([0, 0, -bowl.bounds[1][2]])
    assert bowl.is_watertight
    bowl.export(tmp_path / "slanted.stl")
    return tmp_path / "slanted.stl"


def layered_doc(file, **tool):
    return layered_doc_of(file, pattern="raster", rate=100.0, **tool)


def test_a_second_cavity_the_search_leans_the_axis_off_the_overhang(tmp_path):
    doc = layered_doc(slanted_cavity(tmp_path))
    spec = spec_from_dict(doc, "slanted")
    task = spec.sample(check=False)
    shaft = task.extras[schema.SHAFT_CLEARANCE]
    upright = spec_from_dict({**doc, "orientation": {"max_inclination": 0.0}}, "upright").sample(check=False)
    assert task.phi.max() > 0.2  # it leans
    # both keep the shaft off the bone (rest machining: the upright tool leaves the overhang's side rather than scrape
    # it), and leaning is what lets it mill more of the side
    assert shaft.min() >= 0.0 and upright.extras[schema.SHAFT_CLEARANCE].min() >= 0.0
    assert upright.extras[schema.LAYER_LEFT].sum() > task.extras[schema.LAYER_LEFT].sum()
    pick = np.arange(0, task.n, 10)
    assert wall_distance(spec, task.p[pick]).min() >= spec.tool.burr_radius - 1e-4
    from scipy.spatial import cKDTree

    mesh = spec.cavity.trimesh()
    lo, hi = mesh.bounds
    grid = np.stack(np.meshgrid(*[np.arange(lo[k], hi[k], 4e-4) for k in range(3)], indexing="ij"), -1).reshape(-1, 3)
    voxels = grid[mesh.contains(grid)]
    dist, _ = cKDTree(task.p).query(voxels, distance_upper_bound=spec.tool.burr_radius)
    assert np.isfinite(dist).mean() >= 0.9  # raster with a finishing ring; the overhang's lip is out of reach


def test_the_cone_as_a_mesh_gives_the_thesis_task(tmp_path):
    cone = trimesh.creation.cone(radius=0.030, height=0.060, sections=720)
    cone.apply_transform(trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0]))  # apex down, base (the opening) at z = 0
    cone.export(tmp_path / "cone.stl")
    ref = load_spec("task1").with_rate(50.0)
    doc = {
        "cavity": {
            "kind": "mesh", "file": str(tmp_path / "cone.stl"), "units": "m", "access": [0.0, 0.0, 1.0],
            "origin": (ref.cone.opening_centre).tolist(), "rotation": ref.cone.rotation.tolist(),
            "section_depth": 0.020, "clearance_margin": 0.005,
        },
        "path": {"kind": "side_to_side", "turns": 10, "duration": 60.0, "rate": 50.0},
    }  # fmt: skip
    spec = spec_from_dict(doc, "cone_mesh")
    a, b = ref.sample(), spec.sample()
    assert abs(spec.cone.section_radius - 0.020) < 1e-6 and abs(spec.cone.opening_radius - 0.030) < 1e-6
    np.testing.assert_allclose(b.p, a.p, atol=1e-6)
    np.testing.assert_allclose(b.R, a.R, atol=1e-4)
    np.testing.assert_allclose(b.edge_clearance, a.edge_clearance, atol=1e-4)
    np.testing.assert_allclose(b.q7, a.q7, atol=1e-5)


# ---------------------------------------------------------------------- bad input: one clear error each
def test_a_mesh_that_is_not_closed_is_refused(tmp_path):
    open_mesh = trimesh.creation.box([10, 10, 10])
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) != 0)
    open_mesh.export(tmp_path / "open.stl")
    with pytest.raises(InvalidInput, match="not closed") as err:
        spec_from_dict(layered_doc(tmp_path / "open.stl"), "x")
    assert err.value.field == "cavity.file"


def test_an_absent_label_is_refused(tmp_path):
    import nibabel as nib

    data = np.zeros((8, 8, 8), dtype=np.uint8)
    data[2:6, 2:6, 2:6] = 3
    nib.save(nib.Nifti1Image(data, np.eye(4)), str(tmp_path / "l.nii.gz"))
    doc = layered_doc(tmp_path / "l.nii.gz")
    doc["cavity"]["kind"] = "label"
    with pytest.raises(InvalidInput, match="label 1 is absent") as err:
        spec_from_dict(doc, "x")
    assert err.value.field == "cavity.label" and "[0, 3]" in str(err.value)


def test_a_label_map_becomes_a_mesh_of_its_voxels_volume(tmp_path):
    from robosculpt.task.mesh.io import load_volume

    data = np.zeros((30, 30, 30), dtype=np.uint8)
    X, Y, Z = np.meshgrid(*[np.arange(30)] * 3, indexing="ij")
    data[(X - 15) ** 2 + (Y - 14) ** 2 + (Z - 15) ** 2 < 100] = 1
    affine = np.diag([0.5, 0.5, 0.5, 1.0])
    import nibabel as nib

    nib.save(nib.Nifti1Image(data, affine), str(tmp_path / "ball.nii"))
    mesh = load_volume(tmp_path / "ball.nii", "cavity.file", units="mm", label=1)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(data.sum() * 0.125e-9, rel=0.05)
    assert mesh.centroid == pytest.approx([7.5e-3, 7.0e-3, 7.5e-3], abs=1e-4)  # the affine's world coordinates


def test_an_access_direction_with_no_opening_is_refused(tmp_path):
    doc = layered_doc(slanted_cavity(tmp_path))
    doc["cavity"]["access"] = [1.0, 0.0, 0.0]
    with pytest.raises(InvalidInput, match="no opening") as err:
        spec_from_dict(doc, "x")
    assert err.value.field == "cavity.access"


def test_cli_errors_are_one_line(tmp_path, capsys):
    from robosculpt.cli import main

    (tmp_path / "bad.toml").write_text('[cavity]\nkind = "mesh"\nfile = "missing.stl"\naccess=[0,0,1]\norigin=[0,0,0]\n'
                                       'rotation=[["z",0.0]]\n[path]\nkind="layers"\nrate=100.0\n')  # fmt: skip
    assert main(["task", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "t.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cavity.file" in err[0] and "missing.stl" in err[0]
    assert not (tmp_path / "t.npz").exists()


def test_solve_takes_a_mesh_task_spec_and_the_constrained_step_its_sphere(mastoid, robot):
    from robosculpt.ik import initial_configuration, solve

    spec, task = mastoid
    q0 = initial_configuration(robot, task).q
    result = solve(robot, spec.with_rate(100.0).for_robot(robot), q0, integrator="accurate")
    assert result.failure is None
    assert np.linalg.norm(result.err_pos, axis=1).max() < 1e-6
    # the frame cone (for the head and the inequality sphere) shares the access frame and reaches the deepest layer
    cone = spec.cone
    np.testing.assert_allclose(cone.opening_centre, spec.cavity.opening_centre, atol=1e-15)
    assert cone.section_depth == pytest.approx(-spec.layer_plan.toolpath.heights[-1])


def test_the_shipped_label_map_is_the_shipped_mesh():
    from robosculpt._resources import presets_dir
    from robosculpt.task.mesh.io import load_volume

    folder = presets_dir() / "mastoid"
    stl = load_volume(folder / "cavity.stl", "cavity.file", units="mm")
    nii = load_volume(folder / "cavity.nii.gz", "cavity.file", units="mm", label=1)
    assert nii.is_watertight and stl.is_watertight
    assert nii.volume == pytest.approx(stl.volume, rel=0.01)
    np.testing.assert_allclose(nii.bounds, stl.bounds, atol=2.6e-4)  # a voxel (0.25 mm)
    ext = (stl.bounds[1] - stl.bounds[0]) * 1e3
    assert 18 < ext[0] < 24 and 12 < ext[1] < 17 and 11 < ext[2] < 13  # about 20 x 15 x 12 mm
    assert stl.volume / stl.convex_hull.volume < 0.995  # not convex (the dent)


def test_a_cone_written_in_cavity_is_the_cone():
    import sys

    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    from robosculpt._resources import preset_path

    doc = tomllib.loads(preset_path("task1").read_text())
    a = spec_from_dict(doc, "task1").with_rate(50.0).sample()
    doc["cavity"] = {"kind": "cone", **doc.pop("cone")}
    b = spec_from_dict(doc, "task1").with_rate(50.0).sample()
    for key, value in a.arrays().items():
        np.testing.assert_array_equal(b.arrays()[key], value)


def test_an_access_tilted_from_the_cap_still_finds_the_opening(tmp_path):
    """A real skull's surface is never square to the chosen access: 0.6 degrees off still plans and clears."""
    import sys

    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib
    from robosculpt._resources import preset_path

    path = preset_path("mastoid")
    doc = tomllib.loads(path.read_text())
    doc["cavity"]["access"] = [0.01, 0.0, 1.0]
    doc["path"]["rate"] = 20.0
    spec = spec_from_dict(doc, "tilted", base=path.resolve().parent)
    task = spec.sample()  # feasible: it raises otherwise
    tilt = np.arccos(1.0 / np.hypot(0.01, 1.0))
    assert spec.cavity.top_height == pytest.approx(np.tan(tilt) * 20.7e-3, rel=0.15)  # the cap rises across the opening
    assert task.extras[schema.SHAFT_CLEARANCE].min() >= 0.0
    assert wall_distance(spec, task.p[::4]).min() >= spec.tool.burr_radius - 1e-4
    assert spec.coverage(task.p) >= 0.95


def _stl_scaled(src, dst, factor):
    """Binary STL ``src`` with every vertex times ``factor``, stored as the format does (float32), written to ``dst``."""
    data = src.read_bytes()
    n = int.from_bytes(data[80:84], "little")
    tri = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=n, offset=84).copy()
    tri["v"] = (tri["v"].astype(np.float64) * factor).astype(np.float32)
    dst.write_bytes(data[:84] + tri.tobytes())


def test_mastoid_in_metres_plans_the_same_task_as_in_millimetres(mastoid, tmp_path):
    """The shipped STLs scaled by 1e-3 with units = "m" (refused as "not closed" when trimesh merged within 1e-8 m).

    Oracle: the millimetre task. The metre files' float32 vertices differ from the millimetre ones x 1e-3 by about
    5e-10 m.
    """
    from robosculpt._resources import preset_path

    spec_mm, task_mm = mastoid
    folder = preset_path("mastoid").parent
    (tmp_path / "mastoid").mkdir()
    for name in ("cavity.stl", "nerve.stl"):
        _stl_scaled(folder / "mastoid" / name, tmp_path / "mastoid" / name, 1e-3)
    text = preset_path("mastoid").read_text()
    assert 'units = "mm"' in text
    (tmp_path / "m.toml").write_text(text.replace('units = "mm"', 'units = "m"'))
    spec_m = load_spec(tmp_path / "m.toml")
    assert len(spec_m.cavity.vertices) == len(spec_mm.cavity.vertices)  # every vertex merged as in mm, none fused
    np.testing.assert_allclose(spec_m.cavity.vertices, spec_mm.cavity.vertices, rtol=0, atol=1e-9)
    task_m = spec_m.sample()
    # the exact outline check (task/mesh/exact.py) decides point by point whether a disc of the region goes: float
    # rounding may flip a point that lies on its threshold, so the path may differ by a few discs' worth (13 samples
    # of 37,200 measured); the plan is the same within that: its length, its coverage, its clearances
    assert abs(len(task_m.t) - len(task_mm.t)) <= 5e-4 * len(task_mm.t)
    assert abs(spec_m.coverage(task_m.p) - spec_mm.coverage(task_mm.p)) < 2e-3
    np.testing.assert_allclose(task_m.p.min(axis=0), task_mm.p.min(axis=0), rtol=0, atol=1e-5)
    np.testing.assert_allclose(task_m.p.max(axis=0), task_mm.p.max(axis=0), rtol=0, atol=1e-5)
    for name in (schema.CRITICAL_CLEARANCE, schema.SHAFT_CLEARANCE):
        a, b = task_mm.extras[name], task_m.extras[name]
        assert abs(a.min() - b.min()) < 1e-5, name


def test_merge_tolerance_is_1e8_mm_in_either_unit(tmp_path):
    """Two closed boxes 2e-9 m apart (2e-6 mm) stay two closed boxes in metres, as they would in millimetres.

    At trimesh's 1e-8 of the file's unit (1e-5 mm in a file in metres) their near corners fused into
    non-manifold edges ("not closed"); at 1e-8 mm they stay apart. PLY stores the vertices in float64.
    """
    from robosculpt.task.mesh.io import load_mesh_file, merge_digits

    assert merge_digits("mm") == 8 and merge_digits("m") == 11
    box = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    box.vertices += 0.005  # corners at 0 and 0.01 m
    other = trimesh.Trimesh(box.vertices + [0.01 + 2e-9, 0.0, 0.0], box.faces)
    both = trimesh.util.concatenate([box, other])
    both.export(tmp_path / "two.ply", encoding="binary")
    mesh = load_mesh_file(tmp_path / "two.ply", "cavity.file", "m")
    assert len(mesh.vertices) == 16 and mesh.is_watertight
    assert mesh.volume == pytest.approx(2e-6, rel=1e-9)
