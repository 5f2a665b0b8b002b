"""``robosculpt export --format slicer``: the burr's path read back from the Markups JSON to Pinocchio's FK of q
mapped into the image by a transform written here by hand from the preset's numbers (mastoid.toml's [cavity]
origin and Ry(a) Rz(b)), the Markups fields Slicer's schema v1.0.3 requires, and the PLY models read back by
trimesh to the preset's own STL files (the image the cavity came from: the inverse map lands on its vertices)."""

import json
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from robosculpt._resources import preset_path
from robosculpt.cli import main

#: mastoid.toml's [cavity]: origin (m), rotation [["y", A], ["z", B]].
ORIGIN = np.array([-0.13120615758428104, 0.0, 0.15684040286651337])
A, B = 1.2217304763960306, 1.5707963267948966


def by_hand():
    """R = Ry(A) Rz(B), written out."""
    ca, sa, cb, sb = math.cos(A), math.sin(A), math.cos(B), math.sin(B)
    Ry = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])
    Rz = np.array([[cb, -sb, 0], [sb, cb, 0], [0, 0, 1]])
    return Ry @ Rz


def image_mm(points_m):
    """Base frame (m) -> the cavity file's frame (mm): 1000 R^T (p - o)."""
    return 1000.0 * (np.asarray(points_m) - ORIGIN) @ by_hand()


@pytest.fixture(scope="module")
def folder(mastoid_run_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("slicer") / "plan"
    assert main(["export", str(mastoid_run_file), "--format", "slicer", "--image-frame", "mastoid", "-o", str(out)]) == 0
    return out


def markup(path):
    doc = json.loads(path.read_text())
    assert doc["@schema"].endswith("markups-schema-v1.0.3.json#")
    (m,) = doc["markups"]
    return m


def test_the_curve_reads_back_to_the_burrs_path_in_image_coordinates(folder, mastoid_run_file, urdf):
    run = np.load(mastoid_run_file)
    n = len(run["t"])
    m = markup(folder / "burr_path.mrk.json")
    assert (m["type"], m["coordinateSystem"], m["coordinateUnits"]) == ("Curve", "LPS", "mm")
    points = m["controlPoints"]
    assert 1000 < len(points) <= 2000  # the default: at most 2000 points, no coarser than needed
    every = math.ceil((n - 1) / 1999)
    idx = np.r_[np.arange(0, n, every), n - 1] if (n - 1) % every else np.arange(0, n, every)
    assert len(points) == len(idx) and m["lastUsedControlPointNumber"] == len(idx)
    poses = urdf.fk(run["q"][idx])
    got = np.array([p["position"] for p in points])
    np.testing.assert_allclose(got, image_mm(poses[:, :3, 3]), rtol=0, atol=1e-9)  # mm
    turns = np.array([np.reshape(p["orientation"], (3, 3)) for p in points])
    np.testing.assert_allclose(turns, np.einsum("ji,njk->nik", by_hand(), poses[:, :3, :3]), rtol=0, atol=1e-12)
    assert [p["description"] for p in points] == [f"t = {t!r} s" for t in run["t"][idx].tolist()]
    assert all(p["positionStatus"] == "defined" and len(p["position"]) == 3 for p in points)
    # the control point's types of markups-schema-v1.0.3 (strings, booleans, 3 and 9 numbers)
    for p in points:
        assert all(isinstance(p[k], str) for k in ("id", "label", "description", "associatedNodeID"))
        assert all(isinstance(p[k], bool) for k in ("selected", "locked", "visibility"))
        assert len(p["orientation"]) == 9 and all(isinstance(x, float) for x in p["position"] + p["orientation"])
    assert [p["id"] for p in points] == [str(i + 1) for i in range(len(points))]  # unique ids


def test_the_models_read_back_to_the_presets_own_files(folder):
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["burr_path.mrk.json", "cavity.ply", "critical_facial_nerve.ply", "provenance.json"]
    mastoid = preset_path("mastoid").parent / "mastoid"
    for ply, stl in (("cavity.ply", "cavity.stl"), ("critical_facial_nerve.ply", "nerve.stl")):
        text = (folder / ply).read_text()
        assert text.splitlines()[2] == "comment SPACE=LPS"  # the header comment Slicer reads
        got = trimesh.load(folder / ply, process=False)
        original = trimesh.load(mastoid / stl)  # mm, the file's frame: the image the cavity came from
        assert len(got.faces) == len(original.faces) and len(got.vertices) == len(original.vertices)
        distance, _ = cKDTree(original.vertices).query(got.vertices)
        assert distance.max() < 1e-9  # mm
        assert got.is_watertight
        assert abs(got.volume - original.volume) < 1e-9 * original.volume


def test_the_burrs_path_lies_inside_the_cavity_model(folder):
    m = markup(folder / "burr_path.mrk.json")
    cavity = trimesh.load(folder / "cavity.ply", process=False)
    assert cavity.contains(np.array([p["position"] for p in m["controlPoints"]])).all()


def test_the_provenance_sidecar_records_the_frame_and_the_files(folder, mastoid_run_file):
    prov = json.loads((folder / "provenance.json").read_text())
    frame = prov["slicer"]["image_frame"]
    np.testing.assert_allclose(frame["rotation"], by_hand(), rtol=0, atol=1e-15)
    assert frame["origin_m"] == ORIGIN.tolist()
    assert prov["slicer"]["files"] == ["burr_path.mrk.json", "cavity.ply", "critical_facial_nerve.ply"]
    assert prov["slicer"]["control_points"] == len(markup(folder / "burr_path.mrk.json")["controlPoints"])
    assert prov["format"] == "slicer" and prov["run"]["settings"]["task_name"] == "mastoid"


def test_every_k_and_the_robot_frame_of_a_cone_task(task1_run_file, tmp_path, urdf):
    out = tmp_path / "task1"
    assert main(["export", str(task1_run_file), "--format", "slicer", "--robot-frame", "--every", "1000", "-o", str(out)]) == 0
    run = np.load(task1_run_file)
    n = len(run["t"])  # 48001: every 1000th and the last, which is the 48th
    m = markup(out / "burr_path.mrk.json")
    idx = np.arange(0, n, 1000)
    assert idx[-1] == n - 1 and len(m["controlPoints"]) == len(idx)
    got = np.array([p["position"] for p in m["controlPoints"]])
    np.testing.assert_allclose(got, 1000.0 * urdf.fk(run["q"][idx])[:, :3, 3], rtol=0, atol=1e-9)
    assert "robot's base frame" in m["description"]
    assert sorted(p.name for p in out.iterdir()) == ["burr_path.mrk.json", "provenance.json"]  # a cone has no mesh


def test_the_removed_volume_of_a_cut_file(mastoid_run_file, tmp_path):
    cut = tmp_path / "cut.npz"
    assert main(["simulate", str(mastoid_run_file), "--voxel", "4e-4", "-o", str(cut)]) == 0
    out = tmp_path / "plan"
    assert (
        main(
            ["export", str(mastoid_run_file), "--format", "slicer", "--image-frame", "mastoid", "--cut", str(cut), "-o", str(out)]
        )
        == 0
    )
    data = np.load(cut)
    got = trimesh.load(out / "removed.ply", process=False)
    np.testing.assert_allclose(got.vertices, image_mm(data["removed_vertices"]), rtol=0, atol=1e-9)
    assert np.array_equal(got.faces, data["removed_faces"])
    assert not (out / "cavity.ply").exists()
