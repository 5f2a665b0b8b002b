"""Task files and presets → sampled desired trajectories (chapter 4, section 4.2).

A task file is TOML with the tables ``[cone]``, ``[path]``, ``[orientation]``
and optionally ``[ik]`` (read by :mod:`robosculpt.ik`) and ``[patient]``
(read by :mod:`robosculpt.collisions`)::

    [cone]
    origin = [-0.15, 0.0, 0.15]                                        # o_s, m
    rotation = [["y", 1.2217304763960306], ["z", 1.5707963267948966]]  # R_s = Ry(a) Rz(b); or a 3x3 matrix
    section_radius = 0.020
    opening_radius = 0.030
    section_depth = 0.020
    clearance_margin = 0.005
    height = 0.060
    [path]
    kind = "side_to_side"     # up_and_down | spiral | raster
    turns = 10                # side_to_side, up_and_down
    duration = 60.0           # s
    rate = 800.0              # Hz; samples = duration * rate + 1
    # spiral: radial_step (m), angular_step (rad); raster: layers, step (m)
    [orientation]
    approach = "geometric"    # or a number (rad)
    inclination = "tanh"      # or a number (rad)
    nominal_inclination = 0.5235987755982988
    self_rotation = "minus_approach"  # or a number (rad)

:meth:`TaskSpec.sample` gives a :class:`Task` of arrays; :meth:`TaskSpec.evaluate`
gives the continuous-time desired state at any times (for the accurate
integrator). Desired velocities: ``v`` is analytic; ``w`` is the forward
difference (5.26) and ``q7dot`` the forward difference of q7_d, the last
sample repeating the one before (CONVENTIONS.md), so the thesis integrator
keeps the prismatic error exactly zero; ``w_exact`` and ``q7dot_exact`` are
the analytic rates.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ._validate import check_keys, finite_number
from .cavity import Cone
from .clearance import edge_clearance, prismatic_setpoint, prismatic_setpoint_rate
from .errors import InfeasibleTask, InvalidInput
from .orientation import Angles, OrientationLaw
from .paths import Path as SectionPath
from .paths import Raster, SideToSide, Spiral, UpAndDown
from .rotations import rotation_from_spec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["TaskSpec", "Task", "DesiredState", "load_task", "preset_names", "preset_path", "DEFAULT_STROKE"]

#: Prismatic stroke (m) assumed when no robot is given: 0..0.080 (CONVENTIONS.md, (6.4)).
DEFAULT_STROKE = (0.0, 0.080)

PATH_KINDS = ("side_to_side", "up_and_down", "spiral", "raster")
_CONE_KEYS = {"origin", "rotation", "section_radius", "opening_radius", "section_depth", "clearance_margin", "height"}
_PATH_KEYS = {"kind", "turns", "duration", "rate", "radial_step", "angular_step", "layers", "step"}
_ORI_KEYS = {"approach", "inclination", "nominal_inclination", "self_rotation"}
IK_KEYS = {"gain_position", "gain_orientation", "gain_prismatic", "integrator", "initial_guess"}
_TOP_KEYS = {"name", "cone", "path", "orientation", "ik", "patient"}


def presets_dir() -> Path:
    return Path(__file__).resolve().parent / "presets"


def preset_names() -> list[str]:
    """Names of the shipped task presets (``task1``, ``task2``, ...)."""
    return sorted(p.stem for p in presets_dir().glob("*.toml") if not p.stem.startswith("manip"))


def preset_path(name_or_file: str | os.PathLike) -> Path:
    """Resolve FILE_OR_PRESET: an existing file, else a preset name."""
    p = Path(name_or_file)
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


@dataclass(frozen=True)
class DesiredState:
    """Continuous-time desired task at times t (N,): the inputs of (5.38).

    Attributes:
        t: times (s); p: positions (N,3) m; R: rotations (N,3,3); v: dp/dt (N,3) m/s;
        w: exact angular velocity (N,3) rad/s; q7: prismatic set-point (N,) m;
        q7dot: its exact rate (N,) m/s; angles: theta, phi, alpha and rates.
    """

    t: np.ndarray
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    q7: np.ndarray
    q7dot: np.ndarray
    angles: Angles
    p_section: np.ndarray


@dataclass(frozen=True)
class Task:
    """A sampled task (section 4.2): arrays over N = duration * rate + 1 samples.

    Array names match the ``robosculpt task`` output file.
    """

    spec: TaskSpec
    t: np.ndarray
    p: np.ndarray
    R: np.ndarray
    v: np.ndarray
    w: np.ndarray
    q7: np.ndarray
    q7dot: np.ndarray
    w_exact: np.ndarray
    q7dot_exact: np.ndarray
    edge_clearance: np.ndarray
    crossing_depth: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    alpha: np.ndarray

    @property
    def n(self) -> int:
        return self.t.shape[0]

    @property
    def dt(self) -> float:
        return 1.0 / self.spec.rate

    @property
    def cone(self) -> Cone:
        return self.spec.cone

    def arrays(self) -> dict[str, np.ndarray]:
        """The named arrays written by ``robosculpt task``."""
        names = (
            "t",
            "p",
            "R",
            "v",
            "w",
            "q7",
            "q7dot",
            "edge_clearance",
            "crossing_depth",
            "w_exact",
            "q7dot_exact",
            "theta",
            "phi",
            "alpha",
        )
        out = {k: getattr(self, k) for k in names}
        out["task_name"] = np.array(self.spec.name)
        out.update(self.cone.arrays())
        return out

    def summary(self) -> dict[str, float]:
        return {
            "samples": self.n,
            "duration_s": float(self.t[-1]),
            "rate_hz": self.spec.rate,
            "min_edge_clearance_m": float(self.edge_clearance.min()),
            "min_crossing_depth_m": float(self.crossing_depth.min()),
            "q7_min_m": float(self.q7.min()),
            "q7_max_m": float(self.q7.max()),
            "sphere_radius_m": self.spec.cone.sphere_radius,
        }


def _orientation_value(table: dict, key: str, word: str, default):
    v = table.get(key, default)
    if isinstance(v, str):
        return v
    return finite_number(v, f"orientation.{key}")


@dataclass(frozen=True)
class TaskSpec:
    """A task as specified in chapter 4: cavity, path, orientation law, sampling.

    Attributes:
        cone: The cavity.
        path: Position path on the section (:mod:`robosculpt.paths`).
        orientation: The orientation law.
        rate: Sampling rate (Hz).
        stroke: Allowed q7_d range (m).
        name: For titles and messages.
        ik: The raw ``[ik]`` table, validated by :mod:`robosculpt.ik`.
        patient: The raw ``[patient]`` table, validated by :mod:`robosculpt.collisions`.
    """

    cone: Cone
    path: SectionPath
    orientation: OrientationLaw
    rate: float
    stroke: tuple[float, float] = DEFAULT_STROKE
    name: str = "task"
    ik: dict = field(default_factory=dict)
    patient: dict = field(default_factory=dict)
    check: bool = True

    @property
    def duration(self) -> float:
        return self.path.duration

    @property
    def samples(self) -> int:
        return int(round(self.duration * self.rate)) + 1

    # ----------------------------------------------------------------- I/O
    @classmethod
    def from_dict(cls, doc: dict, name: str = "task") -> TaskSpec:
        """Build from a parsed task TOML document; every key is checked."""
        check_keys(doc, _TOP_KEYS, "")
        for key in ("cone", "path"):
            if key not in doc or not isinstance(doc[key], dict):
                raise InvalidInput("missing table", field=f"[{key}]")
        c = doc["cone"]
        check_keys(c, _CONE_KEYS, "cone")
        for key in ("origin", "rotation"):
            if key not in c:
                raise InvalidInput("missing key", field=f"cone.{key}")
        kwargs = {k: finite_number(c[k], f"cone.{k}") for k in _CONE_KEYS - {"origin", "rotation"} if k in c}
        cone = Cone(origin=c["origin"], rotation=rotation_from_spec(c["rotation"], "cone.rotation"), **kwargs)

        p = doc["path"]
        check_keys(p, _PATH_KEYS, "path")
        kind = p.get("kind", "side_to_side")
        if kind not in PATH_KINDS:
            raise InvalidInput("unknown path kind", field="path.kind", value=kind, expected=" | ".join(PATH_KINDS))
        for key in ("duration", "rate"):
            if key not in p:
                raise InvalidInput("missing key", field=f"path.{key}")
        duration = finite_number(p["duration"], "path.duration", positive=True)
        rate = finite_number(p["rate"], "path.rate", positive=True)
        steps = duration * rate
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise InvalidInput(
                "duration * rate must be a whole number of steps",
                field="path.rate",
                value=rate,
                expected=f"a rate making duration*rate an integer (got {steps})",
            )
        r = cone.section_radius
        allowed = {
            "side_to_side": {"turns"},
            "up_and_down": {"turns"},
            "spiral": {"radial_step", "angular_step"},
            "raster": {"layers", "step"},
        }[kind]
        extra = sorted((set(p) - {"kind", "duration", "rate"}) - allowed)
        if extra:
            raise InvalidInput(f"not a parameter of a {kind} path", field=f"path.{extra[0]}", expected=", ".join(sorted(allowed)))
        if kind in ("side_to_side", "up_and_down"):
            turns = p.get("turns", 10)
            if isinstance(turns, float) and turns.is_integer():
                turns = int(turns)
            path = (SideToSide if kind == "side_to_side" else UpAndDown)(r, turns, duration)
        elif kind == "spiral":
            path = Spiral(
                r,
                duration,
                finite_number(p.get("radial_step", 4e-6), "path.radial_step"),
                finite_number(p.get("angular_step", 0.01), "path.angular_step"),
            )
        else:
            layers = p.get("layers", 5)
            path = Raster(r, layers, duration, finite_number(p.get("step", 0.001), "path.step"))

        o = doc.get("orientation", {})
        if not isinstance(o, dict):
            raise InvalidInput("must be a table", field="[orientation]")
        check_keys(o, _ORI_KEYS, "orientation")
        law = OrientationLaw(
            approach=_orientation_value(o, "approach", "geometric", "geometric"),
            inclination=_orientation_value(o, "inclination", "tanh", "tanh"),
            nominal_inclination=finite_number(o.get("nominal_inclination", math.pi / 6), "orientation.nominal_inclination"),
            self_rotation=_orientation_value(o, "self_rotation", "minus_approach", "minus_approach"),
        )
        ik = doc.get("ik", {})
        if not isinstance(ik, dict):
            raise InvalidInput("must be a table", field="[ik]")
        check_keys(ik, IK_KEYS, "ik")
        patient = doc.get("patient", {})
        if not isinstance(patient, dict):
            raise InvalidInput("must be a table", field="[patient]")
        return cls(cone, path, law, rate, name=str(doc.get("name", name)), ik=dict(ik), patient=dict(patient))

    @classmethod
    def load(cls, file_or_preset: str | os.PathLike) -> TaskSpec:
        """Load a task TOML file or a preset name (``task1``, ``task2``)."""
        path = preset_path(file_or_preset)
        try:
            with path.open("rb") as fh:
                doc = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInput(f"not valid TOML: {exc}", field=str(path)) from exc
        return cls.from_dict(doc, name=path.stem)

    def with_cone(self, **changes) -> TaskSpec:
        """A copy with cone fields replaced (placement studies)."""
        return replace(self, cone=replace(self.cone, **changes))

    # ---------------------------------------------------------- evaluation
    def evaluate(self, t) -> DesiredState:
        """The continuous-time desired task at times ``t`` (s), vectorised."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        cone = self.cone
        p_s = self.path.position(t)
        v_s = self.path.velocity(t)
        ang = self.orientation.angles(p_s, v_s, cone.section_radius)
        R = self.orientation.rotations(cone.rotation, ang)
        w = self.orientation.angular_velocity(cone.rotation, ang)
        p = cone.to_world(p_s)
        v = v_s @ cone.rotation.T
        z = R[:, :, 2]
        q7, _ = prismatic_setpoint(cone, p, z)
        q7dot = prismatic_setpoint_rate(cone, p, v, z, w)
        return DesiredState(t, p, R, v, w, q7, q7dot, ang, p_s)

    def sample(self, check: bool | None = None) -> Task:
        """Sample the task at ``rate``; raise :class:`InfeasibleTask` unless every sample is feasible."""
        n = self.samples
        t = np.arange(n) / self.rate
        s = self.evaluate(t)
        ec = edge_clearance(self.cone, s.p, s.R[:, :, 2])
        _, disc = prismatic_setpoint(self.cone, s.p, s.R[:, :, 2])
        if self.check if check is None else check:
            self._check_feasible(t, ec, disc, s.q7)
        w_fd = forward_difference_omega(s.R, 1.0 / self.rate)
        q7dot_fd = forward_difference(s.q7, 1.0 / self.rate)
        return Task(
            spec=self,
            t=t,
            p=s.p,
            R=s.R,
            v=s.v,
            w=w_fd,
            q7=s.q7,
            q7dot=q7dot_fd,
            w_exact=s.w,
            q7dot_exact=s.q7dot,
            edge_clearance=ec.clearance,
            crossing_depth=ec.crossing_depth,
            theta=s.angles.theta,
            phi=s.angles.phi,
            alpha=s.angles.alpha,
        )

    def _check_feasible(self, t, ec, disc, q7) -> None:
        lo, hi = self.stroke
        checks = [
            (
                "tool axis parallel to the opening plane (matrix of (4.11) singular)",
                np.abs(ec.axis_normal) <= 1e-9,
                np.abs(ec.axis_normal),
                "|z_d . z_s|",
                "> 0",
            ),
            (
                "tool axis does not cross the opening towards the outside (k_cl <= 0)",
                ec.crossing_depth <= 0,
                ec.crossing_depth,
                "k_cl",
                "> 0 m",
            ),
            (
                "tool axis crosses the opening plane outside the opening (d_cl <= 0)",
                ec.clearance <= 0,
                ec.clearance,
                "d_cl",
                "> 0 m",
            ),
            (
                "no prismatic set-point keeps frame 6 on the clearance sphere (negative discriminant in (4.20))",
                disc < 0,
                disc,
                "discriminant",
                ">= 0 m^2",
            ),
            ("prismatic set-point q7_d outside the stroke", (q7 < lo) | (q7 > hi), q7, "q7_d", f"in [{lo}, {hi}] m"),
        ]
        for message, bad, values, what, expected in checks:
            if np.any(bad):
                idx = np.flatnonzero(bad)
                worst = idx[np.argmin(values[idx])] if what != "q7_d" else idx[np.argmax(np.abs(values[idx] - 0.5 * (lo + hi)))]
                times = ", ".join(f"{t[i]:.4g}" for i in idx[:5]) + (" ..." if idx.size > 5 else "")
                raise InfeasibleTask(
                    f"{message} at {idx.size} of {t.size} samples (t = {times} s; worst {what} = "
                    f"{values[worst]:.4g} at t = {t[worst]:.4g} s, expected {expected})",
                    field=self.name,
                    time=float(t[idx[0]]),
                    index=int(idx[0]),
                )


def forward_difference_omega(R: np.ndarray, dt: float) -> np.ndarray:
    """omega_d by (5.26): 1/(2 dt) sum over columns of c_k x c_{k+1}; last sample repeats the one before."""
    w = np.empty((R.shape[0], 3))
    if R.shape[0] == 1:
        w[:] = 0.0
        return w
    w[:-1] = np.cross(R[:-1], R[1:], axis=-2).sum(axis=-1) / (2.0 * dt)
    w[-1] = w[-2]
    return w


def forward_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """(x[k+1] - x[k]) / dt, the last sample repeating the one before (CONVENTIONS.md)."""
    out = np.empty_like(x)
    if x.shape[0] == 1:
        out[:] = 0.0
        return out
    out[:-1] = (x[1:] - x[:-1]) / dt
    out[-1] = out[-2]
    return out


def load_task(file_or_preset: str | os.PathLike, **overrides) -> Task:
    """Load and sample a task file or preset in one call."""
    spec = TaskSpec.load(file_or_preset)
    if overrides:
        spec = replace(spec, **overrides)
    return spec.sample()
