import subprocess
import sys

import numpy as np
import pytest

from robosculpt._resources import default_table_path, default_urdf_path
from robosculpt.cli import main
from robosculpt.model import DHTable, Robot
from robosculpt.task import preset_path


def run(*args):
    return subprocess.run([sys.executable, "-m", "robosculpt", *args], capture_output=True, text=True, timeout=300)


def assert_one_line_error(proc, needle):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("robosculpt: error:") and needle in lines[0]
    assert "Traceback" not in proc.stderr


@pytest.mark.subprocess
def test_help_lists_subcommands():
    proc = run("--help")
    assert proc.returncode == 0
    for cmd in ("model", "dh2urdf", "urdf", "task", "ik"):
        assert cmd in proc.stdout


@pytest.mark.subprocess
def test_dh2urdf_writes_loadable_urdf(tmp_path):
    out = tmp_path / "r.urdf"
    proc = run("dh2urdf", str(default_table_path()), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == default_urdf_path().read_text()


@pytest.mark.subprocess
def test_cli_bad_table_and_paths(tmp_path):
    x_urdf, x_npz = str(tmp_path / "x.urdf"), str(tmp_path / "x.npz")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'convention = "standard"\n[[joint]]\nname = "j1"\ntype = "screw"\nd = 0.1\na = 0\nalpha = 0\nlower = -1\nupper = 1\n'
    )
    assert_one_line_error(run("dh2urdf", str(bad), "-o", x_urdf), "joint[0] ('j1').type")
    assert_one_line_error(run("dh2urdf", str(tmp_path / "none.toml"), "-o", x_urdf), "no such DH table")
    assert_one_line_error(run("model", "--urdf", str(tmp_path / "none.urdf")), "no such URDF")
    assert_one_line_error(run("ik", "task1", "--urdf", str(tmp_path / "none.urdf"), "-o", x_npz), "no such URDF")
    assert_one_line_error(run("task", "task9", "-o", x_npz), "no such task file or preset")
    assert_one_line_error(run("ik", "task1", "--gain", "abc", "-o", x_npz), "invalid float value")
    assert_one_line_error(run("task", "task1", "-o", str(tmp_path / "no" / "dir.npz")), "output folder")


@pytest.mark.subprocess
def test_cli_urdf_edit(tmp_path):
    out = tmp_path / "e.urdf"
    assert main(["urdf", "edit", str(default_urdf_path()), "--joint", "joint3", "--xyz", "0", "0.09", "0", "-o", str(out)]) == 0
    table = DHTable.load(default_table_path()).with_joint("joint3", d=0.09)
    q = np.array([0.3, 0.5, 1.2, -1.0, 0.7, 1.5, 0.04])
    assert np.abs(Robot.from_urdf(out).fk(q) - table.fk(q)).max() < 1e-12
    assert_one_line_error(
        run("urdf", "edit", str(default_urdf_path()), "--joint", "jointX", "--xyz", "0", "0", "0", "-o", str(out)),
        "no such joint",
    )


def test_cli_task_writes_named_arrays(tmp_path):
    out = tmp_path / "t.npz"
    assert main(["task", "task2", "-o", str(out)]) == 0
    with np.load(out) as z:
        assert str(z["result_kind"]) == "task"
        for k, shape in [
            ("t", (60001,)),
            ("p", (60001, 3)),
            ("R", (60001, 3, 3)),
            ("v", (60001, 3)),
            ("w", (60001, 3)),
            ("q7", (60001,)),
            ("q7dot", (60001,)),
            ("edge_clearance", (60001,)),
            ("crossing_depth", (60001,)),
        ]:
            assert z[k].shape == shape


def test_cli_ik_short_run_and_failure(tmp_path, capsys):
    task = tmp_path / "short.toml"
    text = preset_path("task1").read_text().replace("duration = 60.0", "duration = 5.0")
    task.write_text(text)
    out = tmp_path / "run.npz"
    assert main(["ik", str(task), "--gains", "1", "1", "1", "-o", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "max position error" in printed and "time per step" in printed
    with np.load(out) as z:
        for k in ("t", "q", "qdot", "qddot", "err_pos", "err_ori", "err_prismatic", "sigma", "manipulability", "p"):
            assert k in z.files
        assert z["q"].shape == (4001, 7) and np.abs(z["err_pos"]).max() < 5e-4  # 12x faster than Task 1
    bad = tmp_path / "bad.npz"
    assert main(["ik", str(task), "--gain", "2000", "-o", str(bad), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "run stopped" in err and "t = " in err
    with np.load(bad) as z:
        assert 0 < z["q"].shape[0] < 4001 and np.all(np.isfinite(z["q"]))
        assert float(z["failure_time"]) > 0


@pytest.mark.parametrize(
    "args,needle",
    [
        (["ik", "task1", "--integrator", "rk45", "-o", "x.npz"], "integrator"),
        (["ik", "task1", "--q0", "0", "0", "-o", "x.npz"], "--q0"),
    ],
)
def test_cli_ik_argument_errors(args, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # "x.npz" would land in tmp_path, were it written
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


@pytest.mark.subprocess
def test_ik_prints_its_tables_without_the_view_and_the_analyses(tmp_path):
    """Command start-up is part of every command: ``robosculpt ik`` imports the text tables only, not the
    scene, the figures, the report, the analyses or their libraries (robosculpt._lazy)."""
    code = (
        "import sys\n"
        "from robosculpt.cli import main\n"
        f"assert main(['ik', 'task1', '--rate', '10', '-o', {str(tmp_path / 'r.npz')!r}, '--quiet']) == 0\n"
        "heavy = ('matplotlib', 'meshcat', 'viser', 'dask', 'distributed', 'trimesh', 'shapely', 'skimage', 'nibabel')\n"
        "print(sorted(m for m in sys.modules if m.startswith(('robosculpt.view', 'robosculpt.analysis')) or m in heavy))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "['robosculpt.view', 'robosculpt.view.text']"
