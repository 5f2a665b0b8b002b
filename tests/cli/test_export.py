"""``robosculpt export``'s bad inputs: each one exit 2, one stderr line naming the field, and no output at all;
an existing output kept unless --force, then replaced whole. (What the formats hold: tests/export/.)"""

import json
import subprocess
import sys

import numpy as np
import pytest
from oracles.urdf_fk import committed_urdf

from robosculpt.cli import main


def one_error_line(capsys):
    captured = capsys.readouterr()
    assert captured.err.startswith("robosculpt: error: ") and captured.err.count("\n") == 1, captured.err
    return captured.err


def export(*argv):
    return main(["export", *map(str, argv)])


def copy_with(source, path, **changes):
    """The run file ``source`` rewritten with some arrays changed (np.savez: a run as another planner might write it)."""
    arrays = dict(np.load(source))
    arrays.update(changes)
    np.savez(path, **arrays)
    return path


def leftovers(folder):
    """Temporaries an export left beside its output."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("fmt", ["csv", "ros2", "slicer"])
def test_a_run_with_a_nan_is_refused_naming_the_array_and_the_sample(fmt, task1_run_file, tmp_path, capsys):
    run = np.load(task1_run_file)
    q = run["q"].copy()
    q[1234, 2] = np.nan
    bad = copy_with(task1_run_file, tmp_path / "nan.npz", q=q)
    out = tmp_path / "out"
    assert export(bad, "--format", fmt, "--robot-frame" if fmt == "slicer" else "--force", "-o", out) == 2
    err = one_error_line(capsys)
    assert f"{bad}: q" in err and "1234" in err, err
    assert not out.exists() and leftovers(tmp_path) == []


def test_not_a_run_file_is_refused(tmp_path, capsys):
    task = tmp_path / "task.npz"
    assert main(["task", "task1", "-o", str(task)]) == 0
    capsys.readouterr()
    assert export(task, "--format", "csv", "-o", tmp_path / "x.csv") == 2
    assert "the file lacks required arrays" in one_error_line(capsys)
    text = tmp_path / "notes.npz"
    text.write_text("not an archive")
    assert export(text, "--format", "csv", "-o", tmp_path / "x.csv") == 2
    assert str(text) in one_error_line(capsys)
    assert not (tmp_path / "x.csv").exists()


def test_a_cut_file_is_not_a_run(mastoid_run_file, tmp_path, capsys):
    cut = tmp_path / "cut.npz"
    assert main(["simulate", str(mastoid_run_file), "--voxel", "4e-4", "-o", str(cut)]) == 0
    capsys.readouterr()
    assert export(cut, "--format", "csv", "-o", tmp_path / "x.csv") == 2
    assert "the file lacks required arrays" in one_error_line(capsys)  # a cut has t but no q


def test_a_run_that_stopped_early_is_not_exported(task1_run_file, tmp_path, capsys):
    stopped = copy_with(
        task1_run_file,
        tmp_path / "stopped.npz",
        failure_kind=np.array("singular"),
        failure_index=np.array(100),
        failure_time=np.array(0.125),
        failure_message=np.array("sigma_min below 1e-6"),
    )
    assert export(stopped, "--format", "csv", "-o", tmp_path / "x.csv") == 2
    err = one_error_line(capsys)
    assert "the run stopped early (sigma_min below 1e-6)" in err and "0.125" in err, err
    assert not (tmp_path / "x.csv").exists()


def test_an_unknown_format_is_one_line(task1_run_file, tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:  # argparse's own refusal, in the Parser's one line
        export(task1_run_file, "--format", "json", "-o", tmp_path / "x")
    assert stop.value.code == 2
    assert "invalid choice: 'json'" in one_error_line(capsys)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--format", "csv", "--every", "10"], "--every: --every is an option of --format slicer"),
        (["--format", "ros2", "--robot-frame"], "--robot-frame: --robot-frame is an option of --format slicer"),
        (["--format", "slicer", "--every", "0", "--robot-frame"], "--every: not a positive whole number (got 0"),
        (["--format", "slicer", "--image-frame", "task1"], "the task's cavity is a cone: it has no image to place"),
        (["--format", "slicer"], ": image_frame: the run records no image frame"),
        (["--format", "slicer", "--image-frame", "mastoid", "--robot-frame"], "exclude each other"),
    ],
)
def test_bad_options_and_a_run_without_an_image(argv, needle, task1_run_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert export(task1_run_file, *argv, "-o", out) == 2
    assert needle in one_error_line(capsys)
    assert not out.exists() and leftovers(tmp_path) == []


def test_a_recorded_image_frame_is_used_and_not_overridden(mastoid_run_file, tmp_path, capsys):
    """A run that records image_frame (every image task's does) is exported in it; --image-frame placing the image
    elsewhere is then refused."""
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 degrees about z
    o = np.array([0.1, -0.2, 0.3])
    framed = copy_with(mastoid_run_file, tmp_path / "framed.npz", image_frame=np.column_stack([R, o]))
    assert export(framed, "--format", "slicer", "--image-frame", "mastoid", "-o", tmp_path / "a") == 2
    assert "the run records its image frame, and --image-frame places the image elsewhere" in one_error_line(capsys)
    assert export(framed, "--format", "slicer", "--every", "5000", "-o", tmp_path / "b") == 0
    m = json.loads((tmp_path / "b" / "burr_path.mrk.json").read_text())["markups"][0]
    q = np.load(mastoid_run_file)["q"]
    idx = np.r_[np.arange(0, len(q), 5000), len(q) - 1]
    p = committed_urdf().fk(q[idx])[:, :3, 3]
    x, y, z = (1000.0 * (p - o)).T  # R^T (p - o): x' = y, y' = -x
    np.testing.assert_allclose([c["position"] for c in m["controlPoints"]], np.column_stack([y, -x, z]), rtol=0, atol=1e-9)


def test_an_existing_output_is_kept_unless_force(task1_run_file, tmp_path, capsys):
    out = tmp_path / "run.csv"
    out.write_text("the user's file\n")
    assert export(task1_run_file, "--format", "csv", "-o", out) == 2
    assert "the output exists (add --force to replace it)" in one_error_line(capsys)
    assert out.read_text() == "the user's file\n"
    assert export(task1_run_file, "--format", "csv", "--force", "-o", out) == 0
    assert out.read_text().startswith("# robosculpt joint trajectory: ")
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "old.txt").write_text("old")
    assert export(task1_run_file, "--format", "ros2", "-o", folder) == 2
    assert export(task1_run_file, "--format", "ros2", "--force", "-o", folder) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["bag.mcap", "metadata.yaml"]  # the old folder replaced whole
    assert leftovers(tmp_path) == []


@pytest.mark.subprocess
def test_the_command_line_prints_one_line_and_no_traceback(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "robosculpt",
            "export",
            str(tmp_path / "missing.npz"),
            "--format",
            "csv",
            "-o",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("robosculpt: error: ") and "missing.npz" in proc.stderr


def test_the_images_a_run_records_are_in_every_exports_provenance(task1_run_file, tmp_path):
    """Arrays of the image families (issue 24's images, segments, registration) are carried as recorded, whatever
    their exact names within the families; a run without them records an empty table (tests/export/)."""
    recorded = {
        "image_sha256": np.array(["0f" * 32, "a1" * 32]),
        "image_files": np.array(["ct.nrrd", "patient.seg.nrrd"]),
        "segment_names": np.array(["mastoid", "facial_nerve"]),
        "registration_fre": np.array(0.00021),
        "registration_image_points": np.array([[-61.2, 20.4, 33.0], [-50.0, 10.0, 30.0], [-55.0, 25.0, 40.0]]),
    }
    run = copy_with(task1_run_file, tmp_path / "imaged.npz", **recorded)
    assert export(run, "--format", "csv", "-o", tmp_path / "run.csv") == 0
    (line,) = [x for x in (tmp_path / "run.csv").read_text().splitlines() if x.startswith("# provenance: ")]
    csv_images = json.loads(line[len("# provenance: ") :])["images"]
    assert export(run, "--format", "slicer", "--robot-frame", "--every", "4000", "-o", tmp_path / "plan") == 0
    slicer_images = json.loads((tmp_path / "plan" / "provenance.json").read_text())["images"]
    expected = {k: v.tolist() for k, v in recorded.items()}
    assert csv_images == slicer_images == expected


def test_an_image_frame_from_another_task_is_refused(mastoid_run_file, task1_run_file, tmp_path, capsys):
    """--image-frame must be the run's own task: its cavity file placed by the frame gives the run's cavity."""
    from robosculpt._resources import preset_path

    preset = preset_path("mastoid")
    text = preset.read_text().replace('file = "mastoid/', f'file = "{preset.parent}/mastoid/')
    moved = tmp_path / "moved.toml"
    moved.write_text(text.replace("origin = [-0.13120615758428104,", "origin = [-0.1302,"))  # 1 mm along x
    assert export(mastoid_run_file, "--format", "slicer", "--image-frame", moved, "-o", tmp_path / "a") == 2
    err = one_error_line(capsys)
    assert "--image-frame: the task file does not place the run's cavity" in err and "(got '0.001" in err, err
    same = tmp_path / "same.toml"
    same.write_text(text)  # the preset's own numbers, elsewhere: accepted
    assert export(mastoid_run_file, "--format", "slicer", "--image-frame", same, "--every", "9999", "-o", tmp_path / "b") == 0
    assert export(task1_run_file, "--format", "slicer", "--image-frame", same, "-o", tmp_path / "c") == 2
    assert "cavity_vertices: the run is not a mesh task's" in one_error_line(capsys)
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()
