import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from robosculpt import analysis as M
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.model import Q_MID, Measures, measures_batch


def _measures(robot, q, jacobian) -> Measures:
    """The measures of one configuration (a batch of one)."""
    m = measures_batch(robot.jacobian(q)[None], jacobian)
    return Measures(m.mu1[0], m.mu2[0], m.mu3[0], m.sigma[0], m.jacobian)


def test_measures_against_det_eigenvalues_and_condition(robot):
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = Q_MID + rng.uniform(-0.5, 0.5, 7) * np.r_[np.ones(6), 0.05]
        J = robot.jacobian(q)
        aug = _measures(robot, q, "augmented")
        Ja = robot.jacobian_augmented(q)
        assert aug.mu1 == pytest.approx(abs(np.linalg.det(Ja)), rel=1e-12)
        assert aug.mu2 == pytest.approx(1.0 / np.linalg.cond(Ja), rel=1e-9)
        assert aug.mu3 == pytest.approx(np.sqrt(np.linalg.eigvalsh(Ja.T @ Ja)[0]), rel=1e-7)
        geo = _measures(robot, q, "geometric")
        assert geo.mu1 == pytest.approx(np.sqrt(np.linalg.det(J @ J.T)), rel=1e-9)
        assert geo.sigma.shape == (6,) and aug.sigma.shape == (7,)


def test_singular_at_zero(robot):
    for jac in ("augmented", "geometric"):
        m = _measures(robot, np.zeros(7), jac)
        assert m.mu1 < 1e-12 and m.mu3 < 1e-12


def test_sampling_reproducible_and_independent_of_chunk():
    a = M.sample_workspace(10000, "wide", seed=5, chunk=4096, workers=1)  # three chunks
    b = M.sample_workspace(10000, "wide", seed=5, chunk=20000, workers=1)  # one chunk
    c = M.sample_workspace(10000, "wide", seed=6, workers=1)
    assert a.drawn == b.drawn == 10000 and a.kept == 10000
    assert np.array_equal(a.q, b.q) and np.array_equal(a.mu1, b.mu1)
    assert not np.array_equal(a.q, c.q)
    box = M.PRESETS["wide"]
    assert np.all(np.abs(a.q - box.q_mid) <= box.dq + 1e-15)


@pytest.mark.subprocess
def test_sampling_independent_of_worker_processes():
    a = M.sample_workspace(10000, "wide", seed=5, chunk=4096, workers=1)
    b = M.sample_workspace(10000, "wide", seed=5, chunk=4096, workers=2)  # three chunks over a pool of two
    assert b.drawn == 10000 and np.array_equal(a.q, b.q) and np.array_equal(a.mu1, b.mu1)


def test_filters_keep_exactly_the_matching_samples(robot):
    everything = M.sample_workspace(8192, "wide", seed=1, workers=1)
    filt = M.THESIS_FILTER
    kept = M.sample_workspace(8192, "wide", seed=1, workers=1, filter=filt)
    brute = []
    for i, q in enumerate(everything.q):
        T = robot.fk(q)
        inside = np.all((T[:3, 3] > filt.box_min) & (T[:3, 3] < filt.box_max))
        angle = Rotation.from_matrix(filt.reference.T @ T[:3, :3]).magnitude()
        if inside and angle < filt.max_angle:
            brute.append(i)
    assert kept.kept > 0
    assert np.array_equal(kept.index, brute)
    assert np.array_equal(kept.q, everything.q[brute])
    # (6.5): R_ref = Ry(1.745) Rz(pi/2) Rx(pi), intrinsic Euler angles in scipy's convention
    assert np.allclose(filt.reference, Rotation.from_euler("YZX", [1.745, np.pi / 2, np.pi]).as_matrix(), atol=1e-12)


def test_grid_cells_mean_min_count():
    rng = np.random.default_rng(2)
    pos = rng.uniform(-0.1, 0.1, (5000, 3))
    val = rng.random(5000)
    g = M.grid_measure(pos, val, 0.02)
    cells = g.cell_of(pos)
    for c in {tuple(x) for x in cells[:50]}:
        sel = np.all(cells == c, axis=1)
        assert g.count[c] == sel.sum()
        assert g.mean[c] == pytest.approx(val[sel].mean(), rel=1e-12)
        assert g.minimum[c] == val[sel].min()
    assert g.count.sum() == 5000
    mean, minimum, count = g.section(0.0)
    assert count.sum() > 0


def test_placement_comparison_reproduces_thesis(robot, task1_spec):
    runs = M.compare_placements(robot, task1_spec, M.thesis_placement_pair(task1_spec))
    t1, t2 = runs
    assert t1.feasible and t2.feasible
    assert t1.mean_mu1 > t2.mean_mu1
    assert t1.mean_qdot < t2.mean_qdot


def test_placement_search_ranks_and_rejects(robot, task1_spec):
    origins = [task1_spec.cone.origin, task1_spec.cone.origin + M.TEST2_OFFSET, np.array([0.6, 0, 0.3])]
    runs = M.search_placements(robot, task1_spec, origins, [task1_spec.cone.rotation])
    assert [r.feasible for r in runs] == [True, True, False]
    assert runs[0].min_mu1 >= runs[1].min_mu1
    assert "ConvergenceError" in runs[2].reason


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(samples=0), "samples"),
        (dict(samples=10, box="medium"), "preset"),
        (dict(samples=10, filter=None, jacobian="spatial"), "jacobian"),
    ],
)
def test_bad_sampling_inputs(kwargs, match):
    with pytest.raises(InvalidInput, match=match):
        M.sample_workspace(**kwargs)


def test_bad_filters_and_grids():
    with pytest.raises(InvalidInput, match=r"box\[y\]"):
        M.Filter(np.zeros(3), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(InvalidInput, match="not a rotation"):
        M.Filter(reference=np.diag([1.0, 1.0, 2.0]), max_angle=0.5)
    with pytest.raises(InvalidInput, match="dq"):
        M.SamplingBox(Q_MID, -np.ones(7))
    with pytest.raises(InvalidInput, match="resolution"):
        M.grid_measure(np.zeros((3, 3)), np.zeros(3), 0.0)


def test_cli_manipulability(tmp_path, capsys):
    out = tmp_path / "map.npz"
    assert main(["manipulability", "--samples", "5000", "--grid", "0.01", "--workers", "1", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "samples drawn / kept" in printed and "mu1 quantiles" in printed
    with np.load(out) as z:
        for k in (
            "q",
            "position",
            "mu1",
            "mu2",
            "mu3",
            "sigma",
            "grid_mean",
            "grid_min",
            "grid_count",
            "grid_origin",
            "grid_resolution",
        ):
            assert k in z.files
        assert z["q"].shape == (5000, 7) and int(z["grid_count"].sum()) == 5000
    assert main(["manipulability", "--samples", "-3", "-o", str(out)]) == 2
    assert main(["manipulability", "--samples", "10", "--box", "0", "0", "0", "0", "1", "1", "-o", str(out)]) == 2


@pytest.mark.parametrize("extra", [[], ["--thesis-filter"], ["--engine", "pinocchio"]])
def test_cli_map_file_is_the_sampled_map(tmp_path, capsys, extra):
    """The file the command samples into (unfiltered) or writes after (filtered) holds the API's map, bit for bit."""
    out = tmp_path / "map.npz"
    argv = ["manipulability", "--samples", "9000", "--chunk", "4096", "--seed", "2", *extra, "-o", str(out), "--quiet"]
    assert main(argv) == 0
    engine = "pinocchio" if "pinocchio" in extra else "kernel"
    assert f"engine                         {engine}" in capsys.readouterr().out
    filt = M.THESIS_FILTER if "--thesis-filter" in extra else None
    api = M.sample_workspace(9000, seed=2, chunk=4096, filter=filt, engine=engine, workers=1)
    with np.load(out) as z:
        for k in ("q", "position", "rotation", "mu1", "mu2", "mu3", "sigma", "index"):
            assert np.array_equal(z[k], getattr(api, k)), k
        assert str(z["engine"]) == engine and z["q"].shape[0] == api.kept
    assert [p.name for p in tmp_path.iterdir()] == ["map.npz"]  # no temporary left beside it


def test_cli_refuses_an_unknown_engine(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["manipulability", "--samples", "10", "--engine", "fast", "-o", str(tmp_path / "m.npz")])
    assert stop.value.code == 2
    assert "engine" in capsys.readouterr().err and not (tmp_path / "m.npz").exists()


@pytest.mark.subprocess
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_map_leaves_no_file(tmp_path, sig):
    """Stopped while its threads write into the output file: exit 130, and neither the file nor its temporary remains."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "m.npz"
    argv = [sys.executable, "-m", "robosculpt", "manipulability", "--samples", "20000000", "-o", str(out), "--quiet"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(tmp_path.iterdir()) and time.monotonic() < deadline:  # the temporary appears once sampling starts
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip() == "robosculpt: interrupted"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.subprocess
def test_a_filtered_map_needs_memory_for_the_rows_kept_not_the_samples_drawn():
    """4e6 samples through the thesis filter keep ~24k rows: the process stays near its size at start."""
    import subprocess
    import sys

    code = (
        "import resource, sys, tempfile, os\n"
        "from robosculpt.cli import main\n"
        "out = os.path.join(tempfile.mkdtemp(), 'f.npz')\n"
        "assert main(['manipulability', '--samples', '4000000', '--thesis-filter', '-o', out, '--quiet']) == 0\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    small = (
        "import resource; import robosculpt.analysis, robosculpt.cli; print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    peak = int(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()[-1])
    start = int(subprocess.run([sys.executable, "-c", small], capture_output=True, text=True, check=True).stdout.split()[-1])
    assert peak - start < 250_000, f"{(peak - start) / 1e3:.0f} MB more than at start"  # KiB; 264 MB unfiltered


@pytest.mark.subprocess
def test_a_full_disk_is_one_error_line_and_no_file(tmp_path):
    """An 8 MB file system for a 24 MB map: refused before any sampling (a mapped page without disk would kill it)."""
    import subprocess
    import sys

    from oracles.processes import small_tmpfs

    with small_tmpfs(tmp_path / "small") as folder:
        argv = [sys.executable, "-m", "robosculpt", "manipulability", "--samples", "100000", "-o", str(folder / "m.npz")]
        proc = subprocess.run([*argv, "--quiet"], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert (
            proc.stderr.count("\n") == 1
            and "not enough free disk space" in proc.stderr
            and "(expected 24 MB free in its folder)" in proc.stderr
        )
        assert list(folder.iterdir()) == []
