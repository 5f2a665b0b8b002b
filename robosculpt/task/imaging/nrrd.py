"""NRRD volumes (label maps, scalar images, Slicer segmentations' voxels) in LPS mm, through pynrrd (issue 24).

A voxel (i, j, k) lies at ``space origin + i d_i + j d_j + k d_k`` in the file's ``space``, with d the rows of
``space directions`` (oblique and anisotropic grids are exact: the directions are the affine's columns).
``space`` LPS (``left-posterior-superior``) is the package's frame; RAS (``right-anterior-superior``) and LAS
turn x and y (RAS) or y (LAS) over. A file without an anatomical ``space``, without ``space directions``,
or with other than three spatial axes is refused: its voxels cannot be placed. A segmentation's layer axis
(the first, its direction ``none``) is the one non-spatial axis allowed, when the caller says so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import regular_file
from ...errors import InvalidInput
from .volume import MAX_IMAGE_BYTES, Volume, check_voxels, checked_affine, sha256_of

__all__ = ["SPACES", "read_nrrd_header", "load_nrrd"]

#: The anatomical spaces understood, by every spelling NRRD allows: the sign of x, y, z from that space to LPS.
SPACES: dict[str, tuple[float, float, float]] = {
    "left-posterior-superior": (1.0, 1.0, 1.0),
    "lps": (1.0, 1.0, 1.0),
    "right-anterior-superior": (-1.0, -1.0, 1.0),
    "ras": (-1.0, -1.0, 1.0),
    "left-anterior-superior": (1.0, -1.0, 1.0),
    "las": (1.0, -1.0, 1.0),
}


def read_nrrd_header(path: str | Path, field: str) -> tuple[Path, dict[str, Any]]:
    """The checked file and its header (the voxels are not read)."""
    import nrrd

    p = regular_file(path, field, MAX_IMAGE_BYTES)
    try:
        header = dict(nrrd.read_header(str(p)))
    except Exception as exc:  # pynrrd raises NRRDError, ValueError... on a damaged header
        raise InvalidInput(f"cannot read the NRRD header: {type(exc).__name__}: {exc}", field=field, value=str(p)) from exc
    return p, header


def _affine(header: dict[str, Any], field: str, source: str, layers: bool) -> np.ndarray:
    """The (4, 4) voxel -> LPS mm map of a header (module docstring)."""
    space = header.get("space")
    if not isinstance(space, str) or space.lower() not in SPACES:
        raise InvalidInput(
            "the NRRD has no anatomical space: its voxels cannot be placed",
            field=field,
            value=f"{source} (space: {space})",
            expected="space: left-posterior-superior (LPS), right-anterior-superior (RAS) or left-anterior-superior",
        )
    dirs = header.get("space directions")
    origin = header.get("space origin")
    if dirs is None or origin is None:
        missing = "space directions" if dirs is None else "space origin"
        raise InvalidInput(f"the NRRD has no '{missing}': its voxels cannot be placed", field=field, value=source)
    dirs = np.asarray(dirs, dtype=float)
    spatial = np.all(np.isfinite(dirs), axis=1)
    want = [False, True, True, True] if layers and len(dirs) == 4 else [True, True, True]
    if dirs.ndim != 2 or dirs.shape[1] != 3 or spatial.tolist() != want:
        raise InvalidInput(
            "the NRRD is not a 3-D volume in a 3-D space",
            field=field,
            value=f"{source} (dimension {header.get('dimension')}, space directions {np.asarray(dirs).tolist()})",
            expected="three spatial axes" + (" (a segmentation: a first layer axis of direction 'none')" if layers else ""),
        )
    sign = np.array(SPACES[space.lower()])
    affine = np.eye(4)
    affine[:3, :3] = (dirs[spatial] * sign).T  # column a: the step of index a, in LPS
    affine[:3, 3] = np.asarray(origin, dtype=float).reshape(-1)[:3] * sign
    return checked_affine(affine, field, source)


def load_nrrd(path: str | Path, field: str, *, layers: bool = False) -> tuple[Volume, dict[str, Any]]:
    """A NRRD's voxels placed in LPS mm, and its header (a segmentation's segments are read from it).

    Args:
        path: the .nrrd (or .seg.nrrd) file.
        field: the task-file key naming it, for messages.
        layers: allow a first, non-spatial layer axis (a 3D Slicer segmentation); the data are then
            (layers, i, j, k) (a 3-D file gets a layer axis of length 1).

    Raises:
        InvalidInput: a damaged file, no anatomical space, not 3-D, degenerate directions, too many voxels.
    """
    import nrrd

    p, header = read_nrrd_header(path, field)
    source = str(p)
    affine = _affine(header, field, source, layers)
    sizes = tuple(int(n) for n in np.asarray(header.get("sizes", ()), dtype=np.int64).reshape(-1))
    check_voxels(sizes, field, source)
    try:
        data, _ = nrrd.read(source, index_order="F")  # data[i, j, k]: the first index the fastest in the file
    except Exception as exc:
        raise InvalidInput(f"cannot read the NRRD voxels: {type(exc).__name__}: {exc}", field=field, value=source) from exc
    data = np.asarray(data)
    if data.dtype.kind not in "iubf" or data.dtype.fields is not None:
        raise InvalidInput("an image holds one number a voxel", field=field, value=f"{source} ({data.dtype})")
    if layers and data.ndim == 3:
        data = data[None]
    return Volume(data, affine, sha256_of(p), source), header
