"""Where the package's data lives: the committed DH table and URDF, and the task presets.

Nothing imports :mod:`robosculpt.model` just to find a file. In a wheel the URDF
folder is ``robosculpt/urdf`` (force-included from the repository's ``urdf/``);
in a source checkout or editable install it is the repository's ``urdf/``.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import InvalidInput, ModelError

__all__ = [
    "data_dir",
    "default_urdf_path",
    "default_table_path",
    "formats_path",
    "presets_dir",
    "preset_names",
    "preset_path",
]

_HERE = Path(__file__).resolve().parent


def data_dir() -> Path:
    """Folder holding ``robosculpt_dh.toml`` and the generated ``robosculpt.urdf``."""
    for candidate in (_HERE / "urdf", _HERE.parent / "urdf"):
        if (candidate / "robosculpt.urdf").exists():
            return candidate
    raise ModelError("cannot find the robosculpt URDF folder", value=str(_HERE.parent / "urdf"))


def default_urdf_path() -> Path:
    """The committed ``urdf/robosculpt.urdf``."""
    return data_dir() / "robosculpt.urdf"


def default_table_path() -> Path:
    """The committed design table ``urdf/robosculpt_dh.toml`` (Table 3.1)."""
    return data_dir() / "robosculpt_dh.toml"


def formats_path() -> Path:
    """The file-format reference (``docs/FORMATS.md``; ``robosculpt/FORMATS.md`` in a wheel)."""
    for candidate in (_HERE / "FORMATS.md", _HERE.parent / "docs" / "FORMATS.md"):
        if candidate.is_file():
            return candidate
    raise ModelError("cannot find the file-format reference", value=str(_HERE.parent / "docs" / "FORMATS.md"))


def presets_dir() -> Path:
    """Folder of the shipped task presets (``task1.toml``, ``task2.toml``)."""
    return _HERE / "task" / "presets"


def preset_names() -> list[str]:
    """Names of the shipped task presets (``task1``, ``task2``, ...)."""
    return sorted(p.stem for p in presets_dir().glob("*.toml"))


def preset_path(name_or_file: str | os.PathLike[str]) -> Path:
    """Resolve FILE_OR_PRESET: an existing file, else a preset name."""
    from ._validate import path_like

    p = Path(path_like(name_or_file, "FILE_OR_PRESET"))
    if p.is_file():
        return p
    candidate = presets_dir() / f"{name_or_file}.toml"
    if candidate.is_file():
        return candidate
    raise InvalidInput(
        "no such task file or preset",
        field="task",
        value=str(name_or_file),
        expected="a TOML file or one of " + ", ".join(preset_names()),
    )
