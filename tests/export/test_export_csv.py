"""``robosculpt export --format csv``: the mastoid run's CSV read back by the standard library's csv reader and
float() to the run's t, q and qdot bit for bit (exact by construction: every number is written as repr of its
float64, which reads back to the same double), its header naming the URDF's joints and their units as the URDF's
XML gives them, and its provenance hashing the URDF and the run file as hashlib does."""

import csv
import hashlib
import json

import numpy as np
import pytest

from robosculpt._resources import default_urdf_path
from robosculpt.cli import main


@pytest.fixture(scope="module")
def exported(mastoid_run_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("csv") / "run.csv"
    assert main(["export", str(mastoid_run_file), "--format", "csv", "-o", str(out)]) == 0
    return out


def read(path):
    """(comment lines, header row, float64 table) by the csv module and float()."""
    with open(path, newline="", encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    return comments, rows[0], np.array([[float(x) for x in row] for row in rows[1:]], dtype=np.float64)


def test_the_csv_reads_back_to_the_run_bit_for_bit(exported, mastoid_run_file):
    run = np.load(mastoid_run_file)
    _, header, table = read(exported)
    n = run["q"].shape[1]
    assert header == ["t", *(f"q{i}" for i in range(1, n + 1)), *(f"qdot{i}" for i in range(1, n + 1))]
    expected = np.column_stack([run["t"], run["q"], run["qdot"]])
    assert table.shape == expected.shape == (len(run["t"]), 1 + 2 * n)
    assert np.array_equal(table.view(np.uint64), expected.view(np.uint64))  # the same bits, -0.0 and all


def test_the_header_names_the_urdfs_joints_and_their_units(exported, urdf):
    comments, _, _ = read(exported)
    (columns,) = [c for c in comments if c.startswith("# columns: ")]
    described = columns[len("# columns: ") :].split("; ")
    assert described[0] == "t [s]"
    joints = list(enumerate(zip(urdf.joints, urdf.prismatic, strict=True)))
    expected = [f"q{i + 1} = {j} [{'m' if p else 'rad'}]" for i, (j, p) in joints]
    expected += [f"qdot{i + 1} = {j} [{'m/s' if p else 'rad/s'}]" for i, (j, p) in joints]
    assert described[1:] == expected
    assert urdf.prismatic == [False] * 6 + [True]  # the oracle sees RoBoSculpt's six revolute joints and the stroke


def test_the_provenance_names_the_robot_and_the_run_by_their_hashes(exported, mastoid_run_file, urdf):
    comments, _, _ = read(exported)
    (line,) = [c for c in comments if c.startswith("# provenance: ")]
    prov = json.loads(line[len("# provenance: ") :])
    assert prov["format"] == "csv"
    assert prov["robot"]["sha256"] == hashlib.sha256(default_urdf_path().read_text().encode()).hexdigest()
    assert prov["robot"]["recorded"]["sha256"] == prov["robot"]["sha256"] and prov["robot"]["overridden"] is False
    assert prov["robot"]["joints"] == urdf.joints and prov["robot"]["base_link"] == urdf.base
    assert prov["run"]["sha256"] == hashlib.sha256(mastoid_run_file.read_bytes()).hexdigest()
    run = np.load(mastoid_run_file)
    assert prov["run"]["settings"]["task_name"] == "mastoid" and prov["run"]["settings"]["gains"] == run["gains"].tolist()
    assert prov["versions"]["run_robosculpt"] == str(run["robosculpt_version"])
    # the mastoid preset is placed by hand: its file's frame at the robot is recorded, no image, segment or registration
    assert set(prov["images"]) == {"image_frame"}
    np.testing.assert_array_equal(np.asarray(prov["images"]["image_frame"]), run["image_frame"])
