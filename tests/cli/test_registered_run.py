"""A run of a task placed by ``[registration]`` (issue 24, item 4): the FRE/TRE line of ``ik``, the Monte Carlo
check of the achieved path in ``collisions``, the report and the verdict, and ``export --format slicer`` in the
recorded (registered) image frame without ``--image-frame``.

Oracles: the preset's own files (the export must give back their coordinates: the image's), the fiducials'
closed-form fit (the recorded frame), and the verdict's rule (a run with fiducials whose check did not run is
never ``safe``).
"""

import contextlib
import io
import json

import numpy as np
import pytest
import tomli_w
import tomllib
import trimesh
from oracles.registered_docs import FIDUCIALS, registered_doc
from scipy.spatial import cKDTree

from robosculpt import schema
from robosculpt._resources import preset_path
from robosculpt.analysis.collisions import distances_along
from robosculpt.analysis.registration import run_registration_check
from robosculpt.analysis.verdict import NO_REGISTRATION_CHECK, judge
from robosculpt.cli import main
from robosculpt.model.collision import CollisionScene
from robosculpt.model.robot import Robot
from robosculpt.task import load_spec
from robosculpt.task.registration import register

MASTOID = preset_path("mastoid")


@pytest.fixture(scope="module")
def registered_run(tmp_path_factory):
    """``robosculpt ik`` of the mastoid preset placed by 5 noisy fiducials (FLE 0.2 mm): (task file, run, stdout)."""
    folder = tmp_path_factory.mktemp("registered")
    doc = registered_doc(tomllib.loads(MASTOID.read_text()), noise=2e-4, seed=0)
    doc["cavity"]["file"] = str(MASTOID.parent / doc["cavity"]["file"])
    doc["critical"][0]["file"] = str(MASTOID.parent / doc["critical"][0]["file"])
    toml = folder / "registered.toml"
    toml.write_text(tomli_w.dumps(doc))
    run = folder / "run.npz"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["ik", str(toml), "-o", str(run)]) == 0
    return toml, run, out.getvalue()


def test_ik_prints_fre_and_tre(registered_run):
    _, run, out = registered_run
    (line,) = [x for x in out.splitlines() if x.startswith("registration: ")]
    data = np.load(run)
    fit = register(FIDUCIALS, data[schema.REGISTRATION_ROBOT_POINTS])
    assert f"5 fiducials, FRE {fit.fre * 1e3:.3f} mm" in line and "mm at the cavity" in line and "at facial nerve" in line
    np.testing.assert_allclose(data[schema.IMAGE_FRAME], np.column_stack([fit.rotation, fit.translation]), rtol=0, atol=1e-12)


def test_collisions_names_the_weakest_structure_and_its_probability(registered_run, capsys):
    _, run, _ = registered_run
    capsys.readouterr()
    status = main(["collisions", str(run), "--stride", "200"])
    out = capsys.readouterr().out
    assert status == 0, out
    (verdict,) = [x for x in out.splitlines() if x.startswith("verdict: ")]
    assert "registration: facial nerve keeps its 0.4 mm margin in " in verdict and "of 10000 re-registrations" in verdict
    assert verdict.startswith("verdict: safe: ")


def test_a_run_with_fiducials_unchecked_is_not_safe(registered_run):
    _, run, _ = registered_run
    data = dict(np.load(run))
    robot = Robot.default()
    report = distances_along(CollisionScene(robot, None), data[schema.T], data[schema.Q], 400)
    task = {schema.T: data[schema.TASK_T], **{k: data[k] for k in (schema.REGISTRATION_IMAGE_POINTS, schema.LAYER)}}
    unchecked = judge(report, task)
    assert unchecked.status != "safe" and NO_REGISTRATION_CHECK in [c.reason for c in unchecked.not_run]
    check = run_registration_check(robot, data, draws=10_000, seed=0)
    checked = judge(report, task, registration=check)
    (reg,) = [c for c in checked.checks if c.name.startswith("registration")]
    assert reg.ran and reg.name == "registration (facial nerve)" and reg.value == check.weakest.probability
    # the inflated margin was planned for 0.997: the sampled probability keeps it
    assert check.weakest.probability >= 0.997 - 3 * check.weakest.stderr
    # Fitzpatrick's prediction against the Monte Carlo's RMS (the goal: within 10 %)
    assert check.prediction_error < 0.10


def test_export_slicer_uses_the_registered_frame(registered_run, tmp_path):
    _, run, _ = registered_run
    out = tmp_path / "plan"
    assert main(["export", str(run), "--format", "slicer", "-o", str(out)]) == 0
    files = MASTOID.parent / "mastoid"
    for ply, stl in (("cavity.ply", "cavity.stl"), ("critical_facial_nerve.ply", "nerve.stl")):
        got = np.asarray(trimesh.load(out / ply, process=False).vertices)
        want = np.asarray(trimesh.load(files / stl, process=False).vertices)
        assert max(cKDTree(want).query(got)[0].max(), cKDTree(got).query(want)[0].max()) < 1e-6  # mm
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["slicer"]["image_frame"]["source"].endswith(schema.IMAGE_FRAME)


def test_the_report_prints_the_registration(registered_run, tmp_path):
    from robosculpt.report import write_report

    toml, _, _ = registered_run
    spec = load_spec(toml)
    report = write_report(Robot.default(), spec, tmp_path / "report", collisions=False, cut=False)
    rows = dict(report.rows)
    lines = [v for k, v in report.rows if k == "registration"]
    assert any(v.startswith("5 fiducials, FRE ") for v in lines)  # the task's line
    assert any("facial nerve: 0.400 mm + " in v for v in lines)  # margin + k TRE = inflated
    assert any(v.startswith("Monte Carlo (10000 draws, seed 0)") for v in lines)
    assert "keeps its 0.4 mm margin" in rows["check registration (facial nerve)"]
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())["registration"]
    assert summary["draws"] == 10_000 and summary["prediction_error"] < 0.10
    nerve = summary["critical"]["facial nerve"]
    assert nerve["inflated_margin_m"] == pytest.approx(0.0004 + nerve["k"] * nerve["tre_m"], rel=1e-12)
