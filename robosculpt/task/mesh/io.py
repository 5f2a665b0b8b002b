"""Reading segmented volumes: closed triangle meshes (STL, OBJ, PLY) and NIfTI label maps (issue 14).

Both come back as a closed :class:`trimesh.Trimesh` in metres, in the file's frame. A label map
becomes a mesh by marching cubes (:mod:`robosculpt.task.imaging.surface`) of the voxels carrying ``label``, in
the image's world coordinates (its affine as-is, mm in NIfTI; ``kind = "segmentation"`` reads LPS instead);
the volume is padded by one empty voxel so that the surface is closed where the label touches the image's border.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..._validate import regular_file
from ...errors import InvalidInput
from ..imaging.surface import MERGE_DIGITS_MM, closed_mesh, mask_vertices, merged_mesh

__all__ = ["MESH_SUFFIXES", "LABEL_SUFFIXES", "UNITS", "load_volume", "load_mesh_file", "load_label_map"]

MESH_SUFFIXES = (".stl", ".obj", ".ply")
LABEL_SUFFIXES = (".nii", ".nii.gz")
#: Length units of a file: metres per unit.
UNITS = {"m": 1.0, "mm": 1e-3}
#: Largest extent (m) of a cavity or a critical structure: an ear is centimetres (a wrong unit is 1000x off).
MAX_VOLUME_SIZE = 0.3
#: Largest mesh or label map read (bytes).
MAX_VOLUME_BYTES = 512 << 20
#: Most voxels of a label map (512^3): read, masked and padded to float32 for marching cubes, about
#: (bytes a label + 5) a voxel, 0.9 GiB for 16-bit labels. Checked from the header, before the voxels are read.
MAX_LABEL_VOXELS = 1 << 27


def _suffix(path: Path) -> str:
    name = path.name.lower()
    return ".nii.gz" if name.endswith(".nii.gz") else path.suffix.lower()


def load_volume(
    path: str | Path,
    field: str,
    *,
    units: str = "mm",
    label: int | None = None,
    kind: str | None = None,
    smoothing: float = 0.0,
) -> Any:
    """A closed mesh (metres, file frame) from a mesh file or a label map.

    Args:
        path: the file (STL, OBJ, PLY, or NIfTI .nii / .nii.gz).
        field: the task-file key naming it, for messages (``cavity.file``, ``critical[0].file``).
        units: ``"mm"`` or ``"m"``: the unit of the file's coordinates (a label map's affine).
        label: the label of the volume in a label map (default 1); not allowed for a mesh.
        kind: ``"mesh"`` or ``"label"`` when the task file says which (checked against the suffix).
        smoothing: a label map's Gaussian blur before marching cubes (sigma, voxels;
            :mod:`robosculpt.task.imaging.surface`); a mesh is read as it is.

    Raises:
        InvalidInput: an unknown suffix or unit, a mesh that is not closed, an absent label.
    """
    if not isinstance(units, str) or units not in UNITS:
        raise InvalidInput("unknown unit", field=field.rsplit(".", 1)[0] + ".units", value=units, expected="'mm' or 'm'")
    p = regular_file(path, field, MAX_VOLUME_BYTES)
    suffix = _suffix(p)
    if kind is not None and suffix in (MESH_SUFFIXES if kind == "label" else LABEL_SUFFIXES):
        wanted = LABEL_SUFFIXES if kind == "label" else MESH_SUFFIXES
        raise InvalidInput(
            f"a {kind} cavity is read from {' / '.join(wanted)}",
            field=field,
            value=p.name,
            expected=f'kind = "{"mesh" if kind == "label" else "label"}" for this file, or a {" / ".join(wanted)} file',
        )
    if suffix in MESH_SUFFIXES:
        if label is not None:
            raise InvalidInput("a mesh has no labels", field=field.rsplit(".", 1)[0] + ".label", value=label)
        mesh = load_mesh_file(p, field, units)
    elif suffix in LABEL_SUFFIXES:
        mesh = load_label_map(p, field, 1 if label is None else label, units, smoothing)
    else:
        raise InvalidInput(
            "unknown file type", field=field, value=p.name, expected="one of " + ", ".join(MESH_SUFFIXES + LABEL_SUFFIXES)
        )
    mesh.apply_scale(UNITS[units])
    size = float(np.max(mesh.extents))
    if size > MAX_VOLUME_SIZE:
        raise InvalidInput(
            f"the volume is {size:.4g} m across",
            field=field.rsplit(".", 1)[0] + ".units",
            value=units,
            expected=f"a volume at most {MAX_VOLUME_SIZE:g} m across (are the file's units {'mm' if units == 'm' else 'm'}?)",
        )
    return mesh


def load_mesh_file(path: Path, field: str, units: str = "mm") -> Any:
    """A closed triangle mesh from STL, OBJ or PLY (in the file's units), outward normals (positive volume)."""
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on a damaged file
        raise InvalidInput(f"cannot read the mesh: {type(exc).__name__}: {exc}", field=field, value=str(path)) from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InvalidInput("the file holds no triangles", field=field, value=str(path), expected="a closed triangle mesh")
    return _closed(_merged(loaded, units), field, str(path))


def merge_digits(units: str) -> int:
    """Decimal digits (of the file's unit) to which coincident vertices are merged: 1e-8 mm whatever the unit.

    trimesh merges within 1e-8 of the file's unit (``tol.merge``); in a file in metres that is 1e-5 mm,
    which fuses distinct vertices of a fine mesh (the shipped mastoid rescaled to metres was left with two
    open edges). The tolerance is kept at 1e-8 mm = 1e-11 m: 8 digits in mm (trimesh's own), 11 in m.
    """
    return MERGE_DIGITS_MM + round(math.log10(UNITS[units] / UNITS["mm"]))


def _merged(mesh: Any, units: str) -> Any:
    """trimesh's processing (drop non-finite vertices, merge coincident ones) at :func:`merge_digits`."""
    return merged_mesh(mesh, merge_digits(units))


def load_label_map(path: Path, field: str, label: int, units: str = "mm", smoothing: float = 0.0) -> Any:
    """Marching cubes of the voxels equal to ``label`` (blurred by ``smoothing`` voxels first), in the image's world
    coordinates (its affine)."""
    import nibabel as nib
    import trimesh

    try:
        image: Any = nib.load(str(path))  # the header only: the voxels are read below, once their size is known
        shape, dtype = tuple(int(n) for n in image.shape), np.dtype(image.get_data_dtype())
    except Exception as exc:
        raise InvalidInput(f"cannot read the label map: {type(exc).__name__}: {exc}", field=field, value=str(path)) from exc
    if len(shape) != 3:
        raise InvalidInput("a label map must be a 3-D image", field=field, value=shape, expected="(i, j, k)")
    if dtype.kind not in "iubf" or dtype.fields is not None:
        raise InvalidInput(
            "a label map holds one number a voxel", field=field, value=str(dtype), expected="an integer image (not RGB)"
        )
    voxels = math.prod(shape)
    if voxels > MAX_LABEL_VOXELS:
        raise InvalidInput(
            f"the label map is too large ({voxels} voxels, about {voxels * (dtype.itemsize + 5) / 2**30:.1f} GiB to mesh)",
            field=field,
            value=shape,
            expected=f"at most {MAX_LABEL_VOXELS} voxels (about {MAX_LABEL_VOXELS * 7 / 2**30:.1f} GiB for 16-bit labels)",
        )
    try:
        data = np.asanyarray(image.dataobj)
    except Exception as exc:
        raise InvalidInput(f"cannot read the label map: {type(exc).__name__}: {exc}", field=field, value=str(path)) from exc
    if not isinstance(label, int) or isinstance(label, bool):
        raise InvalidInput("must be an integer", field=field.rsplit(".", 1)[0] + ".label", value=label)
    if label == 0:
        raise InvalidInput(
            "label 0 is a label map's background",
            field=field.rsplit(".", 1)[0] + ".label",
            value=label,
            expected="the label of the segmented volume (usually 1)",
        )
    mask = data == label
    if not mask.any():
        present = [int(v) for v in np.unique(data)[:10]]
        raise InvalidInput(
            f"label {label} is absent from the map",
            field=field.rsplit(".", 1)[0] + ".label",
            value=label,
            expected=f"one of the labels present: {present}",
        )
    world, faces = mask_vertices(mask, np.asarray(image.affine, dtype=float), smoothing=smoothing)  # the affine's frame
    mesh = trimesh.Trimesh(world, faces, process=False)
    return _closed(_merged(mesh, units), field, str(path))


def _closed(mesh: Any, field: str, source: str) -> Any:
    """The mesh with outward normals, or an error naming its open edges (:func:`~robosculpt.task.imaging.surface.closed_mesh`)."""
    return closed_mesh(mesh, field, source)
