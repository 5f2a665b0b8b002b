"""Task documents of mesh cavities for the tests: a file placed where the shipped ``mastoid`` opens."""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: The mastoid preset's placement (m, rad): RoBoSculpt reaches a cavity opened there.
PLACEMENT = {
    "origin": [-0.13120615758428104, 0.0, 0.15684040286651337],
    "rotation": [["y", 1.2217304763960306], ["z", 1.5707963267948966]],
    "clearance_margin": 0.015,
}


def layered_doc(file: str | Path, *, pattern: str = "contour", rate: float = 20.0, **tool: float) -> dict[str, Any]:
    """A layered task of the mesh ``file`` (mm, opening along +z) with a 1.5 mm burr on a 0.8 mm shaft unless ``tool``
    says otherwise."""
    cavity = {"kind": "mesh", "file": str(file), "units": "mm", "access": [0.0, 0.0, 1.0], **PLACEMENT}
    return {
        "cavity": cavity,
        "tool": {"burr_radius": 0.0015, "shaft_radius": 0.0008, **tool},
        "path": {"kind": "layers", "pattern": pattern, "rate": rate},
    }
