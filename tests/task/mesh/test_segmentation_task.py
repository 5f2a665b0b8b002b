"""``[cavity] kind = "segmentation"``: a task made of an image's segments (issue 24).

The shipped mastoid's label map (``presets/mastoid/cavity.nii.gz``, 0.25 mm voxels) is rewritten here as a 3D Slicer
segmentation (pynrrd, two layers: the cavity, and the facial nerve voxelised from ``nerve.stl`` on the same grid), with
the same voxel -> world numbers read as LPS. The segment's surface is then the ``kind = "label"`` cavity's, and the plan
the mesh preset's within a label map's resolution.
"""

import hashlib
import subprocess
import sys

import nibabel as nib
import nrrd
import numpy as np
import pytest
from scipy.spatial import cKDTree

from robosculpt._resources import preset_path
from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec
from robosculpt.task.files import spec_from_dict

MASTOID = preset_path("mastoid").parent / "mastoid"


def _grid():
    image = nib.load(str(MASTOID / "cavity.nii.gz"))
    return np.asarray(image.dataobj), np.asarray(image.affine, dtype=float)


def write_case(folder, *, space="LPS", nerve=None):
    """``case.seg.nrrd``: layer 0 the mastoid (label 1), layer 1 the nerve (label 1; default a 3 x 3 x 3 voxel block
    beside the cavity). In RAS the same grid is written with x and y turned over (the LPS points are the same)."""
    labels, affine = _grid()
    data = np.zeros((2, *labels.shape), np.uint8)
    data[0] = labels == 1
    if nerve is None:
        data[1, 100:103, 10:13, 10:13] = 1
    else:
        data[1] = nerve
    sign = np.array([-1.0, -1.0, 1.0]) if space == "RAS" else np.ones(3)
    header = {
        "space": space,
        "space directions": np.vstack([[np.nan] * 3, affine[:3, :3].T * sign]),
        "kinds": ["list", "domain", "domain", "domain"],
        "space origin": affine[:3, 3] * sign,
    }
    for n, name in enumerate(("mastoid", "facial_nerve")):
        header |= {f"Segment{n}_Name": name, f"Segment{n}_LabelValue": "1", f"Segment{n}_Layer": str(n)}
    path = folder / f"case_{space}.seg.nrrd"
    nrrd.write(str(path), data, header)
    return path


def task_doc(path, **cavity):
    """The mastoid preset's task file with its cavity and nerve taken from the segmentation."""
    text = preset_path("mastoid").read_text()
    import tomllib

    doc = tomllib.loads(text)
    doc["cavity"] = {k: v for k, v in doc["cavity"].items() if k not in ("file", "units")}
    doc["cavity"] |= {"kind": "segmentation", "file": str(path), "segment": "mastoid", **cavity}
    doc["critical"] = [{"segment": "facial_nerve", "margin": 0.0004}]
    return doc


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seg")
    return folder, write_case(folder), write_case(folder, space="RAS")


def test_a_segments_cavity_is_the_label_maps_in_lps_or_ras(case):
    """The segment's surface, placed by the preset's origin and rotation, is the label kind's cavity (same voxels, same
    numbers): the same vertices (as a set), opening centre and access frame; written in RAS it lands in the same place."""
    folder, lps, ras = case
    doc = task_doc(lps)
    plain = {k: v for k, v in doc["cavity"].items() if k != "segment"}
    # a segmentation's cavity is smoothed by default (sigma 1 voxel), a NIfTI label map's only when asked: asked here
    label = dict(doc, cavity={**plain, "kind": "label", "file": str(MASTOID / "cavity.nii.gz"), "smoothing": 1.0}, critical=[])
    a = spec_from_dict(label, "label").cavity
    for path in (lps, ras):
        b = spec_from_dict(task_doc(path), "seg").cavity
        assert len(b.vertices) == len(a.vertices) and len(b.faces) == len(a.faces)
        # the blurred masks are float32 (label map vs segment read in a different axis order): 1e-9 m apart at most
        assert cKDTree(a.vertices).query(b.vertices)[0].max() < 1e-8
        assert cKDTree(b.vertices).query(a.vertices)[0].max() < 1e-8
        np.testing.assert_allclose(b.opening_centre, a.opening_centre, atol=1e-8)
        np.testing.assert_allclose(b.rotation, a.rotation, atol=1e-6)
        # the nerve block: voxels (100..102, 10..12, 10..12); its surface spans indices 99.5..102.5 and 9.5..12.5, i.e.
        # LPS x = -14 + 0.25 * (99.5..102.5) = 10.875..11.625 mm, y = -12 + 0.25 * (9.5..12.5) = -9.625..-8.875 mm
        (nerve,) = b.critical
        assert nerve.name == "facial_nerve" and nerve.margin == 0.0004
        from robosculpt.model.rotations import rotation_from_spec  # world -> image: the preset's placement undone

        Rf = rotation_from_spec(doc["cavity"]["rotation"], "r")
        img = (nerve.vertices - np.asarray(doc["cavity"]["origin"])) @ Rf * 1e3
        np.testing.assert_allclose(img.min(axis=0)[:2], (10.875, -9.625), atol=1e-9)
        np.testing.assert_allclose(img.max(axis=0)[:2], (11.625, -8.875), atol=1e-9)


def test_the_task_records_the_images_and_segments_it_used(case, tmp_path):
    folder, lps, _ = case
    other = tmp_path / "nerve.seg.nrrd"
    data, header = nrrd.read(str(lps))
    nrrd.write(str(other), data, header | {"Segment1_Name": "nerve_from_another_scan"})
    doc = task_doc(lps)
    doc["critical"] = [{"segment": "facial_nerve"}, {"segment": "nerve_from_another_scan", "file": str(other), "name": "n2"}]
    arrays = spec_from_dict(doc, "seg").cavity.arrays()
    sha = [hashlib.sha256(p.read_bytes()).hexdigest() for p in (lps, lps, other)]
    assert arrays["segment_sha256"].tolist() == sha
    assert arrays["segment_names"].tolist() == ["mastoid", "facial_nerve", "nerve_from_another_scan"]
    assert arrays["segment_roles"].tolist() == ["cavity", "critical[0]", "critical[1]"]
    assert arrays["segment_files"].tolist() == [str(lps), str(lps), str(other)]
    assert arrays["critical_names"].tolist() == ["facial_nerve", "n2"]


@pytest.mark.parametrize(
    ("change", "field", "text"),
    [
        ({"cavity": {"segment": "sigmoid"}}, "cavity.segment", "one of the segments present: 'mastoid' (label 1, layer 0)"),
        ({"cavity": {"segment": 1.5}}, "cavity.segment", ""),
        ({"cavity": {"units": "mm"}}, "cavity.units", ""),
        ({"cavity": {"origin": None}}, "cavity.origin", "[cavity] origin and rotation"),
        ({"critical": [{"file": "nerve.stl"}]}, "critical[0].segment", ""),
        ({"critical": [{"segment": "facial_nerve", "label": 1}]}, "critical[0].label", ""),
    ],
)
def test_a_bad_segmentation_table_is_refused(case, change, field, text):
    _, lps, _ = case
    doc = task_doc(lps)
    if "cavity" in change:
        doc["cavity"] = {k: v for k, v in (doc["cavity"] | change["cavity"]).items() if v is not None}
    else:
        doc["critical"] = change["critical"]
    with pytest.raises(InvalidInput) as e:
        spec_from_dict(doc, "seg")
    assert e.value.field == field, str(e.value)
    assert text in str(e.value)


def test_robosculpt_task_on_a_missing_segment_exits_2_with_one_line(case, tmp_path):
    import tomli_w

    _, lps, _ = case
    doc = task_doc(lps)
    doc["critical"] = [{"segment": "chorda_tympani"}]
    (tmp_path / "t.toml").write_text(tomli_w.dumps(doc))
    out = tmp_path / "t.npz"
    run = subprocess.run(
        [sys.executable, "-m", "robosculpt", "task", str(tmp_path / "t.toml"), "-o", str(out)], capture_output=True, text=True
    )
    assert run.returncode == 2, run.stderr
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith("robosculpt: error:") and "critical[0].segment" in line and "'facial_nerve'" in line
    assert not out.exists()


@pytest.mark.slow
def test_a_segmentation_plans_the_mastoid_like_the_mesh_preset(tmp_path, capsys):
    """``robosculpt task`` on the segmentation (the nerve voxelised from nerve.stl) against the mesh preset in-process.

    Measured before the finishing rings: 36561 samples (182.8 s) against 37208 (186.0 s), the same 10 layer heights,
    coverage of the STL's cavity 94.1 % against 96.2 %; with them 187.8 s against 206.1 s. Held: duration within 15 %
    (each surface's finishing rings differ), coverage within 2.5 points (the NIfTI preset's own tolerance, same
    cause: a label map's surface lies up to half a voxel, 0.125 mm, from the smooth STL's), the whole layers
    exactly (they follow from the depth). Judged on the voxels, independently of the package's meshes: every burr
    centre, mapped back to the image by the preset's placement, lies in a cavity voxel, and is at least the burr's
    radius plus the nerve's margin, less a voxel (0.25 mm), from every nerve voxel's centre."""
    import trimesh
    from scipy import ndimage

    from robosculpt.cli import main
    from robosculpt.model.rotations import rotation_from_spec

    labels, affine = _grid()
    ijk = np.indices(labels.shape).reshape(3, -1).T
    nerve = trimesh.load(str(MASTOID / "nerve.stl")).contains(ijk @ affine[:3, :3].T + affine[:3, 3]).reshape(labels.shape)
    path = write_case(tmp_path, nerve=nerve)
    import tomli_w

    doc = task_doc(path)
    (tmp_path / "seg.toml").write_text(tomli_w.dumps(doc))
    assert main(["task", str(tmp_path / "seg.toml"), "-o", str(tmp_path / "seg.npz")]) == 0
    capsys.readouterr()
    seg = np.load(tmp_path / "seg.npz")
    mesh = load_spec("mastoid")
    ref = mesh.sample()
    # the finishing rings follow each surface's own cusps (the smoothed voxels' and the STL's differ): the durations
    # within 15 %, the whole layers (multiples of the 1 mm layer depth) the same
    assert seg["t"][-1] == pytest.approx(ref.t[-1], rel=0.15)

    def whole(h):
        h = np.asarray(h)
        return h[np.isclose(h / 1e-3, np.round(h / 1e-3), rtol=0.0, atol=1e-6)]

    np.testing.assert_array_equal(whole(seg["layer_heights"]), whole(ref.extras["layer_heights"]))
    assert abs(mesh.coverage(seg["p"]) - mesh.coverage(ref.p)) < 0.025
    assert seg["critical_clearance"].min() >= 0 and seg["segment_names"].tolist() == ["mastoid", "facial_nerve"]
    # judged on the voxels: LPS mm = R^T (p - origin) 1e3, voxel = (LPS - (-14, -12, -15.125)) / 0.25 (the file's numbers)
    R = rotation_from_spec(doc["cavity"]["rotation"], "r")
    idx = ((seg["p"] - doc["cavity"]["origin"]) @ R * 1e3 - (-14.0, -12.0, -15.125)) / 0.25
    assert labels[tuple(np.rint(idx).astype(int).T)].min() == 1
    to_nerve = ndimage.distance_transform_edt(~nerve, sampling=0.25)
    assert ndimage.map_coordinates(to_nerve, idx.T, order=1).min() > (2.0 + 0.4 - 0.25)
