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
