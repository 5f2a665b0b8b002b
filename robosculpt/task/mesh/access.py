"""The access direction a cavity file does not state: the normal of its opening (issue 24).

A segmented cavity is opened where the skull cuts it, and that cut is its one flat face: its cap. When a task file
gives no ``[cavity] access``, the directions along which large flat patches of the cavity's surface look out are
tried, largest first (:data:`CANDIDATES` of them, each turned to its patch's mean normal), each as
:func:`~robosculpt.task.mesh.opening.find_cap` judges an access: a cap with nothing of the cavity beyond it,
meeting the wall at a crease, over an opening of at least :data:`~robosculpt.task.mesh.opening.MIN_OPENING_SHARE`
of the largest section. A patch of a curved wall can pass that test; the skull's cut is flat: of the caps found,
the one with the largest area of faces within :data:`FLAT_ANGLE` of its fitted normal is the opening, and the
access is those faces' mean normal. Two caps of about the same flat area facing apart (a box's top and bottom look alike to a
mesh) are refused: the file must say which is open.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InvalidInput
from ...model.rotations import minimal_rotation
from .opening import MIN_OPENING_SHARE, as_trimesh, find_cap, find_opening, largest_section

__all__ = ["opening_normal", "CANDIDATES", "PATCH_ANGLE"]

#: Directions tried, largest flat patch first.
CANDIDATES = 6
#: A face belongs to a direction's patch when its normal is within this angle (rad) of it.
PATCH_ANGLE = np.radians(10.0)
#: Directions sampled on the sphere to find the patches.
SPHERE_SAMPLES = 2000
#: A cap is judged by its flat area: its faces within this angle (rad) of its fitted normal.
FLAT_ANGLE = np.radians(2.0)
#: A second cap of at least this share of the first's flat area, facing more than 60 degrees away, makes the access
#: ambiguous.
AMBIGUOUS_SHARE = 0.67


def _sphere(n: int) -> np.ndarray:
    """``n`` directions spread evenly over the sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _patches(mesh: Any) -> list[np.ndarray]:
    """Directions of the largest flat patches of the surface, largest first, at least 2 PATCH_ANGLE apart."""
    normals, areas = np.asarray(mesh.face_normals), np.asarray(mesh.area_faces)
    from scipy.spatial import cKDTree

    dirs = _sphere(SPHERE_SAMPLES)
    tree = cKDTree(dirs)
    binned = np.bincount(tree.query(normals)[1], weights=areas, minlength=len(dirs))  # each face's area at its direction
    around = tree.query_ball_point(dirs, 2.0 * np.sin(PATCH_ANGLE / 2))  # the directions within PATCH_ANGLE
    score = np.array([binned[n].sum() for n in around])
    out: list[np.ndarray] = []
    for i in np.argsort(-score, kind="stable"):
        if score[i] <= 0 or len(out) == CANDIDATES:
            break
        d = dirs[i]
        if any(float(d @ o) > np.cos(2 * PATCH_ANGLE) for o in out):
            continue
        for _ in range(3):  # to the patch's mean normal: a flat cap's own
            near = (normals @ d) > np.cos(PATCH_ANGLE)
            mean = (normals[near] * areas[near, None]).sum(axis=0)
            if not near.any() or np.linalg.norm(mean) == 0.0:
                break
            d = mean / np.linalg.norm(mean)
        else:
            if all(float(d @ o) < np.cos(2 * PATCH_ANGLE) for o in out):
                out.append(d)
    return out


def _cap_normal(mesh: Any, direction: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The fitted normal (file frame) and flat area (m^2) of the cap along ``direction``, or None when there is none."""
    R = minimal_rotation(direction)
    local = as_trimesh(np.asarray(mesh.vertices) @ R, np.asarray(mesh.faces))
    cap = find_cap(local)
    if cap is None:
        return None
    opening = find_opening(local, cap)
    if opening.is_empty or opening.area < MIN_OPENING_SHARE * largest_section(local, cap.rim):
        return None
    a, b, _ = cap.plane
    n = R @ np.array([-a, -b, 1.0])
    n /= np.linalg.norm(n)
    normals, areas = np.asarray(mesh.face_normals), np.asarray(mesh.area_faces)
    flat = (normals @ n) > np.cos(FLAT_ANGLE)
    own = cap.faces[flat[cap.faces]]  # the cap's flat faces: a flat cap's own normal, to rounding
    mean = (normals[own] * areas[own, None]).sum(axis=0)
    return (mean / np.linalg.norm(mean) if own.size else n), float(areas[flat].sum())


def opening_normal(mesh: Any, source: str = "cavity") -> np.ndarray:
    """The access direction (unit, the file's frame) of a closed cavity mesh: its opening's normal (module docstring).

    Raises:
        InvalidInput: no flat face opens the cavity, or two do (field ``cavity.access``).
    """
    found: list[tuple[np.ndarray, float]] = []
    for d in _patches(mesh):
        cap = _cap_normal(mesh, d)
        if cap is not None and all(float(cap[0] @ f[0]) < np.cos(2 * PATCH_ANGLE) for f in found):
            found.append(cap)
    if not found:
        raise InvalidInput(
            f"{source}: no flat face opens the cavity (no cap the skull cuts, with nothing of the cavity beyond it)",
            field="cavity.access",
            expected="[cavity] access: the direction out of the cavity through its opening",
        )
    found.sort(key=lambda f: -f[1])
    best = found[0]
    for other in found[1:]:
        if other[1] >= AMBIGUOUS_SHARE * best[1] and float(other[0] @ best[0]) < 0.5:
            shown = [np.round(f[0], 3).tolist() for f in (best, other)]
            raise InvalidInput(
                f"{source}: two flat faces could be its opening, along {shown[0]} and {shown[1]}",
                field="cavity.access",
                expected="[cavity] access: the direction out of the cavity through its opening",
            )
    return best[0]
