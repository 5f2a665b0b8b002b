"""NIfTI volumes (label maps, scalar images) in LPS mm, through nibabel (issue 24).

NIfTI's world is RAS. The voxel -> RAS map is the sform when ``sform_code > 0``, else the qform when
``qform_code > 0`` (nibabel's and 3D Slicer's rule); a file with neither code cannot be placed and is
refused. The lengths are the header's spatial unit (mm when it says ``unknown``, as nibabel and Slicer
assume); RAS -> LPS turns x and y over (:data:`~robosculpt.task.imaging.volume.RAS_TO_LPS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import regular_file
from ...errors import InvalidInput
from .volume import MAX_IMAGE_BYTES, RAS_TO_LPS, Volume, check_voxels, checked_affine, sha256_of

__all__ = ["NIFTI_SUFFIXES", "UNIT_MM", "nifti_affine", "load_nifti"]

NIFTI_SUFFIXES = (".nii", ".nii.gz")
#: Millimetres per the header's spatial unit.
UNIT_MM = {"mm": 1.0, "unknown": 1.0, "meter": 1000.0, "micron": 1e-3}


def nifti_affine(image: Any, field: str, source: str) -> np.ndarray:
    """The (4, 4) voxel -> LPS mm map of a nibabel image's header (module docstring)."""
    header = image.header
    sform, scode = header.get_sform(coded=True)
    qform, qcode = header.get_qform(coded=True)
    if scode is not None and int(scode) > 0:
        ras = np.asarray(sform, dtype=float)
    elif qcode is not None and int(qcode) > 0:
        ras = np.asarray(qform, dtype=float)
    else:
        raise InvalidInput(
            "the NIfTI has neither an sform nor a qform (both codes 0): its voxels cannot be placed",
            field=field,
            value=source,
            expected="sform_code > 0 or qform_code > 0",
        )
    unit = header.get_xyzt_units()[0]
    if unit not in UNIT_MM:
        raise InvalidInput("unknown spatial unit", field=field, value=f"{source} ({unit})", expected=" | ".join(UNIT_MM))
    scale = np.diag([UNIT_MM[unit]] * 3 + [1.0])
    return checked_affine(RAS_TO_LPS @ scale @ ras, field, source)


def load_nifti(path: str | Path, field: str) -> Volume:
    """A NIfTI's voxels placed in LPS mm.

    Raises:
        InvalidInput: a damaged file, no sform nor qform, not 3-D, not one number a voxel, too many voxels.
    """
    import nibabel as nib

    p = regular_file(path, field, MAX_IMAGE_BYTES)
    source = str(p)
    try:
        image: Any = nib.load(source)  # the header only: the voxels are read below, once their size is known
        shape, dtype = tuple(int(n) for n in image.shape), np.dtype(image.get_data_dtype())
    except Exception as exc:
        raise InvalidInput(f"cannot read the NIfTI: {type(exc).__name__}: {exc}", field=field, value=source) from exc
    if len(shape) == 4 and shape[3] == 1:
        shape = shape[:3]
    if len(shape) != 3:
        raise InvalidInput("the NIfTI is not a 3-D volume", field=field, value=f"{source} {shape}", expected="(i, j, k)")
    if dtype.kind not in "iubf" or dtype.fields is not None:
        raise InvalidInput("an image holds one number a voxel", field=field, value=f"{source} ({dtype})", expected="not RGB")
    affine = nifti_affine(image, field, source)
    check_voxels(shape, field, source)
    try:
        data = np.asanyarray(image.dataobj).reshape(shape)
    except Exception as exc:
        raise InvalidInput(f"cannot read the NIfTI voxels: {type(exc).__name__}: {exc}", field=field, value=source) from exc
    return Volume(np.asarray(data), affine, sha256_of(p), source)
