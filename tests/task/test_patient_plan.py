"""The shipped ``patient`` preset planned from its segmentation (issue 24's goals), judged on the segmentation's
voxels read by pynrrd and slicerio, independently of the package's meshes: every burr centre mapped back to the
image (LPS, mm) by the run's recorded image frame lies in the mastoid segment eroded by the burr, and farther than
burr + margin from every critical segment, to the voxels' resolution."""

from __future__ import annotations

import numpy as np
import pytest
import slicerio
from scipy.ndimage import distance_transform_edt

from robosculpt.cli import main
from robosculpt.task import preset_path

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    out = tmp_path_factory.mktemp("patient") / "T.npz"
    assert main(["task", "patient", "-o", str(out)]) == 0
    return dict(np.load(out))


def _segments():
    seg = slicerio.read_segmentation(str(preset_path("patient").parent / "patient" / "patient.seg.nrrd"))
    return seg


def _mask(seg, name):
    for s in seg["segments"]:
        if s["name"] == name:
            voxels = seg["voxels"] if seg["voxels"].ndim == 3 else seg["voxels"][s["layer"]]  # the layer axis first
            return voxels == s["labelValue"]
    raise AssertionError(name)


def _ijk_to_lps(seg):
    ijk_to_lps = np.asarray(seg["ijkToLPS"], dtype=float)
    return ijk_to_lps


def test_the_planned_path_stays_in_the_eroded_mastoid_and_off_every_margin_on_the_voxels(planned):
    seg = _segments()
    A = _ijk_to_lps(seg)
    spacing = np.linalg.norm(A[:3, :3], axis=0)
    frame = planned["image_frame"]  # p_base = R (0.001 p_mm) + o
    R, o = frame[:, :3], frame[:, 3]
    centres_mm = 1000.0 * (planned["p"] - o) @ R  # image LPS, mm
    ijk = np.linalg.solve(A[:3, :3], (centres_mm - A[:3, 3]).T).T
    idx = np.rint(ijk).astype(int)
    r_mm = 1e3 * float(planned["tool_dims"][0])
    tol = 0.5 * float(np.linalg.norm(spacing))  # the nearest voxel centre: half a voxel's diagonal
    cavity = _mask(seg, "mastoid")
    inside = distance_transform_edt(cavity, sampling=spacing)  # mm to the nearest voxel outside the segment
    # the opening: above the skull's plane the burr is in the air; only the centres whose ball is below it count
    depth = np.asarray(planned["p"] - planned["cavity_frame"][:, 3]) @ planned["cavity_frame"][:, 2]
    below = depth < -r_mm * 1e-3
    assert below.sum() > 0.8 * len(depth)
    d_in = inside[idx[below, 0], idx[below, 1], idx[below, 2]]
    assert d_in.min() >= r_mm - tol, d_in.min()
    names = [str(n) for n in planned["critical_names"]]
    margins = {"facial_nerve": 0.5, "chorda_tympani": 0.3, "sigmoid_sinus": 0.5}  # mm, as the preset states them
    assert sorted(names) == sorted(margins)
    for name, margin in margins.items():
        away = distance_transform_edt(~_mask(seg, name), sampling=spacing)
        d = away[idx[:, 0], idx[:, 1], idx[:, 2]]
        assert d.min() >= r_mm + margin - tol, (name, d.min())


def test_the_registered_margins_are_the_stated_ones_widened_by_the_tre(planned):
    """Each margin the planner kept is the preset's, widened (by k TRE, about 1.6 x 0.09 mm here)."""
    widened = dict(zip([str(n) for n in planned["critical_names"]], planned["critical_margins"], strict=True))
    for name, stated in {"facial_nerve": 5e-4, "chorda_tympani": 3e-4, "sigmoid_sinus": 5e-4}.items():
        assert stated + 1e-4 < widened[name] < stated + 2.5e-4, name


def test_the_planned_shaft_is_clear_of_the_bone_the_simulation_models(planned):
    """Issue 25: the planner and the simulation take the bone at the smoothed cavity's rim by one rule
    (robosculpt/task/mesh/rim.py). The planned (desired) poses swept through the simulation's columns at 0.05 mm: the
    shaft meets no bone (it met 0.198 mm of the sliver under the fitted skull plane at the rim, t = 20.6 s, when the
    simulation modelled that sliver as bone and the planner did not), and the planner's own figure says clear."""
    from robosculpt.analysis.cut.scene import CutScene
    from robosculpt.analysis.cut.simulate import simulate_cut

    scene = CutScene.from_arrays(planned)
    assert scene.band > 0.0  # a segmentation's cavity: the planner recorded its rim's band
    axes = np.asarray(planned["R"])[:, :, 2]
    cut = simulate_cut(scene, planned["t"], planned["p"], axes, voxel=5e-5)
    assert float(np.min(planned["shaft_clearance"])) > 0.0
    assert cut.max_shaft_depth == 0.0 and cut.shaft_cut_volume == 0.0, (cut.max_shaft_depth, cut.shaft_first_time)
    assert cut.max_overcut <= 1e-4
