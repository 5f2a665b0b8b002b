"""Each format's voxel -> LPS mm map against a hand-computed one (issue 24).

Every file is written here with its own library (pynrrd, nibabel, pydicom); the expected world points
are numbers worked out by hand from the headers written (the arithmetic is in the comments), not by the
code under test.
"""

import math

import nibabel as nib
import nrrd
import numpy as np
import pytest
import slicerio

from robosculpt.errors import InvalidInput
from robosculpt.task.imaging import load_dicom_series, load_nifti, load_nrrd, load_segment

C30, S30 = math.cos(math.pi / 6), 0.5  # 0.8660254037844386, 0.5
R2 = math.sqrt(0.5)  # 0.7071067811865476


def _point(path, segment, expected_mm):
    """The one voxel of ``segment`` lands at ``expected_mm`` (LPS)."""
    seg = load_segment(path, segment, "file", "segment")
    (ijk,) = np.argwhere(seg.mask)
    world = seg.affine[:3, :3] @ ijk + seg.affine[:3, 3]
    np.testing.assert_allclose(world, expected_mm, atol=1e-9)
    return seg


def _label_map(shape, voxel, value=1):
    data = np.zeros(shape, np.uint8)
    data[voxel] = value
    return data


@pytest.mark.parametrize(
    ("space", "expected"),
    [
        # origin (10, -20, 30) + 2 (0.5, 0, 0) + 3 (0, 0.7, 0) + 4 (0, 0, 1.2) = (11, -17.9, 34.8)
        ("left-posterior-superior", (11.0, -17.9, 34.8)),
        ("LPS", (11.0, -17.9, 34.8)),
        # the same numbers in RAS: x and y turned over in LPS
        ("right-anterior-superior", (-11.0, 17.9, 34.8)),
        ("RAS", (-11.0, 17.9, 34.8)),
        # LAS: only y turned over
        ("left-anterior-superior", (11.0, 17.9, 34.8)),
    ],
)
def test_a_nrrd_label_map_lands_where_its_space_says(tmp_path, space, expected):
    header = {"space": space, "space directions": np.diag([0.5, 0.7, 1.2]), "space origin": [10.0, -20.0, 30.0]}
    nrrd.write(str(tmp_path / "m.nrrd"), _label_map((4, 5, 6), (2, 3, 4), 7), header)
    seg = _point(tmp_path / "m.nrrd", 7, expected)
    assert seg.name == "label 7" and seg.label == 7


def test_an_oblique_anisotropic_nrrd_grid_is_exact(tmp_path):
    """Axes turned 30 degrees about z, spacing 0.5, 0.8, 1.5 mm: voxel (2, 1, 3) is
    (1, 2, 3) + 2 (0.5 cos30, 0.5 sin30, 0) + 1 (-0.8 sin30, 0.8 cos30, 0) + 3 (0, 0, 1.5)
    = (1 + 0.8660254 - 0.4, 2 + 0.5 + 0.6928203, 3 + 4.5) = (1.4660254, 3.1928203, 7.5) in LPS;
    written in RAS it is (-1.4660254, -3.1928203, 7.5)."""
    dirs = np.array([[0.5 * C30, 0.5 * S30, 0.0], [-0.8 * S30, 0.8 * C30, 0.0], [0.0, 0.0, 1.5]])
    for space, expected in (
        ("LPS", (1.4660254037844386, 3.1928203230275509, 7.5)),
        ("RAS", (-1.4660254037844386, -3.1928203230275509, 7.5)),
    ):
        nrrd.write(
            str(tmp_path / f"{space}.nrrd"),
            _label_map((3, 3, 4), (2, 1, 3)),
            {"space": space, "space directions": dirs, "space origin": [1.0, 2.0, 3.0]},
        )
        volume, _ = load_nrrd(tmp_path / f"{space}.nrrd", "file")
        np.testing.assert_allclose(volume.world([2, 1, 3]), expected, atol=1e-12)
        np.testing.assert_allclose(volume.spacing, [0.5, 0.8, 1.5], atol=1e-12)
        np.testing.assert_allclose(volume.index(expected), [2, 1, 3], atol=1e-12)
        _point(tmp_path / f"{space}.nrrd", 1, expected)


def _segmentation(path, space="left-posterior-superior"):
    """Two layers, overlapping segments: layer 0 holds 'bone' (1) and 'nerve' (2), layer 1 'drill' (1) over both.
    Directions (0.5, 0, 0), (0, 0, 0.75), (0, -0.6, 0): an oblique (permuted, flipped) anisotropic grid."""
    data = np.zeros((2, 6, 5, 4), np.uint8)
    data[0, 1, 1, 1] = 1  # bone
    data[0, 4, 3, 2] = 2  # nerve
    data[1, 1, 1, 1] = 1  # drill, over the bone's voxel ...
    data[1, 4, 3, 2] = 1  # ... and the nerve's
    header = {
        "space": space,
        "space directions": np.array([[np.nan] * 3, [0.5, 0, 0], [0, 0, 0.75], [0, -0.6, 0]]),
        "kinds": ["list", "domain", "domain", "domain"],
        "space origin": [-5.0, 8.0, 2.0],
    }
    for n, (name, label, layer) in enumerate((("bone", 1, 0), ("nerve", 2, 0), ("drill", 1, 1))):
        header |= {f"Segment{n}_Name": name, f"Segment{n}_LabelValue": str(label), f"Segment{n}_Layer": str(layer)}
        header[f"Segment{n}_ID"] = f"Segment_{n + 1}"
    nrrd.write(str(path), data, header)
    return data


def test_a_slicer_segmentation_with_two_layers_and_overlapping_segments(tmp_path):
    path = tmp_path / "s.seg.nrrd"
    _segmentation(path)
    # bone (1, 1, 1): (-5, 8, 2) + (0.5, 0, 0) + (0, 0, 0.75) + (0, -0.6, 0) = (-4.5, 7.4, 2.75)
    _point(path, "bone", (-4.5, 7.4, 2.75))
    # nerve (4, 3, 2): (-5 + 2, 8 - 1.2, 2 + 2.25) = (-3, 6.8, 4.25); by label value 2 too (one segment has it)
    _point(path, "nerve", (-3.0, 6.8, 4.25))
    _point(path, 2, (-3.0, 6.8, 4.25))
    drill = load_segment(path, "drill", "file", "segment")
    assert drill.mask.sum() == 2 and drill.mask[1, 1, 1] and drill.mask[4, 3, 2]
    # slicerio, an independent reader, agrees on every segment's voxels and on the grid
    seg = slicerio.read_segmentation(str(path))
    np.testing.assert_allclose(seg["ijkToLPS"], drill.affine, atol=1e-12)
    for name in ("bone", "nerve", "drill"):
        np.testing.assert_array_equal(load_segment(path, name, "file", "segment").mask, slicerio.segment_mask(seg, name))
    # label value 1 is two segments (bone, drill): ambiguous, refused naming them
    with pytest.raises(InvalidInput) as e:
        load_segment(path, 1, "cavity.file", "cavity.segment")
    assert e.value.field == "cavity.segment" and "'bone'" in e.value.expected and "'drill'" in e.value.expected


def test_a_segmentation_in_ras_is_turned_to_lps(tmp_path):
    _segmentation(tmp_path / "r.seg.nrrd", space="right-anterior-superior")
    _point(tmp_path / "r.seg.nrrd", "bone", (4.5, -7.4, 2.75))  # (-4.5, 7.4, 2.75) with x and y turned over


def _nifti(path, sform_code, qform_code):
    """sform S: voxel (1, 2, 3) -> (0.5 + 0.1 * 2 + 10, 0.5 * 2 + 20, 2 * 3 - 30) = (10.7, 21, -24) RAS (a shear in S);
    qform Q: 90 degrees about z, zooms 2, 3, 4, offset (5, 6, 7):
    (1, 2, 3) -> (-3 * 2, 2 * 1, 4 * 3) + (5, 6, 7) = (-1, 8, 19) RAS."""
    S = np.array([[0.5, 0.1, 0, 10], [0, 0.5, 0, 20], [0, 0, 2, -30], [0, 0, 0, 1]])
    Q = np.array([[0, -3.0, 0, 5], [2.0, 0, 0, 6], [0, 0, 4.0, 7], [0, 0, 0, 1]])
    image = nib.Nifti1Image(_label_map((3, 4, 5), (1, 2, 3), 4), None)
    image.set_sform(S, code=sform_code)
    image.set_qform(Q, code=qform_code)
    nib.save(image, str(path))


def test_nifti_takes_its_sform_when_coded_else_its_qform(tmp_path):
    _nifti(tmp_path / "s.nii.gz", sform_code=2, qform_code=1)
    _point(tmp_path / "s.nii.gz", 4, (-10.7, -21.0, -24.0))  # the sform's (10.7, 21, -24) RAS
    _nifti(tmp_path / "q.nii", sform_code=0, qform_code=1)
    _point(tmp_path / "q.nii", 4, (1.0, -8.0, 19.0))  # the qform's (-1, 8, 19) RAS
    _nifti(tmp_path / "none.nii", sform_code=0, qform_code=0)
    with pytest.raises(InvalidInput, match="neither an sform nor a qform") as e:
        load_nifti(tmp_path / "none.nii", "cavity.file")
    assert e.value.field == "cavity.file" and e.value.expected == "sform_code > 0 or qform_code > 0"


def write_series(folder, *, positions, orientation=(R2, R2, 0.0, 0.0, 0.0, -1.0), spacing=(0.6, 0.4), shape=(4, 5), pixels=None):
    """One CT slice a file (pydicom), in the order given; pixel (row 3, column 2) of the second file stored as 1000."""
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid

    folder.mkdir(exist_ok=True)
    series = generate_uid()
    for k, pos in enumerate(positions):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = CTImageStorage
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID, ds.SOPInstanceUID, ds.SeriesInstanceUID, ds.Modality = (
            CTImageStorage,
            meta.MediaStorageSOPInstanceUID,
            series,
            "CT",
        )
        ds.Rows, ds.Columns = shape
        ds.PixelSpacing = [f"{s:.6f}" for s in spacing]
        ds.ImageOrientationPatient = [f"{c:.8f}" for c in orientation]
        ds.ImagePositionPatient = [f"{c:.6f}" for c in pos]
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 0
        ds.RescaleSlope, ds.RescaleIntercept = "2", "-1024"
        img = np.full(shape, 512, np.uint16) if pixels is None else pixels[k]
        if pixels is None and k == 1:
            img[3, 2] = 1000
        ds.PixelData = img.astype(np.uint16).tobytes()
        ds.save_as(str(folder / f"slice{k:03d}.dcm"), enforce_file_format=True)


def _along_normal(k, step=1.5):
    """Slice k's position: (10, 20, 30) + 1.5 k n, n = u x v = (R2, R2, 0) x (0, 0, -1) = (-R2, R2, 0)."""
    return (10.0 - step * k * R2, 20.0 + step * k * R2, 30.0)


def test_a_dicom_series_oblique_anisotropic_in_hu(tmp_path):
    """Written shuffled: slice 1's pixel (row 3, column 2) is at (10, 20, 30) + 2 * 0.4 u + 3 * 0.6 v + 1.5 n
    = (10 + 0.8 R2 - 1.5 R2, 20 + 0.8 R2 + 1.5 R2, 30 - 1.8) = (9.50502525, 21.62634560, 28.2) mm, and holds
    1000 * 2 - 1024 = 976 HU; every other voxel 512 * 2 - 1024 = 0 HU."""
    write_series(tmp_path / "ct", positions=[_along_normal(k) for k in (2, 1, 3, 0)])  # file 1 (the marked one) is slice 1
    ct = load_dicom_series(tmp_path / "ct", "ct")
    assert ct.data.shape == (5, 4, 4)  # (columns, rows, slices)
    (ijk,) = np.argwhere(ct.data == 976)
    np.testing.assert_allclose(
        ct.world(ijk), (9.505025253169417, 21.626345596729058, 28.2), atol=1e-5
    )  # DS written to 6 decimals
    assert np.count_nonzero(ct.data) == 1
    np.testing.assert_allclose(ct.spacing, [0.4, 0.6, 1.5], atol=1e-5)
    assert len(ct.sha256) == 64


@pytest.mark.parametrize(
    ("positions", "message"),
    [
        ([_along_normal(k) for k in (0, 1, 3, 4)], "1 missing slice"),  # slice 2 left out
        ([_along_normal(s, 1.0) for s in (0, 1.5, 3.2, 4.5)], "uneven spacing"),
        ([tuple(np.add(_along_normal(k), (0, 0, 0.5 * k))) for k in range(4)], "gantry tilt"),  # moved along v: sideways
        ([_along_normal(k) for k in (0, 1, 1, 2)], "two slices at one position"),
    ],
)
def test_a_bad_dicom_series_is_refused(tmp_path, positions, message):
    write_series(tmp_path / "ct", positions=positions)
    with pytest.raises(InvalidInput, match=message) as e:
        load_dicom_series(tmp_path / "ct", "patient.file")
    assert e.value.field == "patient.file" and e.value.value == str(tmp_path / "ct")


def test_a_dicom_series_of_differing_orientations_is_refused(tmp_path):
    write_series(tmp_path / "a", positions=[_along_normal(k) for k in range(2)])
    write_series(tmp_path / "b", positions=[_along_normal(2)], orientation=(1, 0, 0, 0, 1, 0))
    (tmp_path / "b" / "slice000.dcm").rename(tmp_path / "a" / "slice009.dcm")
    with pytest.raises(InvalidInput, match="series|orientations differ"):
        load_dicom_series(tmp_path / "a", "ct")
