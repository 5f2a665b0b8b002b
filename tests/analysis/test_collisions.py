import coal
import numpy as np
import pytest

from robosculpt import ik
from robosculpt.analysis import GROUPS, CollisionScene, PatientModel, collision_report, collision_violation
from robosculpt.errors import InvalidInput
from robosculpt.model import rot_y
from robosculpt.task import preset_path
from robosculpt.view import collision_text


def _distance(g1, T1, g2, T2):
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    return coal.distance(g1, coal.Transform3s(T1[:3, :3], T1[:3, 3]), g2, coal.Transform3s(T2[:3, :3], T2[:3, 3]), req, res)


def test_coal_sphere_sphere_closed_form():
    rng = np.random.default_rng(0)
    for _ in range(20):
        r1, r2 = rng.uniform(0.01, 0.1, 2)
        c1, c2 = rng.uniform(-0.3, 0.3, (2, 3))
        T1, T2 = np.eye(4), np.eye(4)
        T1[:3, 3], T2[:3, 3] = c1, c2
        d = _distance(coal.Sphere(r1), T1, coal.Sphere(r2), T2)
        assert d == pytest.approx(np.linalg.norm(c1 - c2) - r1 - r2, abs=1e-9)


def test_coal_cylinder_against_large_box_closed_form():
    # a tilted link cylinder above the top face z = 0 of a large box: distance = lowest rim point height
    radius, length = 0.01, 0.07
    for tilt in (0.0, 0.3, 1.0):
        T = np.eye(4)
        T[:3, :3] = rot_y(tilt)
        T[:3, 3] = [0.0, 0.0, 0.1]
        box = np.eye(4)
        box[2, 3] = -0.5
        d = _distance(coal.Cylinder(radius, length), T, coal.Box(2.0, 2.0, 1.0), box)
        expected = 0.1 - 0.5 * length * np.cos(tilt) - radius * np.sin(tilt)
        assert d == pytest.approx(expected, abs=1e-9)


def test_patient_placement(task1):
    p = PatientModel.for_cone(task1.cone)
    c = task1.cone
    local = c.rotation.T @ (c.opening_centre - p.centre)
    assert np.sum((local / p.semi_axes) ** 2) == pytest.approx(1.0, abs=1e-12)  # opening on the surface
    grad = local / p.semi_axes**2
    normal = c.rotation @ (grad / np.linalg.norm(grad))
    assert np.allclose(normal, c.z_axis, atol=1e-12)  # cone axis normal there
    with pytest.raises(InvalidInput, match="patient.colour"):
        PatientModel.for_cone(c, {"colour": 1})
    with_table = PatientModel.for_cone(c, {"table": True})
    assert with_table.table_centre is not None


def test_adjacent_links_never_paired(robot):
    scene = CollisionScene(robot, None)
    names = [o.name for o in robot.geometry("collision").geometryObjects]
    link = {n: 0 if n.startswith("base_link") else int(n.split("_")[0].removeprefix("link")) for n in names}
    assert len(scene.pairs) > 20
    for k in range(len(scene.pairs)):
        a, b = scene.pair_names(k)
        assert abs(link[a] - link[b]) >= 2, (a, b)


def test_overlapping_links_flagged_as_self_collision(robot):
    scene = CollisionScene(robot, None)
    q = np.array([1.166, 0.945, 1.184, -0.698, -2.293, 1.392, 0.04])  # the arm folded onto itself
    d = scene.distances(q)
    sel = scene.groups["self"]
    k = sel[np.argmin(d[sel])]
    assert d[k] < -0.005
    assert scene.pair_names(int(k)) == ("link1_1", "link7_0")


def test_tasks_report_distances_and_first_violation_times(robot, task1_spec):
    from dataclasses import replace

    spec = replace(task1_spec, path=type(task1_spec.path)(0.02, 10, 12.0))
    task = spec.sample()
    res = ik.solve(robot, task)
    rep = collision_report(robot, res, stride=1)
    scene = CollisionScene(robot, PatientModel.for_cone(task.cone))
    brute = np.array([scene.distances(q) for q in res.q])
    for g in ("arm_head", "self"):
        expect = brute[:, scene.groups[g]].min(axis=1)
        assert np.allclose(rep.min_distance[g], expect, atol=1e-12)
        bad = np.flatnonzero(expect < rep.margin)
        assert rep.first_violation[g] == (float(res.t[bad[0]]) if bad.size else None)
    assert np.all(np.isinf(rep.min_distance["arm_table"]))
    assert rep.min_distance["self"].min() > 0.03


def test_tilted_cone_drives_link_into_head_and_is_rejected(robot, task1_spec):
    from dataclasses import replace

    spec = replace(task1_spec, path=type(task1_spec.path)(0.02, 10, 12.0))
    tilted = spec.with_cone(rotation=spec.cone.rotation @ rot_y(0.6))
    res = ik.solve(robot, tilted.sample())
    rep = collision_report(robot, res, stride=1)
    assert rep.min_distance["arm_head"].min() < -0.005
    assert rep.first_violation["arm_head"] == 0.0
    reason = collision_violation(robot, res)
    assert reason is not None and "arm_head" in reason


def test_report_arrays_and_text(robot, task1):
    res = ik.solve(robot, task1)
    rep = collision_report(robot, res, stride=400)
    arrays = rep.arrays()
    assert arrays["collision_t"].shape == rep.t.shape and rep.t[-1] == task1.t[-1]
    for g in GROUPS:
        assert f"min_distance_{g}" in arrays
    assert "arm_head" in collision_text(rep)


def test_cli_collisions_on_saved_run(tmp_path, capsys):
    from robosculpt.cli import main

    task = tmp_path / "short.toml"
    task.write_text(preset_path("task1").read_text().replace("duration = 60.0", "duration = 12.0"))
    run = tmp_path / "run.npz"
    assert main(["ik", str(task), "-o", str(run), "--quiet"]) == 0
    capsys.readouterr()
    code = main(["collisions", str(run), "--stride", "4"])
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("  ")}
    # link 5's housing enters the 5 mm margin about the head within the first 12 s of Task 1: exit code 3
    assert "; VIOLATED, first at t = " in lines["arm_head"] and lines["self"].endswith("; ok")
    assert code == 4
    assert main(["collisions", str(run), "--stride", "4", "--margin", "-1"]) == 2
