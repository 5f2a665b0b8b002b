"""``collisions`` with a mesh head (issue 24, item 3): per-sample distances within the stated bound of the
ellipsoid's, the run file's recorded head judged without reading its file, a different head refused."""

import numpy as np
import pytest

from robosculpt import ik, schema
from robosculpt.analysis import CollisionScene, PatientModel, collision_report
from robosculpt.cli import main
from robosculpt.io import load_npz
from robosculpt.task import load_spec
from robosculpt.task.head import FIELD_ERROR
from tests.oracles.heads import chord_bound, opening_frame_ellipsoid, write_head_task


@pytest.fixture(scope="module")
def head_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("head_run")
    mesh = opening_frame_ellipsoid(5)
    task = write_head_task(folder, mesh)
    assert main(["ik", str(task), "--rate", "20", "--check-collisions", "-o", str(folder / "R.npz")]) in (0, 4)
    return folder, task, mesh


def test_collision_report_with_a_mesh_head_matches_the_ellipsoid_within_the_bound(head_run, robot):
    folder, task, mesh = head_run
    spec = load_spec(task).with_rate(20.0)
    result = ik.solve(robot, spec.sample())
    rep = collision_report(robot, result, stride=4)
    assert rep.patient is not None and rep.patient.head is not None
    ell = collision_report(robot, result, patient={}, stride=4)  # the default ellipsoid, measured by coal
    near = ell.min_distance["arm_head"] < 0.03
    assert near.sum() > 10
    err = np.abs(rep.min_distance["arm_head"] - ell.min_distance["arm_head"])[near]
    assert err.max() <= FIELD_ERROR + chord_bound(mesh), f"{err.max() * 1e3:.3f} mm"
    np.testing.assert_array_equal(rep.min_distance["self"], ell.min_distance["self"])  # coal's pairs unchanged


def test_the_cli_judges_a_run_with_the_head_it_records(head_run, capsys, robot):
    folder, task, mesh = head_run
    run = load_npz(folder / "R.npz")
    assert run[schema.PATIENT_HEAD_FACES].shape == (len(mesh.faces), 3) and len(str(run[schema.PATIENT_HEAD_SHA256])) == 64
    (folder / "head.stl").rename(folder / "moved.stl")  # the file the run names is never read again
    try:
        capsys.readouterr()
        code = main(["collisions", str(folder / "R.npz")])
        out = capsys.readouterr().out
        assert code in (0, 4) and "the mesh head the file records" in out
        # the printed minimum is the recorded head's, recomputed here on every sample
        scene = CollisionScene(robot, PatientModel.from_arrays(run))
        d = min(scene.distances(q)[scene.groups["arm_head"]].min() for q in run[schema.Q])
        line = next(x for x in out.splitlines() if x.strip().startswith("arm_head"))
        assert float(line.split()[2]) == pytest.approx(d, rel=1e-3)
        # named with a task whose head is another (the ellipsoid): refused, one line, exit 2
        code = main(["collisions", str(folder / "R.npz"), "--task", "task1"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "patient" in err[0]
    finally:
        (folder / "moved.stl").rename(folder / "head.stl")
    # with the task file named again (the user asks for it): the same head, judged
    assert main(["collisions", str(folder / "R.npz"), "--task", str(task)]) in (0, 4)


def test_view_draws_the_recorded_head_as_its_mesh(head_run):
    from robosculpt.view import RunView
    from robosculpt.view.scene_items import Mesh, patient_items

    folder, _, mesh = head_run
    run = load_npz(folder / "R.npz")
    items = patient_items(RunView.from_arrays(run, "R.npz").patient_model())
    head = next(i for i in items if i.key == "head")
    assert isinstance(head, Mesh) and len(head.faces) == len(mesh.faces)
    np.testing.assert_allclose(head.vertices, run[schema.PATIENT_HEAD_VERTICES], rtol=0, atol=1e-12)  # kept in its frame
