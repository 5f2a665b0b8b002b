"""Generate the shipped synthetic temporal-bone case of the ``patient`` preset (issue 24, part 6).

A right-ear mastoidectomy, arranged as in a patient and written in the formats a surgical team
has: image coordinates are LPS, mm (as 3D Slicer writes files); the robot's are its base frame, m.

* ``temporal_ct.nrrd``: a temporal-bone CT in Hounsfield units (int16) on an oblique, anisotropic
  grid (0.4 x 0.4 x 0.6 mm, turned a few degrees): air, skin and soft tissue, the skull, the
  mastoid (bone with seeded air cells), the brain, the sigmoid sinus, the facial nerve, the
  chorda tympani, the ear canal, the surgical exposure (the skin flap retracted) and five
  titanium fiducial screws;
* ``patient.seg.nrrd``: its 3D Slicer segmentation on the same grid, two layers (4-D): layer 0
  ``skin`` (the head's solid, label 1), layer 1 ``mastoid`` (the cavity to mill: the shipped
  ``mastoid/cavity.stl`` placed in the image), ``facial_nerve``, ``sigmoid_sinus``,
  ``chorda_tympani`` (labels 1-4);
* ``head_ct.nii.gz`` and ``head.seg.nrrd``: a low-resolution (2 mm) head scan, NIfTI (RAS sform),
  and its one-segment (3-D) ``skin`` segmentation: the obstacle the arm must clear;
* ``fiducials.mrk.json``: the screws' heads as a 3D Slicer markups fiducial list (LPS, mm);
* ``registration.toml``: the task file's ``[registration]`` table: the same points measured at the
  robot (m) = the true image -> robot map + seeded noise of RMS ``FLE``;
* ``truth.json``: the true image -> robot map, the cavity's placement, FLE and seed (for tests);
* ``../patient.toml``: the preset task file.

The true image -> robot map is chosen so that the mastoid segment lands exactly where the
``mastoid`` preset's cavity is at the robot: that preset places ``cavity.stl``'s frame at
``origin + R p``; this case places the same frame in the image at ``T_IC``, so
``T_robot<-image = T_mastoid T_IC^-1``.

Usage: ``python scripts/make_sample_patient.py [OUT_DIR] [--dicom DIR]``. OUT_DIR defaults to the
preset folder ``robosculpt/task/presets/patient``. ``--dicom DIR`` also writes the temporal CT as a
DICOM series (CT Image Storage, one file a slice); the series is not shipped (200 files), it is
made on demand. The output is deterministic (numpy's seeded generator; no clock, no uuid).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sample_patient_io as spio  # noqa: E402
from sample_patient_anatomy import SHIPPED, Anatomy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "robosculpt" / "task" / "presets"
OUT = PRESETS / "patient"
PRESET = PRESETS / "patient.toml"
SEED = SHIPPED.seed
FLE = 0.2  # mm: RMS (3-D) fiducial localisation error of the robot's measurement

# --- anatomy, image frame (LPS, mm)
HEAD_CENTRE = np.array([0.0, 10.0, 20.0])
SKULL_OUT = SHIPPED.skull_out  # semi-axes of the skull's outer table
SKULL_IN = SHIPPED.skull_in  # ... of its inner table (6 mm of bone)
SKIN = SHIPPED.skin_semi  # ... of the skin (6 mm of soft tissue)
MASTOID_RAY = np.array([-1.0, 0.25, -0.35])  # from the head's centre to the opening (right ear, posterior, inferior)
BUMP = 2.0  # mm: the mastoid cortex stands this far out of the skull's ellipsoid at the opening
TWIST = math.radians(8.0)  # the cavity turned about its axis away from "y = anterior"
HU = {
    "air": -1000,
    "soft": 40,
    "brain": 35,
    "skull": 1700,
    "mastoid": 1400,
    "cell": -900,
    "blood": 55,
    "nerve": 45,
    "screw": 3071,
}
CRITICAL_GAP = SHIPPED.gap  # mm between the cavity's wall and each critical structure's surface
BLOCK_CENTRE, BLOCK_SEMI = np.array([2.0, -2.0, -10.0]), np.array([24.0, 22.0, 20.0])  # mastoid bone, cavity frame
EXPOSURE = (18.0, 1.0)  # mm, -: the exposure's radius at the cortex and its widening per mm outwards
CELLS, CELL_RADII = 160, (0.7, 2.0)  # air cells of the mastoid and their radii (mm)
SCREW_RADIUS, SCREW_LIFT = 1.2, 1.0  # mm: the screw head's radius, its centre above the bone
# fiducial screws: (x, y) in the cavity frame's tangent plane (mm), projected onto the skull
SCREWS = ((24.0, 22.0), (-22.0, 24.0), (-30.0, -6.0), (6.0, -34.0), (26.0, -20.0))

# --- grids: (shape, spacing mm, rotation about z then x in degrees, origin LPS mm)
TEMPORAL = SHIPPED.temporal
HEAD = SHIPPED.head


def rot(axis: str, deg: float) -> np.ndarray:
    """The rotation by ``deg`` degrees about x, y or z."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@dataclass(frozen=True)
class Grid:
    """Voxel centres ``origin + D (i, j, k)`` (LPS, mm); ``D``'s columns are the axes' steps."""

    shape: tuple[int, int, int]
    D: np.ndarray
    origin: np.ndarray

    @classmethod
    def make(cls, spec: tuple) -> Grid:
        shape, spacing, (about_z, about_x), origin = spec
        return cls(tuple(shape), rot("z", about_z) @ rot("x", about_x) @ np.diag(spacing), np.array(origin, dtype=float))

    @property
    def affine(self) -> np.ndarray:
        A = np.eye(4)
        A[:3, :3], A[:3, 3] = self.D, self.origin
        return A

    def block(self, lo: np.ndarray, hi: np.ndarray) -> tuple[tuple[slice, ...], np.ndarray]:
        """The index box covering the world box [lo, hi] (clipped to the grid) and its centres (..., 3)."""
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        ijk = np.linalg.solve(self.D, (corners - self.origin).T)
        a = np.clip(np.floor(ijk.min(axis=1)).astype(int), 0, self.shape)
        b = np.clip(np.ceil(ijk.max(axis=1)).astype(int) + 1, 0, self.shape)
        box = tuple(slice(int(i), int(j)) for i, j in zip(a, b, strict=True))
        idx = np.stack(np.meshgrid(*[np.arange(s.start, s.stop) for s in box], indexing="ij"), axis=-1)
        return box, self.origin + idx @ self.D.T


def ellipsoid_level(p: np.ndarray, semi: np.ndarray) -> np.ndarray:
    """sum ((p - centre) / semi)^2: below 1 inside the head's ellipsoid of semi-axes ``semi``."""
    return (((p - HEAD_CENTRE) / semi) ** 2).sum(axis=-1)


def cavity_placement(a: Anatomy = SHIPPED) -> tuple[np.ndarray, np.ndarray]:
    """(R_IC, t_IC): cavity.stl's frame in the image (p_image = t + R p_cavity, mm).

    z: the skull's outward normal where MASTOID_RAY meets it; the opening BUMP mm out of the
    ellipsoid; y: anterior in the tangent plane, turned by the twist about z; x = y cross z (inferior);
    then turned by the anatomy's tilt about its own x and y.
    """
    skull = a.skull_out
    u = MASTOID_RAY / np.linalg.norm(MASTOID_RAY)
    surface = HEAD_CENTRE + u / math.sqrt(((u / skull) ** 2).sum())
    n = (surface - HEAD_CENTRE) / skull**2
    z = n / np.linalg.norm(n)
    anterior = np.array([0.0, -1.0, 0.0])
    y = anterior - (anterior @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    R = np.column_stack([x, y, z]) @ rot("z", math.degrees(TWIST) if a.twist == SHIPPED.twist else a.twist)
    if a.tilt != (0.0, 0.0):
        R = R @ rot("x", a.tilt[0]) @ rot("y", a.tilt[1])
    return R, surface + BUMP * z


def pushed_out(path: np.ndarray, cavity: trimesh.Trimesh, clearance: float, hug: float = 2.0) -> np.ndarray:
    """A centreline (N, 3, cavity frame) laid on the cavity's wall at ``clearance`` where it passes within ``hug`` of
    that, smoothed, and finally moved out wherever it is closer than ``clearance`` (mm)."""
    p = path.copy()
    for reach in (hug, hug, hug, 0.0):
        close, dist, _ = trimesh.proximity.closest_point(cavity, p)
        out = np.where(cavity.contains(p), -1.0, 1.0)[:, None] * (p - close)
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
        near = dist < clearance + reach
        p[near] = close[near] + (clearance + 0.02) * out[near]
        if reach:
            p[1:-1] = (p[:-2] + 2.0 * p[1:-1] + p[2:]) / 4.0
    return p


def onto_wall(path: np.ndarray, cavity: trimesh.Trimesh, clearance: float) -> np.ndarray:
    """A centreline (N, 3, cavity frame, mm) moved rigidly towards the cavity until its nearest point is ``clearance``
    from the wall (unchanged when it is already that close)."""
    close, dist, _ = trimesh.proximity.closest_point(cavity, path)
    k = int(np.argmin(dist))
    if dist[k] <= clearance or cavity.contains(path[k : k + 1])[0]:
        return path
    return path + (close[k] - path[k]) * (1.0 - clearance / dist[k])


def curve(a: np.ndarray, b: np.ndarray, bend: np.ndarray, n: int = 41) -> np.ndarray:
    """A quadratic Bezier from a to b pulled towards ``bend`` (cavity frame, mm)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) ** 2 * a + 2 * s * (1 - s) * bend + s**2 * b


@dataclass(frozen=True)
class Tube:
    """A tube of ``radius`` about a polyline (image frame, mm)."""

    name: str
    path: np.ndarray
    radius: float

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Distance (mm) from points (..., 3) to the centreline."""
        a, b = self.path[:-1], self.path[1:]
        ab = b - a
        q = p[..., None, :] - a
        s = np.clip((q * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
        return np.linalg.norm(q - s[..., None] * ab, axis=-1).min(axis=-1)

    def inside(self, grid: Grid, out: np.ndarray) -> np.ndarray:
        """Mark ``out`` (the grid's shape, bool) where voxel centres are inside; returns ``out``."""
        box, pts = grid.block(self.path.min(0) - self.radius - 1, self.path.max(0) + self.radius + 1)
        out[box] |= self.distance(pts) < self.radius
        return out


@dataclass(frozen=True)
class Case:
    """The case's geometry in the image (LPS, mm)."""

    R_ic: np.ndarray
    t_ic: np.ndarray
    cavity: trimesh.Trimesh  # in the cavity frame (mm)
    tubes: dict[str, Tube]
    ear_canal: Tube
    cells: np.ndarray  # (n, 4): centre (image) and radius
    screws: np.ndarray  # (m, 3): screw heads' centres = the fiducials
    anatomy: Anatomy = SHIPPED

    def to_cavity(self, p: np.ndarray) -> np.ndarray:
        return (p - self.t_ic) @ self.R_ic

    def to_image(self, p: np.ndarray) -> np.ndarray:
        return p @ self.R_ic.T + self.t_ic


def build_case(a: Anatomy = SHIPPED) -> Case:
    """Place the cavity, route the critical structures around it, seed the air cells, set the screws."""
    R, t = cavity_placement(a)
    cavity = trimesh.load(PRESETS / "mastoid" / "cavity.stl", force="mesh")
    if a.scale != (1.0, 1.0):
        cavity = trimesh.Trimesh(cavity.vertices * a.stretch, cavity.faces, process=False)
    img = lambda c: c @ R.T + t  # noqa: E731
    pts = lambda *p: a.scaled(np.array(p))  # noqa: E731 - the shipped routes' control points, stretched with the cavity
    route = curve(pts(-8.0, 7.0, -11.0), pts(16.0, 9.0, -8.0), pts(4.0, 10.0, -13.0))
    if a.nerve_shift != (0.0, 0.0, 0.0):
        route = onto_wall(route + np.array(a.nerve_shift), cavity, a.gap + 0.9)
    nerve_c = pushed_out(route, cavity, a.gap + 0.9)
    branch = nerve_c[27]
    chorda_c = pushed_out(curve(branch, pts(-4.0, 10.5, -4.0), pts(3.0, 10.0, -8.0), 31), cavity, a.gap + 0.5)
    chorda_c[0] = branch
    sinus_c = pushed_out(
        curve(pts(-20.0, -11.0, -9.0), pts(18.0, -10.0, -12.0), pts(0.0, -10.5, -7.0)),
        cavity,
        a.gap + 4.0,
    )
    tubes = {
        "facial_nerve": Tube("facial_nerve", img(nerve_c), 0.9),
        "chorda_tympani": Tube("chorda_tympani", img(chorda_c), 0.5),
        "sigmoid_sinus": Tube("sigmoid_sinus", img(sinus_c), 4.0),
    }
    canal = Tube("ear_canal", img(a.scaled(np.array([[-6.0, 21.0, 14.0], [-5.0, 21.0, -22.0]]))), 3.5)
    case = Case(R, t, cavity, tubes, canal, np.zeros((0, 4)), np.zeros((0, 3)), a)
    return Case(R, t, cavity, tubes, canal, air_cells(case), screw_heads(case), a)


def air_cells(case: Case) -> np.ndarray:
    """Seeded air cells in the mastoid bone, clear of the cortex, the canal and the critical structures."""
    a = case.anatomy
    rng = np.random.default_rng(a.seed)
    centre, semi = a.scaled(BLOCK_CENTRE), a.scaled(BLOCK_SEMI)
    radii = CELL_RADII if a.cell_scale == 1.0 else tuple(r * a.cell_scale for r in CELL_RADII)
    floor = -22.0 if a.scale == (1.0, 1.0) else -22.0 * a.scale[1]
    cells: list[np.ndarray] = []
    while len(cells) < CELLS:
        c = centre + semi * rng.uniform(-1.0, 1.0, 3)
        r = rng.uniform(*radii)
        if (((c - centre) / semi) ** 2).sum() > 0.7 or not floor < c[2] < -(1.5 + r):
            continue
        p = case.to_image(c)
        clear = [tube.distance(p[None])[0] - tube.radius > r + 1.0 for tube in (*case.tubes.values(), case.ear_canal)]
        if all(clear) and ellipsoid_level(p[None], a.skull_in)[0] > 1.0:
            cells.append(np.append(p, r))
    return np.array(cells)


def screw_heads(case: Case) -> np.ndarray:
    """The screws' head centres: SCREWS in the cavity's tangent plane, dropped along -z onto the skull, lifted."""
    heads, skull = [], case.anatomy.skull_out
    for x, y in SCREWS:
        a, z = case.to_image(np.array([x, y, 0.0])), -case.R_ic[:, 2]
        lo, hi = 0.0, 40.0  # bisection: ellipsoid_level(a + s z) = 1
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ellipsoid_level((a + mid * z)[None], skull)[0] > 1.0 else (lo, mid)
        p = a + lo * z
        n = (p - HEAD_CENTRE) / skull**2
        heads.append(p + SCREW_LIFT * n / np.linalg.norm(n))
    return np.round(np.array(heads), 3)  # as written (1 um): the files and the measurement agree exactly


def tissues(case: Case, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """The CT (HU, int16) on ``grid`` and the head's solid (bool): later tissues overwrite earlier ones."""
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in grid.shape], indexing="ij"), axis=-1)
    p = grid.origin + idx @ grid.D.T
    a = case.anatomy
    c = case.to_cavity(p)
    block = ((((c - a.scaled(BLOCK_CENTRE)) / a.scaled(BLOCK_SEMI)) ** 2).sum(-1) < 1.0) & (c[..., 2] <= 0.0)
    hu = np.full(grid.shape, HU["air"], dtype=np.int16)
    hu[ellipsoid_level(p, a.skin_semi) < 1.0] = HU["soft"]
    brain = ellipsoid_level(p, a.skull_in) < 1.0
    hu[brain] = HU["brain"]
    hu[(ellipsoid_level(p, a.skull_out) < 1.0) & ~brain] = HU["skull"]
    hu[block] = HU["mastoid"]
    for x, y, z, r in case.cells:
        box, q = grid.block(np.array([x, y, z]) - r, np.array([x, y, z]) + r)
        hu[box][np.linalg.norm(q - [x, y, z], axis=-1) < r] = HU["cell"]
    for name, value in (("sigmoid_sinus", "blood"), ("facial_nerve", "nerve"), ("chorda_tympani", "nerve")):
        hu[case.tubes[name].inside(grid, np.zeros(grid.shape, bool))] = HU[value]
    hu[case.ear_canal.inside(grid, np.zeros(grid.shape, bool))] = HU["air"]
    rho = np.linalg.norm(c[..., :2], axis=-1)
    radius = EXPOSURE[0] if a.scale == (1.0, 1.0) else EXPOSURE[0] * a.scale[0]
    hu[(c[..., 2] > 0.0) & (rho < radius + EXPOSURE[1] * c[..., 2])] = HU["air"]  # the flap retracted
    for s in case.screws:
        box, q = grid.block(s - SCREW_RADIUS, s + SCREW_RADIUS)
        hu[box][np.linalg.norm(q - s, axis=-1) < SCREW_RADIUS] = HU["screw"]
    return hu, hu > -500


def cavity_mask(case: Case, grid: Grid) -> np.ndarray:
    """Voxel centres inside cavity.stl placed in the image (bool, the grid's shape)."""
    corners = case.to_image(np.array(np.meshgrid(*case.cavity.bounds.T, indexing="ij")).reshape(3, -1).T)
    box, pts = grid.block(corners.min(0), corners.max(0))
    mask = np.zeros(grid.shape, bool)
    mask[box] = case.cavity.contains(case.to_cavity(pts).reshape(-1, 3)).reshape(pts.shape[:-1])
    return mask


def robot_map(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The true image -> robot map (R, o): p_robot (m) = o + R p_image (mm) 1e-3, from the mastoid preset's placement."""
    cav = tomllib.loads((PRESETS / "mastoid.toml").read_text())["cavity"]
    R_m = np.eye(3)
    for axis, angle in cav["rotation"]:
        R_m = R_m @ rot(axis, math.degrees(angle))
    R = R_m @ case.R_ic.T
    o = np.asarray(cav["origin"]) - R @ case.t_ic * 1e-3
    a = case.anatomy
    if a.holder_turn == (0.0, 0.0, 0.0) and a.holder_shift == (0.0, 0.0, 0.0):
        return R, o
    # the head's pose in its holder: turned about the cavity's opening at the robot, then shifted
    turn = rot("z", a.holder_turn[2]) @ rot("y", a.holder_turn[1]) @ rot("x", a.holder_turn[0])
    pivot = o + R @ case.t_ic * 1e-3
    return turn @ R, pivot + np.array(a.holder_shift) * 1e-3 + turn @ (o - pivot)


def measured(case: Case, R: np.ndarray, o: np.ndarray) -> np.ndarray:
    """The screws measured at the robot (m): the true map plus isotropic noise of RMS FLE (3-D)."""
    rng = np.random.default_rng(case.anatomy.seed + 1)
    noise = rng.normal(0.0, FLE / math.sqrt(3.0), case.screws.shape)
    return o + (case.screws + noise) @ R.T * 1e-3


@dataclass(frozen=True)
class Written:
    """What :func:`write_case` wrote, for the task file beside it."""

    case: Case
    registration: str  # the [registration] table
    access: np.ndarray  # the cortex's outward normal (image, LPS)
    mastoid_mm3: float  # the mastoid segment's volume


def write_case(out: Path, a: Anatomy = SHIPPED, *, cts: bool = True, dicom: Path | None = None) -> Written:
    """The case of anatomy ``a`` in ``out``: the segmentations, fiducials, registration and truth (and, with
    ``cts``, the CT volumes they segment; with ``dicom``, the temporal CT as a DICOM series)."""
    out.mkdir(parents=True, exist_ok=True)
    case = build_case(a)
    temporal, head = Grid.make(a.temporal), Grid.make(a.head)
    ct, solid = tissues(case, temporal)
    labels = {"mastoid": cavity_mask(case, temporal)}
    for name in ("facial_nerve", "sigmoid_sinus", "chorda_tympani"):
        labels[name] = case.tubes[name].inside(temporal, np.zeros(temporal.shape, bool))
    labels["chorda_tympani"] &= ~labels["facial_nerve"]  # it branches off the nerve: one segment a voxel in a layer
    head_ct, head_solid = tissues(case, head)
    if cts:
        spio.write_ct_nrrd(out / "temporal_ct.nrrd", ct, temporal.affine)
    spio.write_seg_nrrd(out / "patient.seg.nrrd", [{"skin": solid}, labels], temporal.affine)
    if cts:
        spio.write_ct_nifti(out / "head_ct.nii.gz", head_ct, head.affine)
    spio.write_seg_nrrd(out / "head.seg.nrrd", [{"skin": head_solid}], head.affine)
    R, o = robot_map(case)
    robot = measured(case, R, o)
    spio.write_markups(out / "fiducials.mrk.json", case.screws)
    table = spio.registration_table(case.screws, robot, FLE * 1e-3)
    (out / "registration.toml").write_text(table)
    spio.write_truth(out / "truth.json", R, o, case, FLE, a.seed)
    if dicom is not None:
        spio.write_dicom_series(dicom, ct, temporal.affine)
    vox = abs(np.linalg.det(temporal.D))
    return Written(case, table, case.R_ic[:, 2], float(labels["mastoid"].sum() * vox))


def main(out: Path, dicom: Path | None = None) -> None:
    written = write_case(out, SHIPPED, dicom=dicom)
    case = written.case
    if out == OUT:  # the preset beside the shipped case
        PRESET.write_text(spio.preset_text(written.registration, written.access, pending=PRESET.suffix == ".pending"))
    print(f"temporal CT {TEMPORAL[0]}, mastoid {written.mastoid_mm3:.0f} mm^3 (cavity.stl {case.cavity.volume:.0f})")
    print(
        f"cells {len(case.cells)}, screws {len(case.screws)}; wrote {out}"
        + (f" and the DICOM series in {dicom}" if dicom else "")
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=OUT)
    ap.add_argument("--dicom", type=Path, default=None, help="also write the temporal CT as a DICOM series into this folder")
    a = ap.parse_args()
    main(a.out, a.dicom)
