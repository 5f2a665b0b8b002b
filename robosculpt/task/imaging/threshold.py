"""A segment made from a CT by a Hounsfield threshold, with a connected-component pick (issue 24).

The voxels within ``[lower, upper]`` HU are split into 6-connected components (scipy.ndimage); the
segment is the largest component, or the one holding a given point (LPS mm). ``bone`` and ``skin`` are the
usual CT thresholds (cortical and trabecular bone; soft tissue against air); ``skin`` fills the enclosed
holes of its component (the airways, sinuses, the inside of the skull) so its surface is the outer skin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ...errors import InvalidInput
from .segment import Segment
from .volume import Volume

__all__ = ["Threshold", "THRESHOLDS", "threshold_segment"]


@dataclass(frozen=True)
class Threshold:
    """A HU window and whether the component's enclosed holes are filled."""

    lower: float
    upper: float = np.inf
    fill_holes: bool = False


#: The named thresholds (HU).
THRESHOLDS = {"bone": Threshold(300.0), "skin": Threshold(-300.0, fill_holes=True)}


def threshold_segment(
    ct: Volume,
    threshold: str | Threshold,
    *,
    point: ArrayLike | None = None,
    name: str | None = None,
    field: str = "threshold",
) -> Segment:
    """The voxels of ``ct`` in the threshold's window, one connected component of them.

    Args:
        ct: a 3-D volume in HU (:func:`~robosculpt.task.imaging.dicom.load_dicom_series`, NRRD, NIfTI).
        threshold: ``"bone"``, ``"skin"`` or a :class:`Threshold`.
        point: LPS mm: take the component holding this point; None: the largest component.
        name: the segment's name (default the threshold's name).
        field: for messages.

    Raises:
        InvalidInput: an unknown threshold, no voxel in the window, a point outside the image or the window.
    """
    from scipy import ndimage

    if isinstance(threshold, str):
        if threshold not in THRESHOLDS:
            raise InvalidInput("unknown threshold", field=field, value=threshold, expected=" | ".join(THRESHOLDS))
        label, window = threshold, THRESHOLDS[threshold]
    else:
        label, window = "threshold", threshold
    data = np.asarray(ct.data, dtype=float)
    if data.ndim != 3:
        raise InvalidInput("a threshold is taken on a 3-D image", field=field, value=data.shape)
    inside = (data >= window.lower) & (data <= window.upper)
    components, count = ndimage.label(inside)
    if count == 0:
        raise InvalidInput(
            f"no voxel in the window [{window.lower:g}, {window.upper:g}] HU",
            field=field,
            value=ct.source,
            expected="a CT in Hounsfield units",
        )
    if point is None:
        sizes = np.bincount(components.ravel())[1:]
        pick = int(np.argmax(sizes)) + 1
    else:
        ijk = np.rint(ct.index(np.asarray(point, dtype=float))).astype(int)
        if np.any(ijk < 0) or np.any(ijk >= np.array(data.shape)):
            raise InvalidInput(
                "the point is outside the image", field=field, value=np.asarray(point).tolist(), expected="LPS mm in the image"
            )
        pick = int(components[tuple(ijk)])
        if pick == 0:
            raise InvalidInput(
                f"the point's voxel ({data[tuple(ijk)]:g} HU) is outside the window [{window.lower:g}, {window.upper:g}] HU",
                field=field,
                value=np.asarray(point).tolist(),
                expected="a point inside the structure",
            )
    mask = components == pick
    if window.fill_holes:
        mask = ndimage.binary_fill_holes(mask)
    return Segment(np.asarray(mask, dtype=bool), ct.affine, name or label, 1, ct.sha256, ct.source)
