"""The mastoid preset end to end (issue 14): report (task -> IK -> collisions -> figures -> scene) and view."""

import json

import numpy as np
import pytest

from robosculpt import schema
from robosculpt.cli import main
from robosculpt.io import load_npz

pytestmark = pytest.mark.subprocess


@pytest.fixture(scope="module")
def mastoid_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mastoid_report")
    assert main(["report", "mastoid", "-o", str(folder), "--quiet"]) == 0
    return folder


@pytest.mark.slow
def test_report_mastoid_tracks_and_keeps_the_arm_off_the_head(mastoid_report):
    summary = json.loads((mastoid_report / "summary.json").read_text())
    assert summary["task"] == "mastoid" and summary["failure"] is None
    assert summary["max_err_pos_m"] <= 1e-5
    assert summary["collisions"]["min_distance_m"]["arm_head"] >= 0.005
    assert (mastoid_report / "figures" / "layers.png").stat().st_size > 10_000
    run = load_npz(mastoid_report / "run.npz")
    # the run file carries the meshes and the layers, and the tool followed the layered path
    assert run[schema.CAVITY_FACES].shape[1] == 3 and run[schema.CRITICAL_NAMES].tolist() == ["facial nerve"]
    assert np.linalg.norm(run[schema.ERR_POS], axis=1).max() <= 1e-5
    assert run[schema.LAYER].max() >= 8


def test_view_of_a_mastoid_run_draws_the_meshes(mastoid_report):
    from robosculpt.view import RunView
    from robosculpt.view.scene import Scene  # noqa: F401  (the scene reads RunView.meshes)

    view = RunView.from_arrays(load_npz(mastoid_report / "run.npz"), "run.npz")
    names = [name for name, _, _ in view.meshes]
    assert names == ["cavity", "facial nerve"]
    cavity = view.meshes[0]
    run = load_npz(mastoid_report / "run.npz")
    np.testing.assert_array_equal(cavity[1], run[schema.CAVITY_VERTICES])
    nerve_v, nerve_f = view.meshes[1][1], view.meshes[1][2]
    assert nerve_f.max() < len(nerve_v)  # re-indexed into its own vertices
    import trimesh

    assert trimesh.Trimesh(nerve_v, nerve_f).is_watertight


@pytest.mark.slow
def test_report_mastoid_simulates_the_cut_of_the_achieved_run(mastoid_report):
    """Issue 23: the report's verdict holds the cut's checks, its summary the cut's figures, beside cut.npz."""
    summary = json.loads((mastoid_report / "summary.json").read_text())
    cut = load_npz(mastoid_report / "cut.npz")
    assert schema.validate(cut, "cut.npz") is schema.CUT and str(cut[schema.CUT_SOURCE]) == "run.npz"
    run = load_npz(mastoid_report / "run.npz")
    assert len(cut[schema.T]) == len(run[schema.T]) and float(cut[schema.CUT_VOXEL]) == 5e-5
    checks = {c["name"]: c for c in summary["verdict"]["checks"]}
    assert checks["overcut"]["value_m"] == float(cut[schema.MAX_OVERCUT])
    assert checks["overcut"]["limit_m"] == 1e-4 and checks["overcut"]["upper_bound"] and checks["overcut"]["ok"]
    assert checks["shaft cutting"]["ok"] and checks["removed bone to facial nerve"]["ok"]
    assert checks["removed bone to facial nerve"]["value_m"] == float(cut[schema.MIN_CRITICAL_DISTANCE][0])
    assert not {"overcut", "shaft cutting"} & {c["name"] for c in summary["verdict"]["not_run"]}
    s = summary["cut"]
    assert s["uncut_fraction"] == float(cut[schema.UNCUT_FRACTION]) and s["max_overcut_m"] == float(cut[schema.MAX_OVERCUT])
    assert s["critical"]["facial nerve"]["margin_m"] == 4e-4 and s["shaft_first_time_s"] is None
    for stem in ("engagement", "residual_map", "layer_uncut"):
        assert (mastoid_report / "figures" / f"{stem}.png").stat().st_size > 10_000
    index = (mastoid_report / "index.html").read_text()
    assert "check overcut" in index and "cavity left uncut" in index and 'href="cut.npz"' in index
    from robosculpt.view import PATHS, read_static_html

    nodes = read_static_html(mastoid_report / "scene.html")
    residual = nodes[PATHS["residual"]]["object"]["geometries"][0]["data"]["attributes"]
    assert len(residual["color"]["array"]) == 3 * len(cut[schema.RESIDUAL_VERTICES])  # coloured by its thickness


@pytest.mark.slow
def test_report_no_cut_lists_the_cut_checks_as_not_run(tmp_path):
    folder = tmp_path / "rep"
    argv = [
        "report",
        "mastoid",
        "-o",
        str(folder),
        "--quiet",
        "--no-cut",
        "--no-collisions",
        "--fps",
        "2",
        "--path-points",
        "200",
    ]
    assert main(argv) == 0
    summary = json.loads((folder / "summary.json").read_text())
    not_run = {c["name"]: c["reason"] for c in summary["verdict"]["not_run"]}
    assert not_run["overcut"].startswith("no cut simulated") and not_run["shaft cutting"].startswith("no cut simulated")
    assert "overcut" not in {c["name"] for c in summary["verdict"]["checks"]}
    assert summary["verdict"]["status"] == "incomplete"  # never safe by omission
    assert "cut" not in summary and not (folder / "cut.npz").exists()


@pytest.mark.slow
def test_view_of_a_run_with_its_cut(mastoid_report, tmp_path, capsys):
    page = tmp_path / "scene.html"
    argv = ["view", str(mastoid_report / "run.npz"), "--cut", str(mastoid_report / "cut.npz"), "--html", str(page)]
    assert main([*argv, "--fps", "1", "--path-points", "200", "--no-collisions"]) == 0
    from robosculpt.view import PATHS, read_static_html

    nodes = read_static_html(page)
    assert PATHS["residual"] in nodes and PATHS["removed"] in nodes
    assert any(p.startswith(PATHS["visuals"]) for p in nodes)  # over the arm's run
    capsys.readouterr()
    other = tmp_path / "other_cut.npz"
    cut = load_npz(mastoid_report / "cut.npz")
    cut[schema.CAVITY_VERTICES] = cut[schema.CAVITY_VERTICES] + 1e-3
    schema.save(other, cut)
    assert main(["view", str(mastoid_report / "run.npz"), "--cut", str(other), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert f"{other}: {schema.CAVITY_VERTICES}: the cut is not of this run's cavity" in err and err.count("\n") == 1
    assert not (tmp_path / "x.html").exists()
