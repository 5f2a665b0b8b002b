"""Writers of scripts/make_sample_patient.py: NRRD and NIfTI CTs, 3D Slicer segmentations and markups,
a DICOM series, the task file's ``[registration]`` table and the ``patient`` preset. Image data are
LPS, mm; an affine is the 4x4 map from (i, j, k, 1) to LPS (mm). Deterministic: no clock, no uuid."""

from __future__ import annotations

import gzip
import io
import json
from pathlib import Path

import nibabel as nib
import nrrd
import numpy as np
import pydicom
from pydicom.dataset import FileMetaDataset
from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid

LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])
COLORS = {  # 3D Slicer's General Anatomy colours
    "skin": (177, 122, 101),
    "mastoid": (241, 214, 145),
    "facial_nerve": (244, 214, 49),
    "sigmoid_sinus": (0, 151, 206),
    "chorda_tympani": (220, 245, 20),
}
CONVERSION = (  # Slicer's default conversion parameters (name, value, description, shortened); the geometry is added
    ("Collapse labelmaps", "1", "Merge the labelmaps into as few shared labelmaps as possible."),
    ("Compute surface normals", "1", "Compute surface normals. 1 (default) = surface normals are computed."),
    ("Crop to reference image geometry", "0", "Crop the model to the extent of reference geometry. 0 (default) = no."),
    ("Decimation factor", "0.0", "Desired reduction in the total number of polygons, 0.0 (none) to 1.0."),
    ("Smoothing factor", "0.5", "Smoothing factor. Range: 0.0 (no smoothing) to 1.0 (strong smoothing)."),
    ("Threshold fraction", "0.5", "Determines the threshold that the closed surface is created at, between 0 and 1."),
)


def _space(affine: np.ndarray) -> dict:
    return {"space": "left-posterior-superior", "space directions": affine[:3, :3].T.copy(), "space origin": affine[:3, 3].copy()}


def _write_nrrd(path: Path, data: np.ndarray, header: dict, level: int) -> None:
    """pynrrd's NRRD with its header as Slicer writes it: NRRD0004, Slicer's type names, no time-stamped comment."""
    buf = io.BytesIO()
    nrrd.write(buf, data, header, compression_level=level)
    raw = buf.getvalue()
    end = raw.index(b"\n\n")
    lines = [ln for ln in raw[:end].decode("ascii").split("\n")[1:] if not ln.startswith("#")]
    names = {"type: uint8": "type: unsigned char", "type: int16": "type: short"}
    lines = [names.get(ln, ln) for ln in lines]
    head = ["NRRD0004", "# Complete NRRD file format specification at:", "# http://teem.sourceforge.net/nrrd/format.html", *lines]
    path.write_bytes("\n".join(head).encode("ascii") + raw[end:])


def write_ct_nrrd(path: Path, hu: np.ndarray, affine: np.ndarray) -> None:
    """A CT volume (HU, int16) as NRRD, gzip, LPS, as Slicer saves a scalar volume."""
    header = {"type": "short", "kinds": ["domain"] * 3, "endian": "little", "encoding": "gzip", **_space(affine)}
    _write_nrrd(path, hu.astype(np.int16), header, 6)


def write_ct_nifti(path: Path, hu: np.ndarray, affine: np.ndarray) -> None:
    """A CT volume (HU, int16) as NIfTI-1: RAS affine in both sform and qform (scanner), mm; gzip without a time stamp."""
    ras = LPS_TO_RAS @ affine
    img = nib.Nifti1Image(hu.astype(np.int16), ras)
    img.set_sform(ras, code=1)
    img.set_qform(ras, code=1)
    img.header.set_xyzt_units("mm")
    img.header["descrip"] = b"robosculpt synthetic head CT (HU)"
    path.write_bytes(gzip.compress(img.to_bytes(), compresslevel=6, mtime=0))


def _ras_geometry(affine: np.ndarray, shape: tuple[int, ...]) -> str:
    """Slicer's 'Reference image geometry' string: IJK -> RAS row by row, then the extent."""
    values = [f"{v:.17g}" for v in (LPS_TO_RAS @ affine).ravel()]
    extent = [str(x) for n in shape for x in (0, n - 1)]
    return ";".join(values + extent) + ";"


def _extent(mask: np.ndarray) -> str:
    """The segment's voxel extent 'i0 i1 j0 j1 k0 k1' ('0 -1 0 -1 0 -1' when empty), as Slicer writes it."""
    if not mask.any():
        return "0 -1 0 -1 0 -1"
    lo_hi = []
    for axis in range(3):
        hit = np.flatnonzero(mask.any(axis=tuple(a for a in range(3) if a != axis)))
        lo_hi += [str(hit[0]), str(hit[-1])]
    return " ".join(lo_hi)


def write_seg_nrrd(path: Path, layers: list[dict[str, np.ndarray]], affine: np.ndarray) -> None:
    """A 3D Slicer segmentation (.seg.nrrd): one label map a layer (labels 1, 2, ... in each), 4-D when there
    are several layers (the layer axis first, its space direction 'none'), the Segment fields Slicer writes."""
    shape = next(iter(layers[0].values())).shape
    data = np.zeros((len(layers), *shape), dtype=np.uint8)
    fields: dict[str, str] = {}
    index = 0
    for layer, segments in enumerate(layers):
        for label, (name, mask) in enumerate(segments.items(), start=1):
            if (data[layer][mask] != 0).any():
                raise ValueError(f"segment {name} overlaps another of layer {layer}")
            data[layer][mask] = label
            rgb = " ".join(f"{c / 255:.6g}" for c in COLORS[name])
            fields |= {
                f"Segment{index}_Color": rgb,
                f"Segment{index}_ColorAutoGenerated": "0",
                f"Segment{index}_Extent": _extent(mask),
                f"Segment{index}_ID": f"Segment_{index + 1}",
                f"Segment{index}_LabelValue": str(label),
                f"Segment{index}_Layer": str(layer),
                f"Segment{index}_Name": name,
                f"Segment{index}_NameAutoGenerated": "0",
                f"Segment{index}_Tags": "Segmentation.Status:completed|",
            }
            index += 1
    geometry = (
        "Reference image geometry",
        _ras_geometry(affine, shape),
        "Image geometry description string determining the geometry of the labelmap that is created in course of conversion.",
    )
    fields |= {
        "Segmentation_ContainedRepresentationNames": "Binary labelmap|",
        "Segmentation_ConversionParameters": "&".join("|".join(p) for p in (*CONVERSION, geometry)),
        "Segmentation_MasterRepresentation": "Binary labelmap",
        "Segmentation_ReferenceImageExtentOffset": "0 0 0",
    }
    header = {"type": "unsigned char", "encoding": "gzip", **_space(affine)}
    if len(layers) > 1:
        header["kinds"] = ["list", "domain", "domain", "domain"]
        header["space directions"] = np.vstack([np.full(3, np.nan), header["space directions"]])
    else:
        header["kinds"] = ["domain"] * 3
        data = data[0]
    header |= dict(sorted(fields.items()))
    _write_nrrd(path, data, header, 9)


def write_markups(path: Path, points: np.ndarray) -> None:
    """The fiducials as a 3D Slicer markups point list (.mrk.json, schema v1.0.3, LPS, mm)."""
    control = [
        {
            "id": str(n),
            "label": f"F-{n}",
            "description": "titanium bone screw, head centre",
            "associatedNodeID": "",
            "position": [round(float(v), 3) for v in p],
            "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
            "selected": True,
            "locked": True,
            "visibility": True,
            "positionStatus": "defined",
        }
        for n, p in enumerate(points, start=1)
    ]
    doc = {
        "@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
        "markups": [
            {
                "type": "Fiducial",
                "coordinateSystem": "LPS",
                "coordinateUnits": "mm",
                "locked": True,
                "fixedNumberOfControlPoints": False,
                "labelFormat": "F-%d",
                "lastUsedControlPointNumber": len(control),
                "controlPoints": control,
                "measurements": [],
            }
        ],
    }
    path.write_text(json.dumps(doc, indent=4) + "\n")


def _rows(points: np.ndarray, digits: int) -> str:
    return "[\n" + "".join(f"    [{', '.join(f'{v:.{digits}f}' for v in p)}],\n" for p in points) + "]"


def registration_table(image: np.ndarray, robot: np.ndarray, fle: float) -> str:
    """The task file's ``[registration]`` table: the screws in the image (LPS, mm) and at the robot (m)."""
    return (
        "[registration]\n"
        f"# {len(image)} titanium bone screws around the right ear, heads localised in temporal_ct.nrrd (LPS, mm) and\n"
        "# touched with the robot's probe (base frame, m); the measurement's error is the FLE below (RMS, 3-D)\n"
        f"image_points = {_rows(image, 3)}\n"
        f"robot_points = {_rows(robot, 7)}\n"
        f"fle = {fle:g}\n"
        "confidence = 0.997\n"
    )


PENDING = """\
# PENDING (issue 24): the readers of kind = "segmentation", [patient] kind = "segmentation" and
# [registration] are being built beside this file; it is named patient.toml.pending so that no list
# of presets picks it up before they land. Rename it to patient.toml then (and PRESET in the script).
"""
HEADER = """\
# Written by scripts/make_sample_patient.py (rerun it rather than editing the numbers).
#
# The shipped synthetic temporal-bone case: a right-ear mastoidectomy planned on a 3D Slicer
# segmentation of a CT on an oblique, anisotropic grid, the head's segmented skin as the obstacle,
# and the image placed at the robot by five bone-anchored fiducial screws. The registration puts
# the mastoid where the mastoid preset's cavity is (the same cavity.stl, the same pose at the robot).
"""
PRESET = """\
{header}name = "{name}"

[cavity]
kind = "segmentation"
file = "{folder}/patient.seg.nrrd"     # the temporal-bone CT's segmentation (layer 1; layer 0 is the skin)
segment = "mastoid"
access = [{ax:.6f}, {ay:.6f}, {az:.6f}]   # out of the cavity, image coordinates (LPS): the cortex's outward normal
x_axis = [0.0, 1.0, 0.0]              # x_s along the robot's base y, as the mastoid preset's: the tool's roll
clearance_margin = 0.015              # c_cl: frame 6 and link 6 well clear of the head

[[critical]]
segment = "facial_nerve"
margin = 0.0005

[[critical]]
segment = "chorda_tympani"
margin = 0.0003

[[critical]]
segment = "sigmoid_sinus"
margin = 0.0005

[patient]
kind = "segmentation"
file = "{folder}/head.seg.nrrd"        # the low-resolution (2 mm) head scan's segmentation
segment = "skin"
margin = 0.005

{registration}
[tool]
burr_radius = 0.002
shaft_radius = 0.001
shaft_length = 0.03
step_over = {step_over!r}
layer_depth = {layer_depth!r}
feed_rate = 0.003
accel_limit = 0.05

[path]
kind = "layers"
pattern = "contour"
rate = {rate!r}

[orientation]
max_inclination = 0.5235987755982988

[ik]
gain_position = 10.0
gain_orientation = 10.0
gain_prismatic = 10.0
integrator = "thesis"
"""


def preset_text(
    registration: str,
    access: np.ndarray,
    pending: bool,
    *,
    name: str = "patient",
    folder: str = "patient",
    header: str = HEADER,
    step_over: float = 0.5,
    layer_depth: float = 0.001,
    rate: float = 200.0,
) -> str:
    """The ``patient`` preset, modelled on mastoid.toml (with a banner while its readers are pending); another case's
    task file with ``name``, its files in ``folder`` (relative to it), its comment ``header``, its tool's step-over
    and layer depth (m) and its path's rate (Hz)."""
    text = PRESET.format(
        ax=access[0],
        ay=access[1],
        az=access[2],
        registration=registration,
        name=name,
        folder=folder,
        header=header,
        step_over=float(step_over),
        layer_depth=float(layer_depth),
        rate=float(rate),
    )
    return PENDING + text if pending else text


def write_truth(path: Path, R: np.ndarray, o: np.ndarray, case: object, fle_mm: float, seed: int) -> None:
    """The case's ground truth: the image -> robot map and the cavity's placement in the image."""
    doc = {
        "image_to_robot": {
            "rotation": R.tolist(),
            "origin_m": o.tolist(),
            "note": "p_robot (m) = origin + R p_image (mm) / 1000",
        },
        "cavity_in_image": {
            "rotation": case.R_ic.tolist(),
            "origin_mm": case.t_ic.tolist(),
            "note": "p_image = origin + R p_cavity.stl (mm)",
        },
        "fle_mm": fle_mm,
        "seed": seed,
    }
    path.write_text(json.dumps(doc, indent=2) + "\n")


def write_dicom_series(folder: Path, hu: np.ndarray, affine: np.ndarray, intercept: int = -1024) -> None:
    """The CT as a DICOM series (CT Image Storage, explicit VR little endian), one file a slice k: rows j, columns i."""
    folder.mkdir(parents=True, exist_ok=True)
    D = affine[:3, :3]
    spacing = np.linalg.norm(D, axis=0)
    row_cos, col_cos = D[:, 0] / spacing[0], D[:, 1] / spacing[1]
    normal = np.cross(row_cos, col_cos)
    uid = lambda *key: generate_uid(entropy_srcs=["robosculpt sample patient", *map(str, key)])  # noqa: E731
    study, series, frame = uid("study"), uid("series"), uid("frame")
    for k in range(hu.shape[2]):
        ipp = affine[:3, 3] + k * D[:, 2]
        ds = pydicom.Dataset()
        ds.file_meta = FileMetaDataset()
        ds.file_meta.MediaStorageSOPClassUID = CTImageStorage
        ds.file_meta.MediaStorageSOPInstanceUID = sop = uid("slice", k)
        ds.file_meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds.SOPClassUID, ds.SOPInstanceUID = CTImageStorage, sop
        ds.StudyInstanceUID, ds.SeriesInstanceUID, ds.FrameOfReferenceUID = study, series, frame
        ds.PatientName, ds.PatientID, ds.PatientSex, ds.PatientBirthDate = "Synthetic^TemporalBone", "ROBOSCULPT-0024", "O", ""
        ds.StudyDate = ds.SeriesDate = ds.ContentDate = "20260101"
        ds.StudyTime = ds.SeriesTime = ds.ContentTime = "120000"
        ds.StudyID, ds.AccessionNumber, ds.ReferringPhysicianName = "24", "", ""
        ds.Modality, ds.Manufacturer, ds.SeriesDescription = (
            "CT",
            "robosculpt (synthetic)",
            "temporal bone, oblique 0.4x0.4x0.6 mm",
        )
        ds.SeriesNumber, ds.InstanceNumber, ds.AcquisitionNumber = 1, k + 1, 1
        ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL"]
        ds.PatientPosition, ds.PositionReferenceIndicator = "HFS", ""
        ds.ImagePositionPatient = [f"{v:.6f}" for v in ipp]
        ds.ImageOrientationPatient = [f"{v:.9f}" for v in (*row_cos, *col_cos)]
        ds.PixelSpacing = [f"{spacing[1]:g}", f"{spacing[0]:g}"]  # between rows (along the columns), between columns
        ds.SliceThickness = ds.SpacingBetweenSlices = f"{spacing[2]:g}"
        ds.SliceLocation = f"{float(ipp @ normal):.6f}"
        ds.KVP = "120"
        ds.Rows, ds.Columns = hu.shape[1], hu.shape[0]
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        ds.RescaleIntercept, ds.RescaleSlope, ds.RescaleType = str(intercept), "1", "HU"
        ds.WindowCenter, ds.WindowWidth = "400", "4000"
        ds.PixelData = np.ascontiguousarray((hu[:, :, k].T.astype(np.int32) - intercept).astype("<i2")).tobytes()
        ds.save_as(folder / f"CT{k + 1:04d}.dcm", enforce_file_format=True)
