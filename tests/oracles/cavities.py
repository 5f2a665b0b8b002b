"""Held-out-style cavities made outside the planner (issue 23), each written to a folder as its file(s) and a task TOML.

Every cavity is built from its own closed-form geometry, in the file's frame (mm, z = the access direction, the
skull's surface the plane z = 0, the cavity below it), and written the way a user's would be: a mesh from trimesh's
booleans (manifold) of exact primitives, a mesh by marching cubes of the analytic signed distance, or a NIfTI label
map of the voxels whose centres lie inside. The task TOML copies the shipped ``mastoid`` preset's placement (origin,
rotation, clearance margin, orientation, IK), so that RoBoSculpt reaches it, with ``[cavity]``, ``[[critical]]`` and
``[tool]`` of the cavity. What a test needs of the exact geometry comes back with it (:class:`Made`):

* ``inside(p)``: exact containment of file-frame points (N, 3) mm;
* ``sdf(p)``: the analytic signed distance (mm, negative inside) where there is one in closed form, else None;
* ``section(z)``: the exact section at height z (mm) as shapely geometry in file x, y (mm);
* ``mesh``: a reference trimesh of the exact shape (booleans of finely tessellated primitives), file frame, mm;
* ``cap``: the height (mm) of the written file's cap: 0, or for a label map the face of its top voxels;
* ``critical``: (name, reference trimesh mm, margin m, analytic signed distance mm) of each critical structure.

Shapes: :func:`two_lobes` (two vertical lobes joined by a saddle, near-vertical walls; burr 1 mm, shaft 0.8 mm),
:func:`l_pocket`, :func:`undercut` (wider below than at its opening), :func:`nerve_pocket` (a nerve 0.25 mm from
the wall, margin 0.4 mm), :func:`tilted_ellipsoid` (an anisotropic NIfTI with a flipped axis) and :func:`bowl`
(18 x 12 mm at 0.25 mm voxels, the grid shifted by ``shift`` voxels).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import nibabel as nib
import numpy as np
import shapely
import tomli_w
import trimesh
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union
from skimage.measure import marching_cubes

from robosculpt._resources import preset_path

__all__ = ["Made", "two_lobes", "l_pocket", "undercut", "nerve_pocket", "tilted_ellipsoid", "bowl", "to_file", "ALL"]

#: Segments a quarter circle in the exact outlines (area error ~1e-5 relative).
QUAD = 256
#: The mastoid preset's tool, which the cavities use unless they say otherwise (m, s).
TOOL = {"burr_radius": 0.002, "shaft_radius": 0.001, "shaft_length": 0.03, "step_over": 0.5, "layer_depth": 0.001}


@dataclass
class Made:
    """A written cavity and its exact geometry (module docstring). Lengths mm in the file's frame unless named m."""

    name: str
    toml: Path
    file: Path
    kind: str
    inside: Callable[[np.ndarray], np.ndarray]
    section: Callable[[float], Any]
    mesh: trimesh.Trimesh
    sdf: Callable[[np.ndarray], np.ndarray] | None = None
    cap: float = 0.0
    voxel: tuple[float, float, float] | None = None
    critical: list[tuple[str, trimesh.Trimesh, float, Callable[[np.ndarray], np.ndarray]]] = field(default_factory=list)
    tool: dict[str, float] = field(default_factory=dict)

    @property
    def opening(self) -> Any:
        """The exact shape's opening: its section just below the skull's plane z = 0, or below a label map's cap when
        that lies lower (shapely, file x, y mm). A label map's cap may lie up to half a voxel above or below z = 0."""
        return self.section(min(self.cap, 0.0) - 1e-9)


def to_file(points_world: np.ndarray) -> np.ndarray:
    """World points (m) in the file frame (mm) of every cavity here (the mastoid preset's placement)."""
    origin, rotation = _placement()
    return (np.asarray(points_world) - origin) @ rotation * 1e3


# ------------------------------------------------------------------ the shapes
def two_lobes(folder: Path, form: str = "mesh", *, voxel: float = 0.25, pitch: float = 0.3, **tool: float) -> Made:
    """Two vertical lobes (discs of radius 5 mm, centres 8 mm apart, walls vertical 0 to -4 mm, hemispherical
    bottoms 9 mm deep) joined by a saddle; opening area 2 pi 25 - (50 acos(0.8) - 24) = 148.9 mm^2.

    ``form``: ``"mesh"`` (a clean boolean STL), ``"mc"`` (marching cubes of the SDF at ``pitch`` mm, PLY) or
    ``"label"`` (NIfTI at ``voxel`` mm). Burr radius 1 mm, shaft radius 0.8 mm unless ``tool`` says otherwise.
    """
    R, cx, zc = 5.0, 4.0, -4.0
    centres = np.array([[-cx, 0.0], [cx, 0.0]])

    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        z = np.clip(p[:, 2], zc, None)  # vertical capsules from z = zc upwards: the segment's closest point
        lobes = [np.sqrt((p[:, 0] - c[0]) ** 2 + (p[:, 1] - c[1]) ** 2 + (p[:, 2] - z) ** 2) - R for c in centres]
        return np.maximum(np.minimum(*lobes), p[:, 2])  # exact outside and on the surface; a bound deep inside

    def section(z: float) -> Any:
        if z >= 0.0:
            return Polygon()
        r = R if z >= zc else math.sqrt(max(R * R - (z - zc) ** 2, 0.0))
        return unary_union([Point(*c).buffer(r, quad_segs=QUAD) for c in centres]) if r > 0 else Polygon()

    parts = [_capsule(np.array([*c, zc]), np.array([*c, 3.0]), R) for c in centres]
    mesh = _clip(trimesh.boolean.union(parts, engine="manifold"))
    tools = {"burr_radius": 0.001, "shaft_radius": 0.0008, **tool}
    name = f"two_lobes_{form}"
    return _write(folder, name, form, mesh, sdf, section, tools, voxel=voxel, pitch=pitch)


def l_pocket(folder: Path, **tool: float) -> Made:
    """An L-shaped pocket 6 mm deep with vertical walls and a flat floor: arms 16 mm long and 7 mm wide (a clean mesh)."""
    outline = Polygon([(-8, -8), (8, -8), (8, -1), (-1, -1), (-1, 8), (-8, 8)])
    depth = 6.0

    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        d2 = shapely.distance(outline.exterior, shapely.points(p[:, 0], p[:, 1]))
        d2 = np.where(shapely.contains_xy(outline, p[:, 0], p[:, 1]), -d2, d2)
        dz = np.abs(p[:, 2] + depth / 2) - depth / 2
        return np.minimum(np.maximum(d2, dz), 0.0) + np.hypot(np.maximum(d2, 0.0), np.maximum(dz, 0.0))

    def section(z: float) -> Any:
        return outline if -depth < z < 0.0 else Polygon()

    mesh = trimesh.creation.extrude_polygon(outline, depth)
    mesh.apply_translation([0.0, 0.0, -depth])
    return _write(folder, "l_pocket", "mesh", mesh, sdf, section, tool)


def undercut(folder: Path, form: str = "mesh", **tool: float) -> Made:
    """A neck (a vertical cylinder of radius 4 mm, z in [-3, 0]) opening into a spherical chamber of radius 5.5 mm
    centred 6 mm deep: 11 mm across at 6 mm depth under an 8 mm opening (burr 1.5 mm, shaft 0.8 mm)."""
    rn, zn, Rs, zs = 4.0, -3.0, 5.5, -6.0

    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        rho = np.hypot(p[:, 0], p[:, 1])
        dr, dz = rho - rn, np.abs(p[:, 2] - zn / 2) - abs(zn) / 2
        cyl = np.minimum(np.maximum(dr, dz), 0.0) + np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
        sphere = np.sqrt(rho**2 + (p[:, 2] - zs) ** 2) - Rs
        return np.maximum(np.minimum(cyl, sphere), p[:, 2])

    def section(z: float) -> Any:
        r = max(rn if zn < z < 0.0 else 0.0, math.sqrt(max(Rs * Rs - (z - zs) ** 2, 0.0)))
        return Point(0, 0).buffer(r, quad_segs=QUAD) if r > 0 and z < 0 else Polygon()

    neck = trimesh.creation.cylinder(rn, 4.0, sections=128)  # z in [-2, 2]
    neck.apply_translation([0.0, 0.0, -1.0])  # [-3, 1]
    ball = trimesh.creation.icosphere(4, Rs)
    ball.apply_translation([0.0, 0.0, zs])
    mesh = _clip(trimesh.boolean.union([neck, ball], engine="manifold"))
    return _write(folder, "undercut", form, mesh, sdf, section, {"burr_radius": 0.0015, "shaft_radius": 0.0008, **tool})


def nerve_pocket(folder: Path, gap: float = 0.25, margin: float = 0.0004, **tool: float) -> Made:
    """A spherical bowl (radius 8 mm centred 2 mm above the skull: 6 mm deep, opening radius 7.75 mm) over a nerve,
    a tube of radius 0.6 mm along y under the bottom whose closest point is ``gap`` mm from the wall (margin m)."""
    R, zc, rn = 8.0, 2.0, 0.6
    axis_z, half = zc - R - gap - rn, 4.0

    def sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return np.maximum(np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2 + (p[:, 2] - zc) ** 2) - R, p[:, 2])

    def section(z: float) -> Any:
        r2 = R * R - (z - zc) ** 2
        return Point(0, 0).buffer(math.sqrt(r2), quad_segs=QUAD) if z < 0 and r2 > 0 else Polygon()

    def nerve_sdf(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        y = np.clip(p[:, 1], -half, half)
        return np.sqrt(p[:, 0] ** 2 + (p[:, 1] - y) ** 2 + (p[:, 2] - axis_z) ** 2) - rn

    ball = trimesh.creation.icosphere(4, R)
    ball.apply_translation([0.0, 0.0, zc])
    mesh = _clip(ball)
    nerve = _capsule(np.array([0.0, -half, axis_z]), np.array([0.0, half, axis_z]), rn)
    made = _write(folder, "nerve_pocket", "mesh", mesh, sdf, section, tool, critical=[("nerve", nerve, margin, nerve_sdf)])
    return made


def tilted_ellipsoid(folder: Path, voxel: tuple[float, float, float] = (0.3, 0.25, 0.4), **tool: float) -> Made:
    """An ellipsoid of semi-axes (8, 5.5, 7) mm turned 20 degrees about y, centred on the skull's plane: its lower
    half as a NIfTI label map of anisotropic ``voxel`` with the x axis flipped (a negative diagonal in the affine)."""
    turn = trimesh.transformations.rotation_matrix(math.radians(20.0), [0, 1, 0])[:3, :3]
    semi = np.array([8.0, 5.5, 7.0])
    M = turn @ np.diag(semi**-2.0) @ turn.T

    def inside(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return (np.einsum("ni,ij,nj->n", p, M, p) < 1.0) & (p[:, 2] < 0.0)

    def section(z: float) -> Any:
        return _conic_section(M, z) if z < 0 else Polygon()

    ball = trimesh.creation.icosphere(4, 1.0)
    ball.apply_transform(np.diag([*semi, 1.0]))
    ball.apply_transform(np.block([[turn, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    mesh = _clip(ball)
    return _write(
        folder, "tilted_ellipsoid", "label", mesh, None, section, tool, voxel=voxel, flip=(True, False, False), inside=inside
    )


def bowl(folder: Path, shift: float | tuple[float, float, float] = 0.0, *, voxel: float = 0.25, **tool: float) -> Made:
    """A plain half-ellipsoidal bowl 18 x 12 mm across and 8 mm deep as a NIfTI label map at ``voxel`` mm, its grid's
    voxel centres at (k + 1/2 + shift) voxel on each axis (``shift`` in voxels: 0 puts the cap on voxel faces)."""
    semi = np.array([9.0, 6.0, 8.0])

    def inside(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return (((p / semi) ** 2).sum(axis=1) < 1.0) & (p[:, 2] < 0.0)

    def section(z: float) -> Any:
        return _conic_section(np.diag(semi**-2.0), z) if z < 0 else Polygon()

    ball = trimesh.creation.icosphere(4, 1.0)
    ball.apply_transform(np.diag([*semi, 1.0]))
    s = np.broadcast_to(np.asarray(shift, dtype=float), (3,))
    tag = "_".join(f"{v:g}" for v in s)
    return _write(folder, f"bowl_{tag}", "label", _clip(ball), None, section, tool, voxel=voxel, shift=s, inside=inside)


#: The held-out set of the issue (name: maker), each called with a folder.
ALL: dict[str, Callable[..., Made]] = {
    "two_lobes_mesh": lambda f: two_lobes(f, "mesh"),
    "two_lobes_mc": lambda f: two_lobes(f, "mc"),
    "two_lobes_label": lambda f: two_lobes(f, "label"),
    "l_pocket": l_pocket,
    "undercut": undercut,
    "nerve_pocket": nerve_pocket,
    "tilted_ellipsoid": tilted_ellipsoid,
    "bowl": bowl,
}


# ------------------------------------------------------------------ building blocks
def _capsule(a: np.ndarray, b: np.ndarray, radius: float) -> trimesh.Trimesh:
    """A capsule of ``radius`` over the segment a-b (mm), finely tessellated."""
    axis = b - a
    cap = trimesh.creation.capsule(height=float(np.linalg.norm(axis)), radius=radius, count=[48, 48])
    align = trimesh.geometry.align_vectors([0, 0, 1], axis / np.linalg.norm(axis))
    cap.apply_transform(align)
    cap.apply_translation((a + b) / 2)
    return cap


def _clip(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The part of a closed mesh below the skull's plane z = 0 (manifold's boolean with a box)."""
    lo, hi = mesh.bounds
    box = trimesh.creation.box(bounds=[lo - 1.0, [hi[0] + 1.0, hi[1] + 1.0, 0.0]])
    out = trimesh.boolean.intersection([mesh, box], engine="manifold")
    assert out.is_watertight and out.volume > 0
    return out


def _conic_section(M: np.ndarray, z: float, n: int = 4 * QUAD) -> Any:
    """The section at height z of the ellipsoid x^T M x < 1 (centred at 0): an ellipse (shapely polygon)."""
    A, b, C = M[:2, :2], M[:2, 2], M[2, 2]
    centre = -z * np.linalg.solve(A, b)
    k = 1.0 - z * z * (C - b @ np.linalg.solve(A, b))
    if k <= 0:
        return Polygon()
    w, V = np.linalg.eigh(A)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pts = centre + (np.column_stack([np.cos(t), np.sin(t)]) * np.sqrt(k / w)) @ V.T
    return Polygon(pts)


def _placement() -> tuple[np.ndarray, np.ndarray]:
    doc = _preset()
    origin = np.array(doc["cavity"]["origin"], dtype=float)
    R = np.eye(3)
    for axis, angle in doc["cavity"]["rotation"]:
        R = R @ trimesh.transformations.rotation_matrix(angle, {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis])[:3, :3]
    return origin, R


def _preset() -> dict[str, Any]:
    import tomllib

    return tomllib.loads(preset_path("mastoid").read_text())


def _label_grid(mesh: trimesh.Trimesh, voxel: np.ndarray, shift: np.ndarray, flip: tuple[bool, ...]) -> tuple[list, np.ndarray]:
    """Voxel-centre coordinates (mm) on each axis covering the mesh with two voxels to spare, and the image's affine."""
    lo, hi = mesh.bounds
    axes = []
    for k in range(3):
        first = math.floor((lo[k] - 2 * voxel[k]) / voxel[k] - 0.5 - shift[k])
        last = math.ceil((hi[k] + 2 * voxel[k]) / voxel[k] - 0.5 - shift[k])
        c = (np.arange(first, last + 1) + 0.5 + shift[k]) * voxel[k]
        axes.append(c[::-1] if flip[k] else c)
    affine = np.eye(4)
    for k in range(3):
        affine[k, k] = axes[k][1] - axes[k][0]
        affine[k, 3] = axes[k][0]
    return axes, affine


def _write(
    folder: Path,
    name: str,
    form: str,
    mesh: trimesh.Trimesh,
    sdf: Callable[[np.ndarray], np.ndarray] | None,
    section: Callable[[float], Any],
    tool: dict[str, float],
    *,
    voxel: float | tuple[float, float, float] = 0.25,
    pitch: float = 0.3,
    shift: np.ndarray | None = None,
    flip: tuple[bool, bool, bool] = (False, False, False),
    inside: Callable[[np.ndarray], np.ndarray] | None = None,
    critical: list[tuple[str, trimesh.Trimesh, float, Callable[[np.ndarray], np.ndarray]]] | None = None,
) -> Made:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if inside is None:
        assert sdf is not None
        inside = lambda p: sdf(p) < 0.0  # noqa: E731
    cap, vox = 0.0, None
    if form == "mesh":
        path = folder / f"{name}.stl"
        mesh.export(path)
    elif form == "mc":
        assert sdf is not None
        lo, hi = mesh.bounds
        axes = [np.arange(math.floor(lo[k] / pitch) - 1.5, math.ceil(hi[k] / pitch) + 2.0) * pitch for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        values = sdf(grid.reshape(-1, 3)).reshape(grid.shape[:3])
        v, f, _, _ = marching_cubes(values, level=0.0, spacing=(pitch,) * 3)
        written = trimesh.Trimesh(v + [a[0] for a in axes], f, process=True)
        if written.volume < 0:
            written.invert()
        path = folder / f"{name}.ply"
        written.export(path)
    elif form == "label":
        vox_arr = np.broadcast_to(np.asarray(voxel, dtype=float), (3,)).copy()
        axes, affine = _label_grid(mesh, vox_arr, np.zeros(3) if shift is None else shift, flip)
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        labels = inside(grid.reshape(-1, 3)).reshape(grid.shape[:3]).astype(np.uint8)
        path = folder / f"{name}.nii.gz"
        nib.save(nib.Nifti1Image(labels, affine), str(path))
        zs = np.sort(axes[2])
        cap = float(0.5 * (zs[zs < 0].max() + zs[zs >= 0].min()))  # the face between the top voxels and the air
        vox = (float(vox_arr[0]), float(vox_arr[1]), float(vox_arr[2]))
    else:
        raise ValueError(form)
    doc = _preset()
    doc["name"] = name
    kind = "label" if form == "label" else "mesh"
    doc["cavity"] = {**doc["cavity"], "kind": kind, "file": path.name, "units": "mm"}
    doc.pop("critical", None)
    crit = critical or []
    if crit:
        doc["critical"] = []
        for cname, cmesh, margin, _ in crit:
            cpath = folder / f"{name}_{cname}.stl"
            cmesh.export(cpath)
            doc["critical"].append({"name": cname, "file": cpath.name, "margin": margin})
    doc["tool"] = {**doc["tool"], **tool}
    toml = folder / f"{name}.toml"
    toml.write_text(tomli_w.dumps(doc))
    return Made(name, toml, path, kind, inside, section, mesh, sdf, cap, vox, crit, {**TOOL, **tool})
