import numpy as np
import pytest

from robosculpt import plots
from robosculpt.cli import main
from robosculpt.io import load_npz


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    task = d / "short.toml"
    task.write_text(
        open("robosculpt/presets/task1.toml")
        .read()
        .replace("duration = 60.0", "duration = 10.0")
        .replace('name = "task1"', 'name = "short"')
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
