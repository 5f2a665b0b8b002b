"""A CT series from a folder of DICOM files, in Hounsfield units and LPS mm, through pydicom (issue 24).

DICOM's patient coordinates are LPS mm already. A slice's pixel (column c, row r) lies at
``ImagePositionPatient + c Δc u + r Δr v``, with u, v the rows of ``ImageOrientationPatient`` (u along
a row, v down a column) and (Δr, Δc) = ``PixelSpacing`` (between rows, between columns). The slices are
sorted by their position projected on the normal n = u x v, and must be one regular grid: the same
orientation, size and pixel spacing, positions along n only (a gantry tilt moves them sideways and is
refused), spaced evenly (a missing slice or an uneven series is refused, naming where). The volume's
index (i, j, k) is (column, row, slice): its affine's columns are Δc u, Δr v and Δz n.
Voxels are ``pixel * RescaleSlope + RescaleIntercept`` (HU for a CT).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InvalidInput
from .volume import MAX_IMAGE_BYTES, MAX_VOXELS, Volume, checked_affine, sha256_of

__all__ = ["MAX_SLICES", "ORIENTATION_TOL", "POSITION_TOL", "SPACING_TOL", "load_dicom_series"]

#: Most files read from a series folder.
MAX_SLICES = 4096
#: Largest difference between two slices' direction cosines.
ORIENTATION_TOL = 1e-4
#: Largest sideways offset (mm) of a slice from the first one's normal line (a gantry tilt moves them sideways).
POSITION_TOL = 1e-2
#: Largest departure of a slice gap from the series' median gap, as a share of it (uneven spacing).
SPACING_TOL = 1e-3


def _read(files: list[Path], field: str) -> list[Any]:
    import pydicom

    slices = []
    for f in files:
        try:
            ds = pydicom.dcmread(str(f), stop_before_pixels=True)
        except Exception:  # not a DICOM file: a DICOMDIR's neighbours, notes... skipped
            continue
        if "ImagePositionPatient" in ds and "ImageOrientationPatient" in ds:  # an image slice (pixels read later)
            slices.append((f, ds))
    if not slices:
        raise InvalidInput("the folder holds no DICOM image slice", field=field, value=str(files[0].parent) if files else "")
    series = {str(ds.get("SeriesInstanceUID", "")) for _, ds in slices}
    if len(series) > 1:
        raise InvalidInput(
            f"the folder holds {len(series)} DICOM series",
            field=field,
            value=str(files[0].parent),
            expected="one series a folder",
        )
    return slices


def _same(values: list[np.ndarray], tol: float) -> bool:
    return all(np.allclose(v, values[0], atol=tol, rtol=0) for v in values)


def load_dicom_series(folder: str | Path, field: str) -> Volume:
    """The CT of one DICOM series folder, in HU, placed in LPS mm (module docstring).

    Raises:
        InvalidInput: not a folder, no slice, several series, differing orientation, size or spacing,
            a gantry tilt, a duplicated or missing slice, uneven spacing, too many voxels.
    """
    import pydicom

    d = Path(folder)
    if not d.is_dir():
        raise InvalidInput("a DICOM series is read from a folder", field=field, value=str(d), expected="a folder of .dcm files")
    files = sorted(f for f in d.iterdir() if f.is_file())
    if len(files) > MAX_SLICES or sum(f.stat().st_size for f in files) > MAX_IMAGE_BYTES:
        raise InvalidInput("the DICOM folder is too large", field=field, value=str(d), expected=f"at most {MAX_SLICES} files")
    slices = _read(files, field)
    source = str(d)
    iop = [np.asarray(ds.ImageOrientationPatient, dtype=float) for _, ds in slices]
    if not _same(iop, ORIENTATION_TOL):
        raise InvalidInput("the slices' orientations differ", field=field, value=source, expected="one ImageOrientationPatient")
    for key in ("Rows", "Columns", "PixelSpacing"):
        vals = [np.atleast_1d(np.asarray(ds.get(key, np.nan), dtype=float)) for _, ds in slices]
        if not _same(vals, 1e-6):
            raise InvalidInput(f"the slices' {key} differ", field=field, value=source, expected=f"one {key} for the series")
    u, v = iop[0][:3], iop[0][3:]
    if abs(np.linalg.norm(u) - 1) > 1e-3 or abs(np.linalg.norm(v) - 1) > 1e-3 or abs(u @ v) > 1e-3:
        raise InvalidInput("ImageOrientationPatient is not two unit, orthogonal directions", field=field, value=iop[0].tolist())
    n = np.cross(u, v)
    pos = np.array([np.asarray(ds.ImagePositionPatient, dtype=float) for _, ds in slices])
    order = np.argsort(pos @ n, kind="stable")
    pos = pos[order]
    slices = [slices[i] for i in order]
    rel = pos - pos[0]
    sideways = np.linalg.norm(rel - np.outer(rel @ n, n), axis=1)
    if sideways.max() > POSITION_TOL:
        k = int(np.argmax(sideways))
        raise InvalidInput(
            f"the slices are not stacked along their normal (gantry tilt?): slice {k} is {sideways[k]:.3g} mm off it",
            field=field,
            value=source,
            expected="positions along the normal of ImageOrientationPatient (a tilted series resampled first)",
        )
    z = rel @ n
    if len(z) > 1:
        gaps = np.diff(z)
        if gaps.min() <= POSITION_TOL:
            k = int(np.argmin(gaps))
            raise InvalidInput(f"two slices at one position ({z[k]:.4g} mm along the normal)", field=field, value=source)
        step = float(np.median(gaps))
        bad = np.flatnonzero(np.abs(gaps - step) > SPACING_TOL * step)
        if bad.size:
            k = int(bad[0])
            ratio = gaps[k] / step
            what = (
                f"{round(ratio) - 1} missing slice(s)" if abs(ratio - round(ratio)) < 0.05 and ratio > 1.5 else "uneven spacing"
            )
            raise InvalidInput(
                f"{what} in the series: a gap of {gaps[k]:.4g} mm after the slice at {pos[k].round(3).tolist()} mm "
                f"where the series steps {step:.4g} mm",
                field=field,
                value=source,
                expected="evenly spaced slices with none missing",
            )
    else:
        step = float(np.asarray(slices[0][1].get("SliceThickness", 1.0), dtype=float))
    rows, cols = int(slices[0][1].Rows), int(slices[0][1].Columns)
    if rows * cols * len(slices) > MAX_VOXELS:
        raise InvalidInput("the series is too large", field=field, value=f"{source} ({cols}x{rows}x{len(slices)})")
    dr, dc = (float(x) for x in slices[0][1].PixelSpacing)
    data = np.empty((cols, rows, len(slices)), dtype=np.float32)
    digest = hashlib.sha256()
    for k, (f, _) in enumerate(slices):
        try:
            ds = pydicom.dcmread(str(f))
            pixels = np.asarray(ds.pixel_array, dtype=np.float64)
        except Exception as exc:
            raise InvalidInput(f"cannot read the slice's pixels: {type(exc).__name__}: {exc}", field=field, value=str(f)) from exc
        if pixels.shape != (rows, cols):
            raise InvalidInput("a slice is not one frame of Rows x Columns", field=field, value=f"{f} {pixels.shape}")
        slope, intercept = float(ds.get("RescaleSlope", 1.0)), float(ds.get("RescaleIntercept", 0.0))
        data[:, :, k] = (pixels * slope + intercept).T  # (row, column) -> (i = column, j = row)
        digest.update(bytes.fromhex(sha256_of(f)))
    affine = np.eye(4)
    affine[:3, 0], affine[:3, 1], affine[:3, 2], affine[:3, 3] = dc * u, dr * v, step * n, pos[0]
    return Volume(data, checked_affine(affine, field, source), digest.hexdigest(), source)
