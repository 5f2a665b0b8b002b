"""The generated cohort (scripts/make_cohort.py, issue 26 item 1): N cases of the patient case varied within ranges,
each a task file the package loads and runs, its drawn parameters in cohort.json and in the files.

Oracles, independent of the generator: the head's breadth and length measured on the written head segmentation
(slicerio: the skin voxels' extent); the cavity's depth on the loaded task's mesh (its local z span) against
cavity.stl's depth times the drawn scale (trimesh); the facial nerve's gap as the least distance between the
nerve's and the mastoid's voxel centres (scipy's cKDTree: at least the surfaces' gap, at most a voxel diagonal
more); the holder's pose from truth.json against the mastoid preset's placement turned and shifted by the drawn
angles (rotations composed here); the registration's own Kabsch fit; the tool frame's forward kinematics of
the IK's joints (Pinocchio) against the task's positions. A cohort of 2 cases (--study) is made once.
"""

from __future__ import annotations

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import slicerio
import trimesh
from scipy.spatial import cKDTree

from robosculpt._resources import presets_dir
from robosculpt.task import load_spec

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "make_cohort.py"
SEED = 3


def load_script():
    sys.path.insert(0, str(SCRIPT.parent))
    spec = importlib.util.spec_from_file_location("make_cohort", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_cohort", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    out = tmp_path_factory.mktemp("cohort") / "c"
    doc = load_script().make_cohort(2, SEED, out, study=True, quiet=True)
    return out, doc


def turn(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def centres(seg, name):
    ijk = np.argwhere(slicerio.segment_mask(seg, name))
    return ijk @ seg["ijkToLPS"][:3, :3].T + seg["ijkToLPS"][:3, 3]


def test_the_files_and_the_drawn_parameters_within_their_ranges(cohort):
    out, doc = cohort
    saved = json.loads((out / "cohort.json").read_text())
    assert saved == json.loads(json.dumps(doc)) and (saved["seed"], saved["n"], saved["study"]) == (SEED, 2, True)
    assert not out.with_name("c.partial").exists()
    ranges = saved["ranges"]
    assert len(ranges) >= 15
    for case in saved["cases"]:
        assert (out / case["file"]).is_file()
        for name in (
            "patient.seg.nrrd",
            "head.seg.nrrd",
            "temporal_ct.nrrd",
            "head_ct.nii.gz",
            "registration.toml",
            "truth.json",
        ):
            assert (out / case["name"] / name).is_file(), name
        assert case["drawn"].keys() == ranges.keys()
        for name, (lo, hi) in ranges.items():
            assert lo <= case["drawn"][name] <= hi, name
    a, b = (c["drawn"] for c in saved["cases"])
    assert all(a[k] != b[k] for k in a)  # each case its own draw


def test_the_head_segmentation_has_the_drawn_breadth_and_length(cohort):
    out, doc = cohort
    for case in doc["cases"]:
        seg = slicerio.read_segmentation(str(out / case["name"] / "head.seg.nrrd"))
        skin = centres(seg, "skin")
        spacing = 2.0
        breadth, length = np.ptp(skin[:, 0]), np.ptp(skin[:, 1])  # LPS x: left-right, y: anterior-posterior
        assert case["drawn"]["head_breadth_mm"] - 2 * spacing <= breadth <= case["drawn"]["head_breadth_mm"]
        assert case["drawn"]["head_length_mm"] - 2 * spacing <= length <= case["drawn"]["head_length_mm"]


def test_each_case_loads_as_its_task_with_the_drawn_cavity_depth(cohort):
    out, doc = cohort
    stl = trimesh.load(presets_dir() / "mastoid" / "cavity.stl", force="mesh")
    for case in doc["cases"]:
        spec = load_spec(out / case["file"])
        assert spec.name == case["name"] and spec.cavity.registration is not None
        assert {c.name for c in spec.cavity.critical} == {"facial_nerve", "chorda_tympani", "sigmoid_sinus"}
        assert (spec.tool.step_over, spec.tool.layer_depth, spec.rate) == (0.9, 0.002, 50.0)  # --study
        local = spec.cavity.to_local(spec.cavity.vertices) * 1e3  # mm, z along the access, 0 at the opening
        depth = -stl.bounds[0, 2] * case["drawn"]["cavity_depth_scale"]
        assert abs(np.ptp(local[:, 2]) - depth) < 0.6, (np.ptp(local[:, 2]), depth)  # the segment's voxels: 0.4-0.6 mm


def test_the_facial_nerve_keeps_the_drawn_gap_to_the_cavity(cohort):
    out, doc = cohort
    for case in doc["cases"]:
        seg = slicerio.read_segmentation(str(out / case["name"] / "patient.seg.nrrd"))
        diagonal = float(np.linalg.norm(seg["ijkToLPS"][:3, :3].sum(axis=1)))
        gap, _ = cKDTree(centres(seg, "mastoid")).query(centres(seg, "facial_nerve"))
        drawn = case["drawn"]["nerve_gap_mm"]
        assert drawn - 0.05 <= gap.min() <= drawn + diagonal, (gap.min(), drawn)


def test_the_head_sits_in_its_holder_as_drawn(cohort):
    """The cavity's frame at the robot: the mastoid preset's placement turned (z y x) about it and shifted."""
    out, doc = cohort
    cav = tomllib.loads((presets_dir() / "mastoid.toml").read_text())["cavity"]
    (ax1, a1), (ax2, a2) = cav["rotation"]
    R_m = turn(ax1, math.degrees(a1)) @ turn(ax2, math.degrees(a2))
    for case in doc["cases"]:
        d = case["drawn"]
        truth = json.loads((out / case["name"] / "truth.json").read_text())
        R, o = np.array(truth["image_to_robot"]["rotation"]), np.array(truth["image_to_robot"]["origin_m"])
        R_ic, t_ic = np.array(truth["cavity_in_image"]["rotation"]), np.array(truth["cavity_in_image"]["origin_mm"])
        holder = turn("z", d["holder_yaw_deg"]) @ turn("y", d["holder_pitch_deg"]) @ turn("x", d["holder_roll_deg"])
        np.testing.assert_allclose(R @ R_ic, holder @ R_m, atol=1e-12)
        shift = np.array([d["holder_shift_x_mm"], d["holder_shift_y_mm"], d["holder_shift_z_mm"]]) * 1e-3
        np.testing.assert_allclose(o + R @ t_ic * 1e-3, np.array(cav["origin"]) + shift, atol=1e-12)
        reg = tomllib.loads((out / case["name"] / "registration.toml").read_text())["registration"]
        image, robot = np.array(reg["image_points"]) * 1e-3, np.array(reg["robot_points"])
        ci, cr = image.mean(0), robot.mean(0)
        U, _, Vt = np.linalg.svd((image - ci).T @ (robot - cr))
        fit = Vt.T @ np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))]) @ U.T
        assert np.degrees(np.arccos(np.clip((np.trace(fit.T @ R) - 1) / 2, -1, 1))) < 1.0  # the fiducials' fit: FLE 0.2 mm


def test_a_case_runs_through_the_ik(cohort):
    from robosculpt.ik import run_spec
    from robosculpt.model import Robot

    out, doc = cohort
    spec = load_spec(out / doc["cases"][0]["file"]).with_rate(10.0)
    robot = Robot.default()
    result = run_spec(robot, spec).result
    assert result.failure is None and np.isfinite(result.q).all()
    p = spec.sample().p
    for k in range(0, len(result.t), max(1, len(result.t) // 7)):
        assert np.linalg.norm(robot.fk(result.q[k])[:3, 3] - p[k]) < 1e-3  # the burr follows the cavity's path


@pytest.mark.slow
def test_the_same_seed_writes_the_same_bytes(cohort, tmp_path):
    """A cohort of one with the seed is the first case of the cohort of two, byte for byte (the header says -n)."""
    out, doc = cohort
    load_script().make_cohort(1, SEED, tmp_path / "one", study=True, quiet=True)
    for f in sorted((out / "case_000").iterdir()):
        assert (tmp_path / "one" / "case_000" / f.name).read_bytes() == f.read_bytes(), f.name
    a, b = (out / "case_000.toml").read_text(), (tmp_path / "one" / "case_000.toml").read_text()
    assert a.replace("-n 2 ", "-n 1 ") == b
    assert json.loads((tmp_path / "one" / "cohort.json").read_text())["cases"][0] == json.loads(json.dumps(doc["cases"][0]))


@pytest.mark.parametrize(
    "args, says",
    [
        (["-n", "0", "-o", "{out}"], "0 cases: expected 1 to 1000"),
        (["-n", "two", "-o", "{out}"], "'two' is not an integer"),
        (["-n", "2", "--seed", "-1", "-o", "{out}"], "expected an integer from 0"),
        (["-n", "2", "-o", "{exists}"], "exists (expected a new folder"),
        (["-o", "{out}"], "the following arguments are required: -n/--cases"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(tmp_path, args, says):
    (tmp_path / "there").mkdir()
    argv = [a.format(out=tmp_path / "new", exists=tmp_path / "there") for a in args]
    run = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("make_cohort: error: ") and says in lines[0], run.stderr
    assert not (tmp_path / "new").exists() and not (tmp_path / "new.partial").exists()
