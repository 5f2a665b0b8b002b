"""Images in: segmentations, label maps and CT series read in one convention, LPS millimetres (issue 24).

* :mod:`~robosculpt.task.imaging.volume`: :class:`Volume` (voxels, the voxel -> LPS mm affine, sha256, source);
* :mod:`~robosculpt.task.imaging.nrrd`, :mod:`~robosculpt.task.imaging.nifti`, :mod:`~robosculpt.task.imaging.dicom`:
  NRRD (``space`` LPS/RAS, oblique ``space directions``), NIfTI (sform, else qform; RAS -> LPS), DICOM series (HU);
* :mod:`~robosculpt.task.imaging.segmentation`: 3D Slicer ``.seg.nrrd`` segments (name, label value, layer);
* :mod:`~robosculpt.task.imaging.segment`: one segment by name or label value -> :class:`Segment` (a mask);
* :mod:`~robosculpt.task.imaging.threshold`: a segment of a CT by a HU threshold and a connected component;
* :mod:`~robosculpt.task.imaging.surface`: a mask's closed surface (marching cubes through the affine), LPS m.
"""

from .dicom import load_dicom_series
from .nifti import load_nifti
from .nrrd import load_nrrd
from .segment import Segment, load_segment
from .segmentation import SegmentInfo, load_segmentation
from .surface import segment_surface
from .threshold import THRESHOLDS, Threshold, threshold_segment
from .volume import Volume, sha256_of

__all__ = [
    "Volume",
    "Segment",
    "SegmentInfo",
    "Threshold",
    "THRESHOLDS",
    "load_nrrd",
    "load_nifti",
    "load_dicom_series",
    "load_segmentation",
    "load_segment",
    "segment_surface",
    "threshold_segment",
    "sha256_of",
]
