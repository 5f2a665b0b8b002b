"""Segments: bad images refused with a clear error, a HU threshold's components, a mask's closed surface (issue 24)."""

import math

import nrrd
import numpy as np
import pytest

from robosculpt.errors import InvalidInput
from robosculpt.task.imaging import Threshold, Volume, load_nrrd, load_segment, segment_surface, threshold_segment
from robosculpt.task.imaging.segment import Segment


def _seg_nrrd(path, segments, data):
    header = {"space": "LPS", "space directions": np.diag([1.0, 1.0, 1.0]), "space origin": [0.0, 0.0, 0.0]}
    for n, (name, label) in enumerate(segments):
        header |= {f"Segment{n}_Name": name, f"Segment{n}_LabelValue": str(label), f"Segment{n}_Layer": "0"}
    nrrd.write(str(path), data, header)


def test_a_missing_segment_lists_the_ones_present(tmp_path):
    data = np.zeros((4, 4, 4), np.uint8)
    data[1, 1, 1], data[2, 2, 2] = 1, 2
    _seg_nrrd(tmp_path / "p.seg.nrrd", [("mastoid", 1), ("facial_nerve", 2)], data)
    with pytest.raises(InvalidInput) as e:
        load_segment(tmp_path / "p.seg.nrrd", "sigmoid_sinus", "cavity.file", "critical[1].segment")
    err = e.value
    assert err.field == "critical[1].segment" and err.value == "sigmoid_sinus"
    assert "'mastoid' (label 1, layer 0)" in err.expected and "'facial_nerve' (label 2, layer 0)" in err.expected
    with pytest.raises(InvalidInput, match="no segment of label value 5") as e:
        load_segment(tmp_path / "p.seg.nrrd", 5, "cavity.file", "cavity.segment")
    assert "'mastoid'" in e.value.expected
    # a plain label map lists its labels; a name there is refused (its segments have no names)
    nrrd.write(str(tmp_path / "l.nrrd"), data, {"space": "LPS", "space directions": np.eye(3), "space origin": [0, 0, 0]})
    with pytest.raises(InvalidInput, match="absent") as e:
        load_segment(tmp_path / "l.nrrd", 3, "cavity.file", "cavity.segment")
    assert e.value.expected == "one of the labels present: [1, 2]"
    with pytest.raises(InvalidInput, match="plain label map"):
        load_segment(tmp_path / "l.nrrd", "mastoid", "cavity.file", "cavity.segment")
    for bad in (0, -1, True, 1.5, ""):
        with pytest.raises(InvalidInput) as e:
            load_segment(tmp_path / "l.nrrd", bad, "cavity.file", "cavity.segment")
        assert e.value.field == "cavity.segment"


def test_an_empty_segment_is_refused(tmp_path):
    data = np.zeros((4, 4, 4), np.uint8)
    data[1, 1, 1] = 1
    _seg_nrrd(tmp_path / "p.seg.nrrd", [("mastoid", 1), ("chorda", 3)], data)
    with pytest.raises(InvalidInput, match=r"segment 'chorda' is empty \(no voxel of label 3 in layer 0\)") as e:
        load_segment(tmp_path / "p.seg.nrrd", "chorda", "cavity.file", "critical[0].segment")
    assert e.value.field == "critical[0].segment"


@pytest.mark.parametrize(
    ("header", "shape", "message"),
    [
        ({"space": "scanner-xyz", "space directions": np.eye(3), "space origin": [0, 0, 0]}, (3, 3, 3), "no anatomical space"),
        ({"space directions": np.eye(3), "space origin": [0, 0, 0], "space dimension": 3}, (3, 3, 3), "no anatomical space"),
        ({"space": "LPS", "space origin": [0, 0, 0]}, (3, 3, 3), "no 'space directions'"),
        ({"space": "LPS", "space directions": np.eye(3)}, (3, 3, 3), "no 'space origin'"),
        (
            {"space": "LPS", "space directions": [[1, 0, 0], [2, 0, 0], [0, 0, 1]], "space origin": [0, 0, 0]},
            (3, 3, 3),
            "degenerate",
        ),
        (  # a 4-D plain NRRD (not a segmentation's layer axis)
            {"space": "LPS", "space directions": [[np.nan] * 3, [1, 0, 0], [0, 1, 0], [0, 0, 1]], "space origin": [0, 0, 0]},
            (2, 3, 3, 3),
            "not a 3-D volume",
        ),
    ],
)
def test_a_nrrd_that_cannot_be_placed_is_refused(tmp_path, header, shape, message):
    nrrd.write(str(tmp_path / "x.nrrd"), np.ones(shape, np.uint8), header)
    with pytest.raises(InvalidInput, match=message) as e:
        load_nrrd(tmp_path / "x.nrrd", "cavity.file")
    assert e.value.field == "cavity.file" and str(tmp_path / "x.nrrd") in str(e.value.value)


def test_an_unknown_image_type_and_a_missing_file_are_refused(tmp_path):
    (tmp_path / "x.mha").write_bytes(b"ObjectType = Image\n")
    with pytest.raises(InvalidInput, match="unknown image type") as e:
        load_segment(tmp_path / "x.mha", 1, "cavity.file", "cavity.segment")
    assert ".seg.nrrd" in e.value.expected
    with pytest.raises(InvalidInput, match="no such file"):
        load_segment(tmp_path / "absent.seg.nrrd", "a", "cavity.file", "cavity.segment")


def _ct():
    """A 1 mm CT of air (-1000 HU): a soft-tissue ball (40 HU, radius 12 voxels, an air cell of radius 3 at its centre),
    two bone blocks (1000 HU) inside it: 3 x 3 x 3 and 2 x 2 x 2 voxels."""
    shape = (32, 32, 32)
    i, j, k = np.indices(shape)
    r2 = (i - 16) ** 2 + (j - 16) ** 2 + (k - 16) ** 2
    hu = np.full(shape, -1000.0)
    hu[r2 <= 144] = 40.0
    hu[r2 <= 9] = -1000.0
    hu[8:11, 14:17, 14:17] = 1000.0
    hu[22:24, 15:17, 15:17] = 1000.0
    affine = np.diag([1.0, 1.0, 1.0, 1.0])
    affine[:3, 3] = (-16.0, -16.0, -16.0)
    return Volume(hu, affine, "0" * 64, "ct"), r2


def test_a_threshold_picks_the_largest_component_or_the_one_at_a_point():
    ct, r2 = _ct()
    largest = threshold_segment(ct, "bone")
    assert largest.mask.sum() == 27 and largest.mask[9, 15, 15] and largest.name == "bone"
    # the smaller block holds voxel (22, 15, 15), at (22 - 16, 15 - 16, 15 - 16) = (6, -1, -1) mm
    small = threshold_segment(ct, "bone", point=(6.0, -1.0, -1.0), name="ossicle")
    assert small.mask.sum() == 8 and small.mask[23, 16, 16] and small.name == "ossicle"
    # skin: the ball with its enclosed air cell filled (and the bone inside it): every voxel within radius 12
    skin = threshold_segment(ct, "skin")
    np.testing.assert_array_equal(skin.mask, r2 <= 144)
    # a window holding only the soft tissue, without filling: the ball less the air cell and the bone
    soft = threshold_segment(ct, Threshold(-300.0, 300.0))
    assert soft.mask.sum() == (r2 <= 144).sum() - (r2 <= 9).sum() - 27 - 8
    with pytest.raises(InvalidInput, match="outside the window"):
        threshold_segment(ct, "bone", point=(0.0, 0.0, 0.0))  # the air cell
    with pytest.raises(InvalidInput, match="outside the image"):
        threshold_segment(ct, "bone", point=(40.0, 0.0, 0.0))
    with pytest.raises(InvalidInput, match="no voxel in the window"):
        threshold_segment(ct, Threshold(2000.0))
    with pytest.raises(InvalidInput, match="unknown threshold") as e:
        threshold_segment(ct, "muscle", field="patient.threshold")
    assert e.value.field == "patient.threshold" and e.value.expected == "bone | skin"


def test_a_segments_surface_is_closed_in_lps_metres_through_an_oblique_grid():
    """A 4 x 3 x 5 block of voxels (i 2..5, j 1..3, k 3..7) on axes turned 30 degrees about z, spacing 0.5, 0.8, 1.5 mm,
    origin (1, 2, 3) mm: marching cubes at 1/2 puts the surface half a voxel beyond the block's extreme voxels, so in
    voxel indices (the affine undone by hand) it spans i 1.5..5.5, j 0.5..3.5, k 2.5..7.5; by symmetry its volume's
    centroid is the block's centre (3.5, 2, 5) -> (1 + 3.5 * 0.4330127 - 2 * 0.4, 2 + 3.5 * 0.25 + 2 * 0.6928203, 3 + 7.5)
    mm = (1.7155445, 4.2606406, 10.5) mm."""
    affine = np.eye(4)
    affine[:3, 0] = (0.5 * math.cos(math.pi / 6), 0.5 * 0.5, 0.0)
    affine[:3, 1] = (-0.8 * 0.5, 0.8 * math.cos(math.pi / 6), 0.0)
    affine[:3, 2] = (0.0, 0.0, 1.5)
    affine[:3, 3] = (1.0, 2.0, 3.0)
    mask = np.zeros((8, 6, 10), bool)
    mask[2:6, 1:4, 3:8] = True
    mesh = segment_surface(Segment(mask, affine, "block", 1, "", "test"), "cavity.segment")
    assert mesh.is_watertight and mesh.volume > 0
    np.testing.assert_allclose(mesh.center_mass, np.array([1.7155445, 4.2606406, 10.5]) * 1e-3, atol=1e-9)
    # undo the affine by hand: rotate by -30 degrees, divide by the spacings
    p = mesh.vertices * 1e3 - (1.0, 2.0, 3.0)
    c, s = math.cos(math.pi / 6), 0.5
    ijk = np.column_stack([(c * p[:, 0] + s * p[:, 1]) / 0.5, (-s * p[:, 0] + c * p[:, 1]) / 0.8, p[:, 2] / 1.5])
    np.testing.assert_allclose(ijk.min(axis=0), (1.5, 0.5, 2.5), atol=1e-9)
    np.testing.assert_allclose(ijk.max(axis=0), (5.5, 3.5, 7.5), atol=1e-9)
    # a segment touching the grid's border is closed too (the padding)
    border = segment_surface(Segment(np.ones((3, 3, 3), bool), np.eye(4), "full", 1, "", "test"), "cavity.segment")
    assert border.is_watertight
    np.testing.assert_allclose(border.bounds * 1e3, [[-0.5, -0.5, -0.5], [2.5, 2.5, 2.5]], atol=1e-9)


def test_an_old_slicer_segmentation_has_a_layer_a_segment_of_value_1(tmp_path):
    """Before Slicer 4.11 a segmentation gave no LabelValue nor Layer: each segment is its own layer (N), value 1 (slicerio
    1.4 reads layer 0 for them instead). Written as a plain .nrrd name, its Segment keys still make it a segmentation."""
    data = np.zeros((2, 3, 3, 3), np.uint8)
    data[0, 0, 0, 0], data[1, 2, 2, 2] = 1, 1
    header = {
        "space": "left-posterior-superior",  # slicerio reads only the long spellings
        "space directions": np.array([[np.nan] * 3, [2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0]]),
        "kinds": ["list", "domain", "domain", "domain"],
        "space origin": [1.0, 1.0, 1.0],
        "Segment0_Name": "first",
        "Segment1_Name": "second",
    }
    nrrd.write(str(tmp_path / "old.nrrd"), data, header)
    second = load_segment(tmp_path / "old.nrrd", "second", "file", "segment")
    (ijk,) = np.argwhere(second.mask)
    np.testing.assert_allclose(second.affine[:3, :3] @ ijk + second.affine[:3, 3], (5.0, 5.0, 5.0))  # 1 + 2 * 2
    assert second.mask.sum() == 1 and load_segment(tmp_path / "old.nrrd", "first", "file", "segment").mask[0, 0, 0]


def test_a_nifti_in_metres_is_read_in_mm(tmp_path):
    """xyzt_units 'meter': the sform's 0.001 m voxels are 1 mm; voxel (1, 2, 3) at (0.001, 0.002, 0.003) m RAS is
    (-1, -2, 3) mm LPS. A 4-D image of one volume is a 3-D one."""
    import nibabel as nib

    data = np.zeros((3, 4, 5, 1), np.uint8)
    data[1, 2, 3, 0] = 1
    image = nib.Nifti1Image(data, np.diag([0.001, 0.001, 0.001, 1.0]))
    image.header.set_xyzt_units("meter")
    nib.save(image, str(tmp_path / "m.nii.gz"))
    seg = load_segment(tmp_path / "m.nii.gz", 1, "file", "segment")
    (ijk,) = np.argwhere(seg.mask)
    np.testing.assert_allclose(seg.affine[:3, :3] @ ijk + seg.affine[:3, 3], (-1.0, -2.0, 3.0), atol=1e-12)
