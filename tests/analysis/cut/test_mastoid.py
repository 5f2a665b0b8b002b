"""The shipped mastoid cut (issue 23): the simulation's cavity against trimesh (its volume and exact containment), its
coverage against the planner's desired-path figure, its measures against the planner's clearances and exact geometry,
and the achieved path of ``ik mastoid`` against the desired one within the tracking error.
"""

import subprocess
import sys

import numpy as np
import pytest
import trimesh
from oracles import nearest_faces
from scipy.spatial import cKDTree

from robosculpt import schema
from robosculpt.analysis.cut.columns import sweep_columns
from robosculpt.analysis.cut.scene import CutScene
from robosculpt.analysis.cut.simulate import simulate_cut, simulate_run
from robosculpt.task import load_spec

#: Planning the mastoid and simulating it takes ~25 s on the shared machine.
pytestmark = pytest.mark.slow

VOXEL = 5e-5
RNG = np.random.default_rng(2323)


@pytest.fixture(scope="module")
def planned():
    spec = load_spec("mastoid")
    task = spec.sample()
    data = task.arrays()
    scene = CutScene.from_arrays(data)
    res = simulate_cut(scene, task.t, task.p, task.R[:, :, 2], voxel=VOXEL)  # the desired path: no tracking error
    return spec, task, scene, res


def test_the_cavity_on_the_columns_is_trimesh_s_volume_and_containment(planned):
    spec, task, scene, res = planned
    mesh = scene.trimesh()
    assert res.cavity_volume == pytest.approx(mesh.volume, rel=1e-3)
    lc = scene.to_local(task.p)
    cols = sweep_columns(scene, lc, np.zeros(len(lc), dtype=bool), VOXEL)
    assert cols.overflow[0] == 0  # no column of the mastoid's cut needed more removed intervals than it holds
    lo, hi = mesh.bounds
    world = RNG.uniform(lo, hi, (60_000, 3))
    mine = cols.in_cavity(scene.to_local(world))
    theirs = mesh.contains(world)
    wrong = mine != theirs
    assert wrong.mean() < 0.01
    _, dist, _ = nearest_faces.closest_point(mesh, world[wrong])
    assert dist.max() <= VOXEL  # the columns disagree only within a voxel of the wall


def test_the_desired_path_s_coverage_is_the_planner_s(planned):
    spec, task, scene, res = planned
    coverage = spec.coverage(task.p)  # the planner's figure on its own 0.2 mm grid (96.5 %)
    assert 1.0 - res.uncut_fraction == pytest.approx(coverage, abs=0.005)
    assert res.cavity_volume - res.uncut_volume <= res.reachable_volume * 1.005  # a ball inside reaches only the opening
    assert res.reachable_volume <= res.cavity_volume
    assert np.all((res.layer_uncut_fraction >= 0) & (res.layer_uncut_fraction <= 1))
    assert len(res.layer_uncut_fraction) == len(scene.layer_heights)
    # the engagement integrates to the bone removed (in the cavity and beyond it)
    dt = np.diff(task.t, prepend=task.t[0] - (task.t[1] - task.t[0]))
    removed = res.cavity_volume - res.uncut_volume + res.overcut_volume
    assert np.sum(res.engagement * dt) == pytest.approx(removed, rel=1e-9)


def test_the_measures_agree_with_the_planner_s_clearances_and_exact_geometry(planned):
    spec, task, scene, res = planned
    assert 0 <= res.max_overcut <= 0.1e-3  # the independent judge: 0.012 mm
    # the deepest point really is that far beyond the wall (trimesh's exact distance to the cavity)
    _, dist, _ = trimesh.proximity.closest_point(scene.trimesh(), res.max_overcut_point[None])
    assert dist[0] == pytest.approx(res.max_overcut, abs=VOXEL / 10)
    margin = res.critical_margins[0]
    planner = float(np.min(task.extras[schema.CRITICAL_CLEARANCE]))  # burr and shaft beyond the margin, on a 0.2 mm field
    assert res.min_critical_distance[0] - margin >= planner - 2e-4 and res.min_critical_distance[0] > margin
    assert float(np.min(task.extras[schema.SHAFT_CLEARANCE])) > 0 and res.max_shaft_depth == 0.0
    assert res.shaft_first_time == np.inf and res.shaft_cut_volume == 0.0
    # the residual thickness at the wall: the distance to the union of the balls at every sample (an independent set)
    d, _ = cKDTree(scene.to_local(task.p)).query(scene.local_vertices)
    assert np.abs(res.wall_thickness - np.maximum(d - scene.burr_radius, 0.0)).max() < 2 * VOXEL
    for faces in (res.removed_faces, res.residual_faces):
        assert 0 < len(faces) <= 100_000
    assert len(res.residual_thickness) == len(res.residual_vertices) and res.residual_thickness.min() >= 0


@pytest.fixture(scope="session")
def mastoid_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cut") / "R.npz"
    subprocess.run([sys.executable, "-m", "robosculpt", "ik", "mastoid", "-o", str(out)], check=True, capture_output=True)
    return dict(np.load(out))


def test_the_achieved_path_agrees_with_the_desired_within_the_tracking_error(planned, mastoid_run):
    from robosculpt.model.provenance import RobotRecord

    spec, task, scene, desired = planned
    record = RobotRecord.from_arrays(mastoid_run)
    achieved = simulate_run(mastoid_run, record.robot(), voxel=VOXEL)
    track = float(np.max(np.linalg.norm(mastoid_run[schema.ERR_POS], axis=1)))  # 7.7 um
    assert np.max(np.linalg.norm(achieved.burr_centre - task.p, axis=1)) <= track * 1.01 + 1e-9
    # the coverage moves at most by a shell of the tracking error over the cut's wall
    shell = track * scene.trimesh().area / res_volume(desired)
    assert abs(achieved.uncut_fraction - desired.uncut_fraction) <= shell
    assert abs(achieved.max_overcut - desired.max_overcut) <= track + VOXEL / 10
    assert abs(achieved.min_critical_distance[0] - desired.min_critical_distance[0]) <= track + VOXEL / 10
    assert achieved.max_shaft_depth == 0.0
    assert achieved.engagement.max() > 0 and np.all(achieved.engagement >= 0)


def res_volume(res):
    return res.cavity_volume
