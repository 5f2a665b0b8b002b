"""``[patient] kind = "segmentation"``: the head as an image's segment (issue 24, item 3), against the analytic
ellipsoid the voxels sample (its distance by coal) and the cavity's own placement."""

from __future__ import annotations

import coal
import nrrd
import numpy as np
import pytest

from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.task import PatientModel, load_spec, preset_path

SEMI_MM = np.array([80.0, 95.0, 110.0])
VOXEL_MM = 2.0


def _head_nrrd(path, centre_mm):
    """A label map (LPS, 2 mm voxels) of the ellipsoid of SEMI_MM about ``centre_mm``, label 1 named ``skin``."""
    n = np.ceil(2 * SEMI_MM / VOXEL_MM).astype(int) + 6
    origin = np.asarray(centre_mm) - VOXEL_MM * (n - 1) / 2
    ijk = np.stack(np.meshgrid(*(np.arange(k) for k in n), indexing="ij"), axis=-1)
    x = origin + VOXEL_MM * ijk - centre_mm
    data = (((x / SEMI_MM) ** 2).sum(axis=-1) < 1.0).astype(np.uint8)
    header = {
        "space": "left-posterior-superior",
        "space directions": np.eye(3) * VOXEL_MM,
        "space origin": origin,
        "Segment0_Name": "skin",
        "Segment0_LabelValue": "1",
        "Segment0_Layer": "0",
        "Segment0_ID": "skin",
    }
    nrrd.write(str(path), data, header)
    return path


def _task(tmp_path, patient):
    base = preset_path("mastoid").parent
    text = preset_path("mastoid").read_text().replace('file = "mastoid/', f'file = "{base}/mastoid/')
    (tmp_path / "t.toml").write_text(text + "\n[patient]\n" + patient)
    return tmp_path / "t.toml"


def test_a_segmented_head_is_the_ellipsoid_it_samples_placed_with_the_cavity(tmp_path):
    """The head's distances to points 2-30 mm outside it against coal's exact ellipsoid distance, in the cavity
    file's frame placed by the mastoid's origin and rotation: within half a voxel (the segment's staircase, smoothed)
    and the field's bound."""
    centre = np.array([0.0, 0.0, -100.0])  # mm, in the cavity file's frame: the cavity on top of the head
    _head_nrrd(tmp_path / "head.seg.nrrd", centre)
    spec = load_spec(_task(tmp_path, 'kind = "segmentation"\nfile = "head.seg.nrrd"\nsegment = "skin"\n'))
    cav = spec.cavity
    model = PatientModel.for_cone(cav.frame_cone(0.005, 0.001), spec.patient)
    head = model.surface
    assert head is not None
    # the ellipsoid at the robot: the file frame's origin and rotation, as the cavity's
    import tomllib

    from robosculpt.model.rotations import rotation_from_spec

    table = tomllib.loads(preset_path("mastoid").read_text())["cavity"]
    R_f, o_f = rotation_from_spec(table["rotation"], "rotation"), np.asarray(table["origin"])  # the file frame at the robot
    centre_w = o_f + R_f @ (centre * 1e-3)
    from robosculpt.task.head import FIELD_ERROR, head_field

    field = head_field(head)
    rng = np.random.default_rng(24)
    u = rng.normal(size=(200, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    # points outside: on the ellipsoid scaled out by 2 to 30 mm along its normal's direction, roughly
    surf = u * SEMI_MM * 1e-3
    normal = surf / (SEMI_MM * 1e-3) ** 2
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    pts_f = surf + normal * rng.uniform(2e-3, 30e-3, size=(200, 1))
    pts_w = centre_w + pts_f @ R_f.T
    ell = coal.Ellipsoid(*(SEMI_MM * 1e-3))
    exact = []
    for p in pts_f:
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        tf = coal.Transform3s(np.eye(3), p)
        exact.append(coal.distance(ell, coal.Transform3s(), coal.Sphere(1e-9), tf, req, res))
    got = field(pts_w)
    assert np.max(np.abs(got - np.asarray(exact))) <= 0.5 * VOXEL_MM * 1e-3 + FIELD_ERROR


def test_a_segmentation_head_needs_its_segment_and_lists_the_present_ones(tmp_path, capsys):
    _head_nrrd(tmp_path / "head.seg.nrrd", np.array([0.0, 0.0, -100.0]))
    with pytest.raises(InvalidInput) as err:
        PatientModel.check_table({"kind": "segmentation", "file": "head.seg.nrrd"})
    assert err.value.field == "patient.segment"
    task = _task(tmp_path, 'kind = "segmentation"\nfile = "head.seg.nrrd"\nsegment = "scalp"\n')
    assert main(["task", str(task), "-o", str(tmp_path / "T.npz")]) == 2
    err_line = capsys.readouterr().err.strip().splitlines()
    assert len(err_line) == 1 and "scalp" in err_line[0] and "skin" in err_line[0]
    assert not (tmp_path / "T.npz").exists()
