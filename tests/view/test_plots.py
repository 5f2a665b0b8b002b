import numpy as np
import pytest

from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.io import load_npz
from robosculpt.task import preset_path
from robosculpt.view import plots


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    task = d / "short.toml"
    task.write_text(
        preset_path("task1").read_text().replace("duration = 60.0", "duration = 10.0").replace('name = "task1"', 'name = "short"')
    )
    out = d / "run.npz"
    assert main(["ik", str(task), "-o", str(out), "--quiet"]) == 0
    return out


def _labels(fig):
    out = set()
    for ax in fig.axes:
        out |= {ax.get_xlabel(), ax.get_ylabel()}
    return out


@pytest.mark.parametrize(
    "fn,labels",
    [
        (plots.desired_task, {"position (m)", "angle (rad)", "q7_d (m)", "time (s)"}),
        (plots.joints, {"displacement (rad, m)", "velocity (rad/s, m/s)", "time (s)"}),
        (plots.errors, {"position error (m)", "orientation error (rad)", "time (s)"}),
        (plots.singular_values, {"singular value of J_aug", "manipulability μ1", "time (s)"}),
    ],
)
def test_run_figures_have_labels_and_png(fn, labels, run_file, tmp_path):
    data = load_npz(run_file)
    fig = fn(data)
    assert labels <= _labels(fig)
    assert "short" in fig._suptitle.get_text()
    png, pdf = plots.save(fig, tmp_path, "fig")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000
    assert pdf.stat().st_size > 1000


def test_map_figures(tmp_path):
    out = tmp_path / "map.npz"
    assert main(["manipulability", "--samples", "4096", "--grid", "0.01", "--workers", "1", "-o", str(out)]) == 0
    data = load_npz(out)
    assert {"x (m)", "y (m)"} <= _labels(plots.point_cloud(data))
    assert {"x (m)", "y (m)"} <= _labels(plots.grid_section(data))


def test_cli_plot(run_file, tmp_path, capsys):
    assert main(["plot", str(run_file), "-o", str(tmp_path / "figs")]) == 0
    names = sorted(p.name for p in (tmp_path / "figs").iterdir())
    for stem in ("desired_task", "joints", "errors", "singular_values"):
        assert f"{stem}.png" in names and f"{stem}.pdf" in names
    bad = tmp_path / "x.npz"
    np.savez(bad, foo=np.zeros(3))
    assert main(["plot", str(bad), "-o", str(tmp_path / "f2")]) == 2
    assert "nothing to plot" in capsys.readouterr().err


def test_collision_distances_figure(tmp_path):
    t = np.linspace(0.0, 10.0, 50)
    data = {
        "task_name": np.array("demo"),
        "collision_t": t,
        "min_distance_arm_head": 0.004 + 0.002 * np.sin(t),
        "min_distance_arm_table": np.full(50, np.inf),
        "min_distance_self": np.full(50, 0.043),
        "collision_margin": np.array(0.005),
    }
    fig = plots.collision_distances(data)
    assert {"time (s)", "minimum distance (mm)"} <= _labels(fig)
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "arm - head" in labels and "self (non-adjacent links)" in labels and "arm - table" not in labels
    margin = next(ln for ln in ax.get_lines() if ln.get_label() == "safety margin")
    assert np.allclose(margin.get_ydata(), 5.0)  # mm
    head = next(ln for ln in ax.get_lines() if ln.get_label() == "arm - head")
    assert np.allclose(head.get_ydata(), 1e3 * data["min_distance_arm_head"])
    png, _ = plots.save(fig, tmp_path, "coll")
    assert png.stat().st_size > 10000


def test_task_views_in_the_section_frame(tmp_path):
    """Figures 4.19-4.20 from a task file: the path lies on the section (z_s = 0) inside r_s."""
    out = tmp_path / "t.npz"
    assert main(["task", "task1", "-o", str(out)]) == 0
    data = load_npz(out)
    fig = plots.task_views(data)
    front, side, top = fig.axes[:3]
    assert (front.get_xlabel(), front.get_ylabel()) == ("x_s (mm)", "y_s (mm)")
    assert (side.get_xlabel(), side.get_ylabel()) == ("y_s (mm)", "z_s (mm)")
    assert (top.get_xlabel(), top.get_ylabel()) == ("x_s (mm)", "z_s (mm)")
    path = next(ln for ln in front.get_lines() if ln.get_label() == "desired tip path")
    x, y = path.get_xdata(), path.get_ydata()
    assert np.hypot(x, y).max() == pytest.approx(20.0, abs=1e-9)  # r_s = 20 mm
    side_path = next(ln for ln in side.get_lines() if ln.get_label() == "desired tip path")
    assert np.abs(side_path.get_ydata()).max() < 1e-9  # z_s = 0: the tip stays on the section
    axes = [ln for ln in front.get_lines() if ln.get_label().startswith("_") and len(ln.get_xdata()) == 2]
    assert len(axes) == 40
    assert main(["plot", str(out), "-o", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "task_views.png").stat().st_size > 10000


def test_placement_comparison_skips_rejected_placements(tmp_path):
    t = np.linspace(0, 1, 11)
    data = {
        "labels": np.array(["Test 1", "Test 2", "far away"]),
        "t_0": t,
        "mu1_0": np.full(11, 7.6e-4),
        "qdot_norm_0": np.full(11, 0.12),
        "t_1": t,
        "mu1_1": np.full(11, 4.6e-4),
        "qdot_norm_1": np.full(11, 0.18),
    }
    fig = plots.placement_comparison(data)
    assert {"manipulability μ1", "joint velocity norm |qdot|", "time (s)"} <= _labels(fig)
    assert [ln.get_label() for ln in fig.axes[0].get_lines()] == ["Test 1", "Test 2"]
    assert np.allclose(fig.axes[1].get_lines()[1].get_ydata(), 0.18)
    with pytest.raises(InvalidInput, match="every placement was rejected"):
        plots.placement_comparison({"labels": np.array(["far away"])})
