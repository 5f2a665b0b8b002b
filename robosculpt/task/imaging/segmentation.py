"""3D Slicer segmentations (``.seg.nrrd``): the segments a file holds, by name, label value and layer (issue 24).

Slicer writes a segmentation as a NRRD whose header lists each segment ``N`` in key/value pairs
(``SegmentN_Name``, ``SegmentN_LabelValue``, ``SegmentN_Layer``, ``SegmentN_ID``...). Its voxels are one
label map a *layer*: a 3-D file is one layer, a 4-D one has the layers on its first axis (space direction
``none``), which is how overlapping segments are kept. Segment N is the voxels of layer ``SegmentN_Layer``
equal to ``SegmentN_LabelValue``. Files of Slicer before 4.11 give neither: then each segment is its own
layer (N) of value 1 (slicerio 1.4 reads a missing layer as 0 instead).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import InvalidInput
from .nrrd import load_nrrd
from .volume import Volume

__all__ = ["SegmentInfo", "is_segmentation", "segments_of", "load_segmentation"]

_NAME = re.compile(r"^Segment(\d+)_Name$")


@dataclass(frozen=True)
class SegmentInfo:
    """One segment of a segmentation: its index N in the header, name, label value, layer and id."""

    index: int
    name: str
    label: int
    layer: int
    id: str


def is_segmentation(header: dict[str, Any]) -> bool:
    """Whether a NRRD header lists Slicer segments."""
    return any(_NAME.match(str(k)) for k in header)


def _integer(header: dict[str, Any], key: str, default: int, field: str, source: str) -> int:
    raw = header.get(key)
    if raw is None:
        return default
    try:
        return int(str(raw).strip())
    except ValueError:
        raise InvalidInput(f"{key} is not an integer", field=field, value=f"{source} ({key}={raw!r})") from None


def segments_of(header: dict[str, Any], layers: int, field: str, source: str) -> list[SegmentInfo]:
    """The segments a header lists, in the order of N (module docstring).

    Raises:
        InvalidInput: a label value or layer that is not an integer, a layer the voxels do not have.
    """
    found = sorted(int(m.group(1)) for k in header if (m := _NAME.match(str(k))))
    out = []
    for n in found:
        name = str(header[f"Segment{n}_Name"])
        layer = _integer(header, f"Segment{n}_Layer", n if layers > 1 else 0, field, source)
        label = _integer(header, f"Segment{n}_LabelValue", 1, field, source)
        if not 0 <= layer < layers:
            raise InvalidInput(
                f"segment {name!r} is in layer {layer}, but the file has {layers} layer(s)",
                field=field,
                value=source,
                expected=f"Segment{n}_Layer in 0..{layers - 1}",
            )
        out.append(SegmentInfo(n, name, label, layer, str(header.get(f"Segment{n}_ID", f"Segment_{n}"))))
    return out


def load_segmentation(path: str | Path, field: str) -> tuple[Volume, list[SegmentInfo]]:
    """A ``.seg.nrrd``'s voxels (layers, i, j, k) placed in LPS mm, and its segments.

    Raises:
        InvalidInput: as :func:`~robosculpt.task.imaging.nrrd.load_nrrd`; a file listing no segment.
    """
    volume, header = load_nrrd(path, field, layers=True)
    if not is_segmentation(header):
        raise InvalidInput(
            "the file lists no segment (no SegmentN_Name in its header)",
            field=field,
            value=volume.source,
            expected="a 3D Slicer segmentation (.seg.nrrd), or a label value of a plain label map",
        )
    data = np.asarray(volume.data)
    return volume, segments_of(header, int(data.shape[0]), field, volume.source)
