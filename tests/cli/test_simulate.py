"""``robosculpt simulate`` (issue 23): a mesh task's run simulated end to end, a deliberately bad run refused with
exit 4 naming its overcut, and what is not a mesh task's run refused with exit 2 and one line naming the array."""

import contextlib
import io

import numpy as np
import pinocchio as pin
import pytest

from robosculpt import schema
from robosculpt._resources import default_urdf_path
from robosculpt.cli import main
from robosculpt.io import load_npz
from robosculpt.view import cut_plots, find_chromium


def _one_error_line(capsys):
    err = capsys.readouterr().err
    assert err.startswith("robosculpt: error: ") and err.count("\n") == 1, err
    return err


def test_a_cone_task_run_is_refused_naming_the_array(task1_run_file, tmp_path, capsys):
    out = tmp_path / "cut.npz"
    assert main(["simulate", str(task1_run_file), "-o", str(out)]) == 2
    err = _one_error_line(capsys)
    assert f"{task1_run_file}: {schema.CAVITY_VERTICES}: not a mesh task's run" in err, err
    assert not out.exists()


def test_a_task_file_is_refused(tmp_path, capsys):
    task = tmp_path / "task.npz"
    assert main(["task", "task1", "-o", str(task)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(task), "-o", str(tmp_path / "cut.npz")]) == 2
    err = _one_error_line(capsys)
    assert f"{task}: the file lacks required arrays (got ['q']" in err, err  # a task has no q(t) to simulate


@pytest.mark.parametrize(
    ("option", "line"),
    [
        (["--voxel", "0"], "robosculpt: error: --voxel: must be positive (got 0.0, expected > 0)"),
        (
            ["--voxel", "1e-6"],
            "robosculpt: error: --voxel: the simulation's pitch is out of range (got 1e-06, expected 1e-05 to 0.001 m)",
        ),
        (["--voxel", "nan"], "robosculpt: error: --voxel: must be finite"),
        (
            ["--overcut-tolerance", "-1e-4"],
            "robosculpt: error: --overcut-tolerance: must not be negative (got -0.0001, expected >= 0)",
        ),
    ],
)
def test_bad_options_are_named_by_their_flags_before_any_work(option, line, tmp_path, capsys):
    out = tmp_path / "cut.npz"
    assert main(["simulate", str(tmp_path / "missing.npz"), *option, "-o", str(out)]) == 2
    err = _one_error_line(capsys)
    assert err.startswith(line), err
    assert not out.exists()


def _simulate(*argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["simulate", *map(str, argv)])
    return status, out.getvalue()


@pytest.fixture(scope="module")
def mastoid_cut(mastoid_run_file, tmp_path_factory):
    path = tmp_path_factory.mktemp("mastoid_cut") / "cut.npz"
    status, printed = _simulate(mastoid_run_file, "-o", path)
    return status, path, printed


@pytest.fixture(scope="module")
def fk_oracle(mastoid_run_file):
    """The burr centres and tool axes by Pinocchio's own FK of the run's q on the committed URDF (not the engine's chain)."""
    model = pin.buildModelFromXML(default_urdf_path().read_text())
    data, frame = model.createData(), model.getFrameId("tool")
    run = load_npz(mastoid_run_file)
    centres, axes = [], []
    for q in run[schema.Q]:
        pin.forwardKinematics(model, data, q)
        M = pin.updateFramePlacement(model, data, frame)
        centres.append(M.translation.copy())
        axes.append(M.rotation[:, 2].copy())
    return run, np.array(centres), np.array(axes)


@pytest.mark.slow
def test_simulate_mastoid_end_to_end(mastoid_cut, fk_oracle, mastoid_run_file):
    status, path, printed = mastoid_cut
    assert status == 0, printed
    cut = load_npz(path)
    assert schema.validate(cut, str(path)) is schema.CUT
    run, centres, axes = fk_oracle
    np.testing.assert_allclose(cut[schema.BURR_CENTRE], centres, atol=1e-12)  # the achieved poses: FK of q(t)
    np.testing.assert_allclose(cut[schema.TOOL_AXIS], axes, atol=1e-12)
    # the achieved path agrees with the desired one within the IK's tracking error
    tracking = np.linalg.norm(run[schema.ERR_POS], axis=1).max()
    assert np.linalg.norm(centres - run[schema.P][: len(centres)], axis=1).max() <= tracking + 1e-9
    assert str(cut[schema.CUT_SOURCE]) == str(mastoid_run_file) and str(cut[schema.TASK_NAME]) == "mastoid"
    np.testing.assert_array_equal(cut[schema.LAYER], run[schema.LAYER][: len(centres)])
    assert str(cut[schema.ROBOT_SHA256]) == str(run[schema.ROBOT_SHA256])  # the provenance every file carries
    # issue 23's goals on mastoid, from the achieved path at 0.05 mm
    assert float(cut[schema.UNCUT_REACHABLE_FRACTION]) <= 0.05
    assert float(cut[schema.MAX_OVERCUT]) <= 1e-4 and float(cut[schema.MAX_SHAFT_DEPTH]) == 0.0
    assert np.all(cut[schema.MIN_CRITICAL_DISTANCE] >= cut[schema.CRITICAL_MARGINS])
    lines = printed.splitlines()
    assert lines[-1].startswith("verdict: safe: the cut kept every limit") and f"wrote {path}" in lines
    rows = {line.split("  ")[1].strip(): line for line in lines if line.startswith("  ") and "  " in line[2:]}
    assert f"{float(cut[schema.UNCUT_FRACTION]):.2%} of the cavity" in rows["cavity left uncut"]
    g = float(cut[schema.MAX_OVERCUT])
    assert (f"max {g * 1e3:.3f} mm" if g > 0 else "none (tolerance 0.1 mm)") in rows["overcut"]
    d = float(cut[schema.MIN_CRITICAL_DISTANCE][0])
    assert (
        f"{d * 1e3:.3f} mm" in rows["removed bone to facial nerve"] and "(margin 0.4 mm)" in rows["removed bone to facial nerve"]
    )
    assert rows["shaft"].endswith("never cuts bone")
    rate = cut[schema.ENGAGEMENT] * 1e9
    later = rate[1:]  # the first step's plunge is its own row, a volume
    assert (
        f"peak {later.max():.4g} mm^3/s" in rows["engagement"]
        and f"median {np.median(later[later > 0]):.4g}" in rows["engagement"]
    )
    plunge = rate[0] * (cut[schema.T][1] - cut[schema.T][0])
    assert f"{plunge:.4g} mm^3 in the first step" in rows["engagement at the start"]
    assert "samples at 0.05 mm voxels in" in rows["simulation"]


@pytest.mark.slow
def test_the_engagement_figure_integrates_to_the_removed_volume(mastoid_cut, tmp_path):
    _, path, _ = mastoid_cut
    cut = load_npz(path)
    assert main(["plot", str(path), "-o", str(tmp_path)]) == 0
    for stem in ("engagement", "residual_map", "layer_uncut"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 20_000 and (tmp_path / f"{stem}.pdf").exists()
    removed = cut_plots.engagement(cut).axes[1].lines[0].get_ydata()[-1]  # mm^3
    # the shaft never cuts: all that is removed is the burr's, inside the cavity or beyond its wall
    expected = (float(cut[schema.CAVITY_VOLUME]) - float(cut[schema.UNCUT_VOLUME]) + float(cut[schema.OVERCUT_VOLUME])) * 1e9
    assert removed == pytest.approx(expected, rel=1e-3)
    bars = [p.get_height() for p in cut_plots.layer_uncut(cut).axes[0].patches]
    np.testing.assert_allclose(bars, cut[schema.LAYER_UNCUT_FRACTION] * 100)


@pytest.mark.slow
def test_a_burr_half_a_millimetre_larger_than_planned_overcuts_half_a_millimetre(mastoid_run_file, tmp_path):
    """The plan keeps the burr's surface on the wall; the same path with a burr 0.5 mm larger (the run's tool_dims
    edited) cuts 0.5 mm into it: exit 4, the verdict naming the overcut, at a point 0.5 mm outside the cavity mesh
    (trimesh's exact distance) and on the larger burr's surface at the time it names."""
    import trimesh

    run = load_npz(mastoid_run_file)
    bad = dict(run)
    tool = run[schema.TOOL_DIMS].copy()
    tool[0] += 5e-4
    bad[schema.TOOL_DIMS] = tool
    source = tmp_path / "bad_run.npz"
    schema.save(source, bad)
    out = tmp_path / "cut.npz"
    status, printed = _simulate(source, "--voxel", "1e-4", "-o", out)
    verdict = printed.splitlines()[-1]
    assert status == 4 and verdict.startswith("verdict: unsafe: overcut"), printed
    cut = load_npz(out)
    g = float(cut[schema.MAX_OVERCUT])
    assert 0.45e-3 <= g <= 0.55e-3 + 1e-4, g
    assert f"overcut {g * 1e3:.3g} mm" in verdict and "above the 0.1 mm tolerance" in verdict
    mesh = trimesh.Trimesh(run[schema.CAVITY_VERTICES], run[schema.CAVITY_FACES], process=False)
    point = cut[schema.MAX_OVERCUT_POINT]
    _, distance, _ = trimesh.proximity.closest_point(mesh, point[None])
    # trimesh's closest point is itself off by a few um near a fine mesh (tests/analysis/cut): a tenth of the voxel
    assert distance[0] == pytest.approx(g, abs=1e-5) and not mesh.contains(point[None])[0]
    k = int(np.argmin(np.abs(cut[schema.T] - float(cut[schema.MAX_OVERCUT_TIME]))))
    assert np.linalg.norm(point - cut[schema.BURR_CENTRE][k]) == pytest.approx(tool[0], abs=1e-4)  # on the burr, one voxel


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.subprocess
@pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed (apt-get install -y chromium)")
def test_a_screenshot_of_the_mastoid_cut_shows_its_residual(mastoid_cut, tmp_path):
    """Headless Chromium sees the residual material (the cyan..violet ramp) of ``view CUT.npz``; hidden, it is gone."""
    from PIL import Image

    from robosculpt.view import screenshot
    from robosculpt.view.cut_scene import CutView, export_cut_html

    def ramp_pixels(png):
        a = np.asarray(Image.open(png).convert("RGB")).astype(int)
        r, b = a[..., 0], a[..., 2]
        return int(((b > 140) & (b - r > 60) & (r < 130)).sum())

    _, path, _ = mastoid_cut
    assert main(["view", str(path), "--screenshot", str(tmp_path / "cut.png")]) == 0
    hidden = export_cut_html(CutView.from_arrays(load_npz(path), str(path), show_residual=False), tmp_path / "hidden.html")
    shown, gone = ramp_pixels(tmp_path / "cut.png"), ramp_pixels(screenshot(hidden.path, tmp_path / "hidden.png").path)
    assert shown > 1000 and gone < shown / 5, (shown, gone)
