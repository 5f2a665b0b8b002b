"""One segment of an image file, as a boolean mask on its voxel grid placed in LPS mm (issue 24).

A segment is chosen in a 3D Slicer segmentation (``.seg.nrrd``) by its name (``SegmentN_Name``) or its
label value, and in a plain label map (``.nrrd``, ``.nii``, ``.nii.gz``) by its label value. A segment that is
not there is refused with the list of those that are; one without a voxel is refused as empty.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InvalidInput
from .nifti import NIFTI_SUFFIXES, load_nifti
from .nrrd import load_nrrd, read_nrrd_header
from .segmentation import SegmentInfo, is_segmentation, load_segmentation
from .volume import Volume

__all__ = ["Segment", "SEGMENT_SUFFIXES", "image_suffix", "load_segment", "segment_of_volume"]

SEGMENT_SUFFIXES = (".seg.nrrd", ".nrrd", *NIFTI_SUFFIXES)
#: Label values listed in a message about a plain label map.
SHOWN_LABELS = 20


@dataclass(frozen=True, eq=False)
class Segment:
    """A segment's voxels.

    Attributes:
        mask: (I, J, K) bool, the segment's voxels.
        affine: (4, 4) voxel index -> LPS mm.
        name: the segment's name (a label map's: ``label N``).
        label: its label value.
        sha256: the file's SHA-256 (hex); source: the file.
    """

    mask: np.ndarray
    affine: np.ndarray
    name: str
    label: int
    sha256: str
    source: str

    @property
    def volume_mm3(self) -> float:
        """The segment's volume (mm^3): its voxels times a voxel's volume."""
        return float(self.mask.sum() * abs(np.linalg.det(self.affine[:3, :3])))


def image_suffix(path: Path) -> str:
    """The suffix that tells a file's format (``.seg.nrrd`` and ``.nii.gz`` are one suffix)."""
    name = path.name.lower()
    for s in (".seg.nrrd", ".nii.gz"):
        if name.endswith(s):
            return s
    return path.suffix.lower()


def _pick(segments: list[SegmentInfo], segment: str | int, field: str, source: str) -> SegmentInfo:
    listed = ", ".join(f"{s.name!r} (label {s.label}, layer {s.layer})" for s in segments) or "none"
    if isinstance(segment, str):
        hits = [s for s in segments if s.name == segment]
    else:
        hits = [s for s in segments if s.label == segment]
    if not hits:
        what = f"segment {segment!r}" if isinstance(segment, str) else f"no segment of label value {segment}"
        raise InvalidInput(
            f"{what} is not in {Path(source).name}" if isinstance(segment, str) else f"{what} in {Path(source).name}",
            field=field,
            value=segment,
            expected=f"one of the segments present: {listed}",
        )
    if len(hits) > 1:
        raise InvalidInput(
            f"label value {segment} is used by {len(hits)} segments (in different layers)",
            field=field,
            value=segment,
            expected="a segment name: " + ", ".join(repr(s.name) for s in hits),
        )
    return hits[0]


def _checked_request(segment: object, field: str) -> str | int:
    if isinstance(segment, bool) or not isinstance(segment, str | int) or segment == "":
        raise InvalidInput("not a segment", field=field, value=segment, expected="a segment name or a label value (integer)")
    if isinstance(segment, int) and segment <= 0:
        raise InvalidInput("label 0 is the background", field=field, value=segment, expected="a label value > 0")
    return segment


def segment_of_volume(volume: Volume, segment: int, field: str) -> Segment:
    """The voxels of a plain label map (3-D :class:`Volume`) equal to ``segment``."""
    data = np.asarray(volume.data)
    mask = data == segment
    if not mask.any():
        present: list[int | str] = [int(v) for v in np.unique(data) if v != 0]
        shown = present[:SHOWN_LABELS] + (["..."] if len(present) > SHOWN_LABELS else [])
        raise InvalidInput(
            f"label {segment} is absent from {Path(volume.source).name}",
            field=field,
            value=segment,
            expected=f"one of the labels present: {shown}",
        )
    return Segment(mask, volume.affine, f"label {segment}", segment, volume.sha256, volume.source)


def load_segment(path: str | Path, segment: object, field: str, segment_field: str) -> Segment:
    """The segment ``segment`` (a name or a label value) of an image file.

    Args:
        path: a ``.seg.nrrd``, ``.nrrd``, ``.nii`` or ``.nii.gz`` file.
        segment: a segment name (a segmentation), or a label value (> 0).
        field: the task-file key naming the file; segment_field: the one naming the segment.

    Raises:
        InvalidInput: an unknown file type, a name in a plain label map, a missing segment (listing those
            present), an empty segment, and the readers' errors.
    """
    request = _checked_request(segment, segment_field)
    p = Path(path)
    suffix = image_suffix(p)
    if suffix not in SEGMENT_SUFFIXES:
        raise InvalidInput("unknown image type", field=field, value=p.name, expected="one of " + ", ".join(SEGMENT_SUFFIXES))
    if suffix == ".seg.nrrd" or (suffix == ".nrrd" and is_segmentation(read_nrrd_header(p, field)[1])):
        volume, segments = load_segmentation(p, field)
        info = _pick(segments, request, segment_field, volume.source)
        mask = np.asarray(volume.data)[info.layer] == info.label
        if not mask.any():
            raise InvalidInput(
                f"segment {info.name!r} is empty (no voxel of label {info.label} in layer {info.layer})",
                field=segment_field,
                value=request,
                expected="a segment with voxels",
            )
        return Segment(mask, volume.affine, info.name, info.label, volume.sha256, volume.source)
    if isinstance(request, str):
        raise InvalidInput(
            f"{p.name} is a plain label map: its segments have no names",
            field=segment_field,
            value=request,
            expected="a label value (integer), or a .seg.nrrd segmentation",
        )
    volume = load_nifti(p, field) if suffix in NIFTI_SUFFIXES else load_nrrd(p, field)[0]
    return segment_of_volume(volume, request, segment_field)
