"""The shipped synthetic temporal-bone case (issue 24, part 6; scripts/make_sample_patient.py), read back
by the formats' own libraries: pynrrd, slicerio, nibabel, pydicom, tomllib and json.

Oracles, independent of the script: the grids' voxel -> LPS maps written out by hand here (spacing,
two small turns, origin); the tissues at hand-chosen points from the head's ellipsoids alone
(semi-axes stated here); trimesh's volume and centroid of the shipped cavity.stl placed at the robot
by the mastoid preset's numbers (Ry Rz composed here); a Kabsch registration of the fiducials
written here; Fitzpatrick's TRE for the registration's tolerance. The script runs once into a temporary
folder (with its DICOM series); the shipped files are compared with that run.
"""

import importlib.util
import json
import math
import sys
from pathlib import Path

import nibabel as nib
import nrrd
import numpy as np
import pydicom
import pytest
import slicerio
import trimesh
from oracles import nearest_faces
from scipy.spatial import cKDTree

from robosculpt._resources import preset_names, presets_dir

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = presets_dir() / "patient"
FILES = (
    "temporal_ct.nrrd",
    "patient.seg.nrrd",
    "head_ct.nii.gz",
    "head.seg.nrrd",
    "fiducials.mrk.json",
    "registration.toml",
    "truth.json",
)
# the head, by hand (LPS, mm): centre and the semi-axes of the skull's outer and inner tables and of the skin
CENTRE = np.array([0.0, 10.0, 20.0])
SKULL_OUT, SKULL_IN, SKIN = np.array([72.0, 92.0, 82.0]), np.array([66.0, 86.0, 76.0]), np.array([78.0, 98.0, 88.0])
SEGMENTS = {"skin": (0, 1), "mastoid": (1, 1), "facial_nerve": (1, 2), "sigmoid_sinus": (1, 3), "chorda_tympani": (1, 4)}
CT_HU = {
    "air": -1000,
    "soft": 40,
    "brain": 35,
    "skull": 1700,
    "mastoid": 1400,
    "cell": -900,
    "blood": 55,
    "nerve": 45,
    "screw": 3071,
}


def turn(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


# the grids, by hand: voxel (i, j, k) at origin + D (i, j, k), D = Rz Rx diag(spacing)
TEMPORAL_D = turn("z", 5.0) @ turn("x", -3.0) @ np.diag([0.4, 0.4, 0.6])
TEMPORAL_O, TEMPORAL_SHAPE = np.array([-83.0, -10.0, -33.0]), (150, 180, 110)
HEAD_D = turn("z", -2.0) @ np.diag([2.0, 2.0, 2.0])
HEAD_O, HEAD_SHAPE = np.array([-89.0, -92.0, -75.0]), (86, 106, 96)


def voxel(D, o, p):
    """The nearest voxel (i, j, k) to the LPS point p on the grid origin o + D ijk."""
    return tuple(int(v) for v in np.round(np.linalg.solve(D, np.asarray(p) - o)))


def centres(D, o, ijk):
    return o + np.asarray(ijk) @ D.T


def level(p, semi):
    return float((((np.asarray(p) - CENTRE) / semi) ** 2).sum())


def on_ray(u, semi):
    """Distance from the head's centre along the unit u to the ellipsoid of semi-axes ``semi``."""
    return 1.0 / math.sqrt(((u / semi) ** 2).sum())


def load_script():
    path = ROOT / "scripts" / "make_sample_patient.py"
    spec = importlib.util.spec_from_file_location("make_sample_patient", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_sample_patient", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """One run of the script into a temporary folder, with the DICOM series."""
    out = tmp_path_factory.mktemp("case")
    load_script().main(out / "case", out / "dicom")
    return out / "case", out / "dicom"


@pytest.fixture(scope="module")
def ct(made):
    return nrrd.read(str(made[0] / "temporal_ct.nrrd"))


@pytest.fixture(scope="module")
def seg(made):
    return slicerio.read_segmentation(str(made[0] / "patient.seg.nrrd"))


@pytest.fixture(scope="module")
def truth(made):
    return json.loads((made[0] / "truth.json").read_text())


def test_the_temporal_ct_is_oblique_anisotropic_lps_hu(ct):
    hu, h = ct
    assert hu.dtype == np.int16 and hu.shape == TEMPORAL_SHAPE
    assert h["space"] == "left-posterior-superior"
    np.testing.assert_allclose(h["space directions"], TEMPORAL_D.T, atol=1e-12)
    np.testing.assert_allclose(h["space origin"], TEMPORAL_O, atol=1e-12)
    assert np.degrees(np.arccos(TEMPORAL_D[2, 2] / 0.6)) > 2.0  # the slices' normal leaves z by a few degrees


@pytest.mark.parametrize(
    "direction, between, tissue",
    [
        ((-1.0, -0.15, 0.05), ("SKULL_IN", "SKULL_OUT"), "skull"),
        ((-1.0, -0.15, 0.05), ("SKULL_OUT", "SKIN"), "soft"),
        ((-1.0, -0.15, 0.05), ("SKIN", None), "air"),
        ((-1.0, -0.15, 0.05), (None, "SKULL_IN"), "brain"),
        ((-1.0, -0.05, 0.12), ("SKULL_IN", "SKULL_OUT"), "skull"),
        ((-1.0, -0.05, 0.12), ("SKULL_OUT", "SKIN"), "soft"),
    ],
)
def test_ct_values_at_hand_chosen_voxels(ct, direction, between, tissue):
    """On rays from the head's centre away from the ear (anterior-lateral, superior-lateral): midway between two
    ellipsoids (4 mm past the skin, 4 mm inside the inner table), the nearest voxel holds that tissue's HU."""
    hu, _ = ct
    u = np.array(direction) / np.linalg.norm(direction)
    semi = {"SKULL_IN": SKULL_IN, "SKULL_OUT": SKULL_OUT, "SKIN": SKIN}
    lo, hi = between
    s = (
        (on_ray(u, semi[lo]) + on_ray(u, semi[hi])) / 2
        if lo and hi
        else on_ray(u, semi[lo]) + 4
        if lo
        else on_ray(u, semi[hi]) - 4
    )
    ijk = voxel(TEMPORAL_D, TEMPORAL_O, CENTRE + s * u)
    assert all(0 <= i < n for i, n in zip(ijk, TEMPORAL_SHAPE, strict=True))
    assert hu[ijk] == CT_HU[tissue], (ijk, hu[ijk])


def test_the_screws_are_titanium_on_the_bone_under_the_skin(made, ct):
    hu, _ = ct
    doc = json.loads((made[0] / "fiducials.mrk.json").read_text())
    (markups,) = doc["markups"]
    assert markups["type"] == "Fiducial" and markups["coordinateSystem"] == "LPS" and markups["coordinateUnits"] == "mm"
    points = np.array([p["position"] for p in markups["controlPoints"]])
    assert 4 <= len(points) <= 6
    for p in points:
        inward = (CENTRE - p) / np.linalg.norm(CENTRE - p)
        assert hu[voxel(TEMPORAL_D, TEMPORAL_O, p)] == CT_HU["screw"]
        assert hu[voxel(TEMPORAL_D, TEMPORAL_O, p + 3.0 * inward)] in (CT_HU["skull"], CT_HU["mastoid"])
        assert level(p, SKULL_OUT) > 1.0 > level(p, SKIN)  # outside the bone, inside the skin


def test_the_exposure_is_open_over_the_mastoid_cortex(ct, truth):
    """The opening's centre (cavity.stl's origin placed): air 3 mm out along its axis, mastoid bone 1 mm in."""
    hu, _ = ct
    R, t = np.array(truth["cavity_in_image"]["rotation"]), np.array(truth["cavity_in_image"]["origin_mm"])
    assert hu[voxel(TEMPORAL_D, TEMPORAL_O, t + 3.0 * R[:, 2])] == CT_HU["air"]
    assert hu[voxel(TEMPORAL_D, TEMPORAL_O, t - 1.0 * R[:, 2])] == CT_HU["mastoid"]


def test_slicerio_reads_the_segments_by_name_label_and_layer(made, seg, ct):
    assert slicerio.segment_names(seg) == list(SEGMENTS)
    assert seg["masterRepresentation"] == "Binary labelmap" and seg["referenceImageExtentOffset"] == [0, 0, 0]
    assert seg["containedRepresentationNames"] == ["Binary labelmap"]
    np.testing.assert_allclose(seg["ijkToLPS"][:3, :3], TEMPORAL_D, atol=1e-12)
    np.testing.assert_allclose(seg["ijkToLPS"][:3, 3], TEMPORAL_O, atol=1e-12)
    assert seg["voxels"].shape == (2, *TEMPORAL_SHAPE)  # overlapping segments: 4-D, the layer axis first
    header = nrrd.read_header(str(made[0] / "patient.seg.nrrd"))
    assert np.isnan(header["space directions"][0]).all() and header["kinds"] == ["list", "domain", "domain", "domain"]
    for name, (layer, label) in SEGMENTS.items():
        s = slicerio.segment_from_name(seg, name)
        assert (s["layer"], s["labelValue"]) == (layer, label)
        mask = slicerio.segment_mask(seg, name)
        assert mask.sum() > 0
        hit = np.argwhere(mask)
        assert s["extent"] == [int(v) for pair in zip(hit.min(0), hit.max(0), strict=True) for v in pair]
    hu = ct[0]
    assert np.array_equal(slicerio.segment_mask(seg, "skin"), hu > -500)
    assert set(np.unique(hu[slicerio.segment_mask(seg, "facial_nerve")])) == {CT_HU["nerve"]}
    assert set(np.unique(hu[slicerio.segment_mask(seg, "chorda_tympani")])) == {CT_HU["nerve"]}
    assert set(np.unique(hu[slicerio.segment_mask(seg, "sigmoid_sinus")])) == {CT_HU["blood"]}
    cavity = hu[slicerio.segment_mask(seg, "mastoid")]
    assert set(np.unique(cavity)) == {CT_HU["mastoid"], CT_HU["cell"]}  # pneumatised bone
    assert 0.03 < (cavity == CT_HU["cell"]).mean() < 0.5


def test_the_head_scan_nifti_and_its_skin(made):
    img = nib.load(str(made[0] / "head_ct.nii.gz"))
    ras = np.diag([-1.0, -1.0, 1.0, 1.0]) @ np.block([[HEAD_D, HEAD_O[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    sform, scode = img.get_sform(coded=True)
    qform, qcode = img.get_qform(coded=True)
    assert (int(scode), int(qcode)) == (1, 1)
    np.testing.assert_allclose(sform, ras, atol=1e-4)  # float32 in the header
    np.testing.assert_allclose(qform, ras, atol=1e-4)
    hu = np.asarray(img.dataobj)
    assert hu.dtype == np.int16 and hu.shape == HEAD_SHAPE
    vertex = lambda s: CENTRE + np.array([0.0, 0.0, s])  # noqa: E731 - the top of the head
    for p, tissue in ((CENTRE, "brain"), (vertex(79.0), "skull"), (vertex(85.0), "soft"), (vertex(93.0), "air")):
        r = np.array([-p[0], -p[1], p[2], 1.0])  # LPS -> RAS
        ijk = tuple(int(v) for v in np.round(np.linalg.solve(ras, r)[:3]))
        assert hu[ijk] == CT_HU[tissue], (p, tissue)
    skin = slicerio.read_segmentation(str(made[0] / "head.seg.nrrd"))
    assert slicerio.segment_names(skin) == ["skin"] and skin["voxels"].ndim == 3  # no overlap: 3-D
    np.testing.assert_allclose(skin["ijkToLPS"][:3, :3], HEAD_D, atol=1e-12)
    assert np.array_equal(slicerio.segment_mask(skin, "skin"), hu > -500)


def test_the_dicom_series_is_the_ct_in_uniform_slices(made, ct):
    files = sorted(made[1].glob("*.dcm"))
    assert len(files) == TEMPORAL_SHAPE[2]
    slices = [pydicom.dcmread(f) for f in files]
    first = slices[0]
    row, col = np.array(first.ImageOrientationPatient[:3], float), np.array(first.ImageOrientationPatient[3:], float)
    np.testing.assert_allclose(row, TEMPORAL_D[:, 0] / 0.4, atol=1e-8)
    np.testing.assert_allclose(col, TEMPORAL_D[:, 1] / 0.4, atol=1e-8)
    normal = np.cross(row, col)
    for s in slices:
        assert s.SOPClassUID == "1.2.840.10008.5.1.4.1.1.2" and s.Modality == "CT"
        assert (s.StudyInstanceUID, s.SeriesInstanceUID, s.FrameOfReferenceUID) == (
            first.StudyInstanceUID,
            first.SeriesInstanceUID,
            first.FrameOfReferenceUID,
        )
        assert list(s.ImageOrientationPatient) == list(first.ImageOrientationPatient)
        assert [float(v) for v in s.PixelSpacing] == [0.4, 0.4] and float(s.SliceThickness) == 0.6
    assert len({s.SOPInstanceUID for s in slices}) == len(slices)
    slices.sort(key=lambda s: float(np.array(s.ImagePositionPatient, float) @ normal))
    ipp = np.array([s.ImagePositionPatient for s in slices], float)
    np.testing.assert_allclose(ipp[0], TEMPORAL_O, atol=1e-6)
    np.testing.assert_allclose(np.diff(ipp @ normal), 0.6, atol=2e-6)  # uniform along the normal
    np.testing.assert_allclose(np.cross(ipp - ipp[0], normal), 0.0, atol=2e-6)  # stacked along it: no gantry tilt
    volume = np.stack([s.pixel_array * float(s.RescaleSlope) + float(s.RescaleIntercept) for s in slices], axis=-1)
    assert np.array_equal(volume.transpose(1, 0, 2), ct[0])  # rows are j, columns i


def cavity_at_robot():
    """cavity.stl (mm) placed as the mastoid preset places it: p = origin + Ry(a) Rz(b) p (m)."""
    doc = tomllib.loads((presets_dir() / "mastoid.toml").read_text())["cavity"]
    (ax1, a), (ax2, b) = doc["rotation"]
    assert (ax1, ax2) == ("y", "z")
    R = turn("y", math.degrees(a)) @ turn("z", math.degrees(b))
    mesh = trimesh.load(presets_dir() / "mastoid" / "cavity.stl", force="mesh")
    return mesh, np.asarray(doc["origin"]) + R @ mesh.center_mass * 1e-3


def test_the_mastoid_segment_is_the_shipped_cavity(seg, truth):
    """Its volume is cavity.stl's within the voxels' error, and its voxels lie inside cavity.stl placed in the image."""
    mesh, _ = cavity_at_robot()
    mask = slicerio.segment_mask(seg, "mastoid")
    voxel_volume = abs(np.linalg.det(TEMPORAL_D))
    assert mask.sum() * voxel_volume == pytest.approx(mesh.volume, rel=0.02)  # measured: 1750 vs 1750 mm^3
    R, t = np.array(truth["cavity_in_image"]["rotation"]), np.array(truth["cavity_in_image"]["origin_mm"])
    local = (centres(TEMPORAL_D, TEMPORAL_O, np.argwhere(mask)) - t) @ R
    assert nearest_faces.signed_distance(mesh, local[::7]).min() > -0.05


def kabsch(a, b):
    """The rigid (R, t) minimising |R a + t - b| (no reflection)."""
    ca, cb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ S @ U.T
    return R, cb - R @ ca


def test_the_fiducials_register_the_mastoid_onto_the_mastoid_presets_cavity(made, seg, truth):
    reg = tomllib.loads((made[0] / "registration.toml").read_text())["registration"]
    image, robot, fle = np.array(reg["image_points"]), np.array(reg["robot_points"]), reg["fle"]
    marks = json.loads((made[0] / "fiducials.mrk.json").read_text())["markups"][0]["controlPoints"]
    np.testing.assert_array_equal(image, [p["position"] for p in marks])
    assert fle == 0.0002 and 0.5 < reg["confidence"] < 1
    centred = image - image.mean(0)
    spread = np.linalg.svd(centred, compute_uv=False)
    assert spread[1] > 20.0  # mm: far from collinear (screws on the skull around the ear: nearly coplanar, spread[2] ~ 1 mm)
    R, t = kabsch(image * 1e-3, robot)
    fre = np.sqrt(((image * 1e-3 @ R.T + t - robot) ** 2).sum(1).mean())
    assert fre < 2 * fle
    mask = slicerio.segment_mask(seg, "mastoid")
    centroid = centres(TEMPORAL_D, TEMPORAL_O, np.argwhere(mask)).mean(0) * 1e-3
    _, target = cavity_at_robot()
    R_true, o_true = np.array(truth["image_to_robot"]["rotation"]), np.array(truth["image_to_robot"]["origin_m"])
    assert np.linalg.norm(o_true + R_true @ centroid - target) < 5e-5  # the true map: voxelisation only (measured 11 um)
    # Fitzpatrick, West & Maurer (1998): TRE^2 = FLE^2 / N (1 + 1/3 sum_k d_k^2 / f_k^2) in the fiducials' principal axes
    _, _, Vt = np.linalg.svd(centred * 1e-3)
    q, d = (centred * 1e-3) @ Vt.T, (centroid - image.mean(0) * 1e-3) @ Vt.T
    f2 = np.array([(q[:, [j for j in range(3) if j != k]] ** 2).sum(1).mean() for k in range(3)])
    tre = fle / math.sqrt(len(image)) * math.sqrt(1 + (d**2 / f2).sum() / 3)
    assert tre < 0.5 * fle  # the target sits among the screws
    assert np.linalg.norm(R @ centroid + t - target) < 4 * tre  # measured 0.07 mm, 4 TRE = 0.3 mm


def test_the_critical_structures_keep_their_gap_to_the_cavity_on_the_voxels(seg):
    """Every critical segment stays more than the 2 mm gap less a voxel's diagonal from the mastoid's voxels."""
    diagonal = float(np.linalg.norm(TEMPORAL_D.sum(axis=1)))
    cavity = cKDTree(centres(TEMPORAL_D, TEMPORAL_O, np.argwhere(slicerio.segment_mask(seg, "mastoid"))))
    for name in ("facial_nerve", "chorda_tympani", "sigmoid_sinus"):
        gap, _ = cavity.query(centres(TEMPORAL_D, TEMPORAL_O, np.argwhere(slicerio.segment_mask(seg, name))))
        assert 2.0 - diagonal < gap.min() < 4.0, (name, gap.min())


def test_the_shipped_files_are_the_scripts_and_small(made):
    total = 0
    for name in FILES:
        shipped, fresh = SHIPPED / name, made[0] / name
        total += shipped.stat().st_size
        if name.endswith(".nrrd"):
            (a, ha), (b, hb) = nrrd.read(str(shipped)), nrrd.read(str(fresh))
            assert np.array_equal(a, b) and {k for k in ha} == {k for k in hb}, (
                f"{name} is stale: rerun scripts/make_sample_patient.py"
            )
        elif name.endswith(".nii.gz"):
            assert np.array_equal(np.asarray(nib.load(str(shipped)).dataobj), np.asarray(nib.load(str(fresh)).dataobj))
        else:
            assert shipped.read_text() == fresh.read_text(), f"{name} is stale: rerun scripts/make_sample_patient.py"
    assert total < 3e6, total


def test_the_preset_names_the_case_and_stays_off_the_preset_list_while_pending(made):
    preset = load_script().PRESET
    assert preset.parent == presets_dir()
    # patient.toml.pending until the readers of segmentations and registrations land, then patient.toml
    assert ("patient" in preset_names()) == (preset.name == "patient.toml")
    doc = tomllib.loads(preset.read_text())
    assert doc["registration"] == tomllib.loads((made[0] / "registration.toml").read_text())["registration"]
    assert (doc["cavity"]["kind"], doc["cavity"]["segment"], doc["patient"]["segment"]) == ("segmentation", "mastoid", "skin")
    assert {c["segment"] for c in doc["critical"]} == {"facial_nerve", "chorda_tympani", "sigmoid_sinus"}
    for file in (doc["cavity"]["file"], doc["patient"]["file"]):
        assert (presets_dir() / file).is_file()


@pytest.mark.slow
def test_the_script_is_deterministic(made, tmp_path):
    load_script().main(tmp_path / "again")
    for name in FILES:
        assert (tmp_path / "again" / name).read_bytes() == (made[0] / name).read_bytes(), name
