"""A volume read from an image file, in the package's one image convention: LPS, millimetres (issue 24).

3D Slicer writes its files in LPS (x to the patient's left, y to posterior, z to superior), lengths in mm;
DICOM is LPS already. Every reader of :mod:`robosculpt.task.imaging` converts its file's frame to it, so a
voxel (i, j, k) of :attr:`Volume.data` lies at ``affine @ (i, j, k, 1)`` in LPS mm whatever the format.
World positions elsewhere in the package are metres: :func:`lps_mm_to_m`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ...errors import InvalidInput

__all__ = ["Volume", "RAS_TO_LPS", "MAX_VOXELS", "MAX_IMAGE_BYTES", "sha256_of", "checked_affine", "check_voxels", "lps_mm_to_m"]

#: RAS <-> LPS: x and y change sign (the map is its own inverse).
RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])
#: Most voxels of an image read (512^3), checked from the header before the voxels are read.
MAX_VOXELS = 1 << 27
#: Largest image file read (bytes); a DICOM series counts the sum of its files.
MAX_IMAGE_BYTES = 1 << 30
#: Metres per millimetre.
MM = 1e-3


@dataclass(frozen=True, eq=False)
class Volume:
    """An image's voxels placed in LPS mm.

    Attributes:
        data: the voxel array, indexed (i, j, k) (a segmentation's layers first: (layer, i, j, k)).
        affine: (4, 4) voxel index (i, j, k, 1) -> LPS mm.
        sha256: the file's SHA-256 (a DICOM series: of its files' digests in slice order), hex.
        source: the file or folder read.
    """

    data: np.ndarray
    affine: np.ndarray
    sha256: str
    source: str

    @property
    def spacing(self) -> np.ndarray:
        """The voxel's edges (mm) along i, j, k: the lengths of the affine's columns."""
        return np.asarray(np.linalg.norm(self.affine[:3, :3], axis=0))

    def world(self, ijk: ArrayLike) -> np.ndarray:
        """Voxel indices (..., 3) (fractional allowed) -> LPS mm (..., 3)."""
        v = np.asarray(ijk, dtype=float)
        return np.asarray(v @ self.affine[:3, :3].T + self.affine[:3, 3])

    def index(self, lps_mm: ArrayLike) -> np.ndarray:
        """LPS mm (..., 3) -> fractional voxel indices (..., 3), the inverse of :meth:`world`."""
        p = np.asarray(lps_mm, dtype=float) - self.affine[:3, 3]
        return np.asarray(np.linalg.solve(self.affine[:3, :3], p.reshape(-1, 3).T).T.reshape(p.shape))


def sha256_of(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def lps_mm_to_m(points: ArrayLike) -> np.ndarray:
    """LPS mm -> LPS m (the package's lengths)."""
    return np.asarray(points, dtype=float) * MM


def checked_affine(affine: ArrayLike, field: str, source: str) -> np.ndarray:
    """A finite, invertible voxel->LPS affine (4, 4), or an error naming the file."""
    a = np.asarray(affine, dtype=float)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise InvalidInput(
            "the image's voxel-to-world map is not finite", field=field, value=source, expected="a finite 4x4 affine"
        )
    m = a[:3, :3]
    scale = float(np.abs(m).max())
    if scale == 0.0 or abs(float(np.linalg.det(m))) < 1e-9 * scale**3:
        raise InvalidInput(
            "the image's voxel axes are degenerate (zero or parallel directions)",
            field=field,
            value=source,
            expected="three independent voxel directions",
        )
    return a


def check_voxels(shape: tuple[int, ...], field: str, source: str) -> None:
    """Refuse an image of more than :data:`MAX_VOXELS` voxels, before reading them."""
    n = int(np.prod(shape, dtype=np.int64)) if shape else 0
    if n > MAX_VOXELS:
        raise InvalidInput(
            f"the image is too large ({n} voxels)",
            field=field,
            value=f"{source} {tuple(shape)}",
            expected=f"at most {MAX_VOXELS}",
        )
    if n == 0:
        raise InvalidInput(
            "the image holds no voxel", field=field, value=f"{source} {tuple(shape)}", expected="a non-empty volume"
        )
