"""A layered milling task of a mesh cavity, sampled like the thesis's tasks (issue 14).

:class:`MeshTaskSpec` has the interface of :class:`~robosculpt.task.cone.spec.TaskSpec` that the IK, the
analyses and the views use (``evaluate``, ``sample``, ``rate``, ``cone``, ``ik``, ``patient``...), so
that ``ik``, ``collisions``, ``view`` and ``report`` take either. Per sample:

* p_d: the burr's centre on the timed layered path (:mod:`~robosculpt.task.mesh.layers`, :mod:`~robosculpt.task.mesh.timing`);
* R_d: the searched tool axis (:mod:`~robosculpt.task.mesh.axis_search`), self-rotation by (4.8);
* q7_d: frame 6 on the clearance sphere (4.20) of the current layer: centred on the layer's burr
  region's centroid, radius the farthest opening-rim point from it plus c_cl (4.21 generalised),
  blended by the quintic smoothstep over the move from one layer to the next;
* edge clearance (4.15 generalised): the signed distance, in the opening plane, from where the tool
  axis crosses it to the rim (+ inside the opening);
* shaft clearance: the shaft capsule's signed distance to the bone; critical clearance: the burr's
  and the shaft's distance to each critical structure less its margin.

Rates (omega_d, q7dot_d, the angles') are central differences of the splines with step
:data:`RATE_STEP`, exact to O(h^2).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ... import schema
from ...errors import InvalidInput
from ...model.rotations import minimal_rotations, rot_x
from ..arrays import Angles, DesiredState, Task, forward_difference, forward_difference_omega, raise_violation
from ..cone.cavity import Cone
from ..cone.clearance import sphere_setpoint
from ..cone.paths import smoothstep
from .axis_search import AxisProfile, AxisSearch, search_axes, shaft_clearances
from .cavity import MeshCavity, rim_clearance
from .distance_field import CavityFields, cavity_fields, field_grid
from .exact import ExactClearance
from .layers import Toolpath, check_plan_size, plan_layers
from .plan_cache import cached_of_plan, cached_plan
from .reach import reach_of
from .rim import rim_band
from .timing import Engagement, TimedPath, time_path
from .tool import Tool

if TYPE_CHECKING:
    from ...model.robot import Robot

__all__ = ["MeshTaskSpec", "LayerPlan", "RATE_STEP"]

#: Step (s) of the central differences of the rates.
RATE_STEP = 1e-4
#: Distance fields' voxel (m) and how far they reach beyond the cavity (m).
FIELD_PITCH = 2e-4
FIELD_MARGIN = 3e-3
#: Highest sampling rate (Hz) of a mesh task (the shipped one samples at 200 Hz); the samples are bounded too.
MAX_RATE = 1e5
#: Most samples of a mesh task (as of a section task, :data:`robosculpt.task.cone.spec.MAX_SAMPLES`).
MAX_SAMPLES = 2_000_000


@dataclass(frozen=True, eq=False)
class LayerPlan:
    """What does not depend on the rate: the toolpath and the distance fields."""

    toolpath: Toolpath
    fields: CavityFields
    sphere_centres: np.ndarray  # (L, 3) world
    sphere_radii: np.ndarray  # (L,)


@dataclass(frozen=True, eq=False)
class MeshTaskSpec:
    """A mesh cavity milled layer by layer (module docstring). Lengths m, times s, angles rad."""

    cavity: MeshCavity
    tool: Tool
    pattern: str
    rate: float
    search: AxisSearch = field(default_factory=AxisSearch)
    corner_radius: float = 1.5e-4
    stroke: tuple[float, float] = (0.0, 0.080)
    name: str = "task"
    ik: dict[str, Any] = field(default_factory=dict)
    patient: dict[str, Any] = field(default_factory=dict)
    check: bool = True
    plan: LayerPlan | None = None
    engagement: Engagement | None = None  # the burr's engaged area along the path: the adaptive feed's (issue 23)

    def __post_init__(self) -> None:
        """The work and the memory bounded before anything is planned or allocated (docs/FORMATS.md, "Bounds")."""
        if self.rate > MAX_RATE:
            raise InvalidInput("too high", field="path.rate", value=self.rate, expected=f"at most {MAX_RATE:g} Hz")
        if self.plan is None:
            field_grid(self.cavity, pitch=FIELD_PITCH, margin=FIELD_MARGIN)
            check_plan_size(self.cavity, self.tool)

    # ------------------------------------------------------------------ planning
    @functools.cached_property
    def layer_plan(self) -> LayerPlan:
        """The plan given, or the one of this cavity, tool, pattern, corner radius and search: made once per process
        (:mod:`~robosculpt.task.mesh.plan_cache`, the same bits as :meth:`make_plan`'s)."""
        if self.plan is not None:
            return self.plan
        return cached_plan((self.cavity, self.tool, self.pattern, self.corner_radius, self.search), self.make_plan)

    def make_plan(self) -> LayerPlan:
        """The toolpath, the distance fields and the layers' clearance spheres, planned (no cache)."""
        fields = cavity_fields(self.cavity, pitch=FIELD_PITCH, margin=FIELD_MARGIN)
        reach = reach_of(self.cavity, fields, self.tool, self.search)
        exact = ExactClearance(self.cavity, fields)
        toolpath = plan_layers(self.cavity, self.tool, self.pattern, self.corner_radius / 3, exact, reach)
        centres = self.cavity.to_world(toolpath.centroids)
        rim = self.cavity.to_world(self.cavity.rim_points_local())
        radii = np.array([np.linalg.norm(rim - c, axis=1).max() for c in centres]) + self.cavity.clearance_margin
        return LayerPlan(toolpath, fields, centres, radii)

    @functools.cached_property
    def timed(self) -> TimedPath:
        tp = self.layer_plan.toolpath
        return time_path(
            tp.points,
            tp.layer,
            feed_rate=self.tool.feed_rate,
            accel_limit=self.tool.accel_limit,
            corner_radius=self.corner_radius,
            rate=self.rate,
            max_engagement=self.tool.max_engagement,
            engagement=self.engagement,
        )

    def with_engagement(self, engagement: Engagement | None) -> MeshTaskSpec:
        """The same task timed by the adaptive feed of ``[tool] max_engagement`` over ``engagement`` (issue 23); None:
        by the fixed feed."""
        return replace(self, engagement=engagement, plan=self.layer_plan)

    @functools.cached_property
    def axes(self) -> AxisProfile:
        """The searched tool axes (local: a moved cavity keeps them), made once per plan, tool, rate and search."""
        plan = self.layer_plan
        return cached_of_plan(
            (plan.toolpath, plan.fields),
            (self.tool, self.rate, self.corner_radius, self.search, self.engagement),
            lambda: search_axes(plan.fields, self.tool, self.timed.position, self.duration, self.search),
        )

    @functools.cached_property
    def _links(self) -> tuple[np.ndarray, np.ndarray]:
        """Start and end times of the moves into layers 2, 3, ... (nodes labelled -layer)."""
        t_nodes = self.timed.node_t
        label = self.timed.node_label
        starts, ends = [], []
        for k in range(2, len(self.layer_plan.toolpath.heights) + 1):
            idx = np.flatnonzero(label == -k)
            if idx.size:
                starts.append(t_nodes[idx[0]])
                ends.append(t_nodes[min(idx[-1] + 1, len(t_nodes) - 1)])
            else:
                first = np.flatnonzero(label == k)[0]
                starts.append(t_nodes[first])
                ends.append(t_nodes[first])
        return np.array(starts), np.array(ends)

    # ------------------------------------------------------------------ the TaskSpec interface
    @property
    def duration(self) -> float:
        return float(self.timed.duration)

    @property
    def samples(self) -> int:
        n = int(round(self.duration * self.rate)) + 1
        if n > MAX_SAMPLES:
            raise InvalidInput(
                f"too many samples ({n} over the toolpath's {self.duration:.4g} s)",
                field="path.rate",
                value=self.rate,
                expected=f"at most {MAX_SAMPLES} samples: a rate of at most {(MAX_SAMPLES - 1) / self.duration:.4g} Hz",
            )
        return n

    @functools.cached_property
    def cone(self) -> Cone:
        """The cone sharing the access frame, down to the deepest layer (for the head and the scene's frame)."""
        tp = self.layer_plan.toolpath
        deepest = tp.regions[-1]
        return self.cavity.frame_cone(float(-tp.heights[-1]), float(np.sqrt(deepest.area / np.pi)))

    def with_rate(self, rate: float) -> MeshTaskSpec:
        from ..._validate import finite_number

        return replace(self, rate=finite_number(rate, "rate", positive=True), plan=self._plan_if_made())

    def with_ik(self, ik: dict[str, Any]) -> MeshTaskSpec:
        """The same task with another ``[ik]`` table."""
        return replace(self, ik=dict(ik), plan=self._plan_if_made())

    def _plan_if_made(self) -> LayerPlan | None:
        """The plan when it is made (a copy then shares it), else None: a copy with another rate or [ik] plans the
        same when asked, and checking a task's settings (a study's cohort) does not plan it."""
        made: LayerPlan | None = self.__dict__.get("layer_plan", self.plan)
        return made

    def with_cone(self, **changes: Any) -> MeshTaskSpec:
        """The cavity moved rigidly so that its frame cone's o_s and R_s become ``origin`` and ``rotation``, and/or
        with another c_cl (``clearance_margin``): placement studies. The plan moves with it (the toolpath and
        the distance fields are in the access frame)."""
        from ..._validate import finite_vector
        from ...model.rotations import check_rotation

        extra = sorted(set(changes) - {"origin", "rotation", "clearance_margin"})
        if extra:
            raise InvalidInput(
                "a mesh cavity's shape is its file", field=f"cone.{extra[0]}", expected="origin, rotation or clearance_margin"
            )
        cone, plan = self.cone, self.layer_plan
        R = check_rotation(changes.get("rotation", cone.rotation), "cone.rotation")
        o = finite_vector(changes.get("origin", cone.origin), "cone.origin", 3)
        turn = R @ cone.rotation.T
        move = lambda x: o + (np.asarray(x) - cone.origin) @ turn.T  # noqa: E731
        c_cl = float(changes.get("clearance_margin", self.cavity.clearance_margin))
        cavity = self.cavity.moved(move, turn, c_cl)
        radii = plan.sphere_radii + (c_cl - self.cavity.clearance_margin)
        return replace(self, cavity=cavity, plan=LayerPlan(plan.toolpath, plan.fields, move(plan.sphere_centres), radii))

    def for_robot(self, robot: Robot) -> MeshTaskSpec:
        if robot.nq and robot.is_prismatic[-1]:
            return replace(self, stroke=(float(robot.limits.lower[-1]), float(robot.limits.upper[-1])), plan=self.layer_plan)
        return self

    def coverage(self, positions: np.ndarray) -> float:
        """Share of the cavity's volume (its voxels in the distance fields' grid) within the burr's radius of a
        position (world, m)."""
        from scipy.spatial import cKDTree

        fields = self.layer_plan.fields
        g = fields.grid
        idx = np.argwhere(fields.inside)
        voxels = g.origin + g.pitch * idx
        dist, _ = cKDTree(self.cavity.to_local(positions)).query(voxels, distance_upper_bound=self.tool.burr_radius)
        return float(np.isfinite(dist).mean()) if len(voxels) else 0.0

    # ------------------------------------------------------------------ evaluation
    def sphere(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance-sphere centre (N, 3) and radius (N,) at times t: the layer's, blended over the moves between layers."""
        plan = self.layer_plan
        c, r = plan.sphere_centres, plan.sphere_radii
        starts, ends = self._links
        j = np.searchsorted(ends, t, side="right") if len(ends) else np.zeros(len(t), dtype=np.int64)
        centre, radius = c[j].copy(), r[j].copy()
        moving = (
            (j < len(starts)) & (t >= starts[np.minimum(j, max(len(starts) - 1, 0))]) if len(starts) else np.zeros(len(t), bool)
        )
        if moving.any():
            jm = j[moving]
            span = np.maximum(ends[jm] - starts[jm], 1e-12)
            s, _, _ = smoothstep((t[moving] - starts[jm]) / span)
            centre[moving] = c[jm] + s[:, None] * (c[jm + 1] - c[jm])
            radius[moving] = r[jm] + s * (r[jm + 1] - r[jm])
        return centre, radius

    def _pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Local and world positions (N, 3), rotations R_d (N, 3, 3) and the axis u in R_s Rx(pi) (N, 3) at times t."""
        cav = self.cavity
        local = self.timed.position(t)
        d = self.axes.axis(t)  # local, into the cavity
        u = d * np.array([1.0, -1.0, -1.0])  # Rx(pi)^T d: the axis in the frame R_s Rx(pi)
        pre = cav.rotation @ rot_x(np.pi)
        R = np.einsum("ij,njk->nik", pre, minimal_rotations(u))
        return local, cav.to_world(local), R, u

    def evaluate(self, t: ArrayLike) -> DesiredState:
        """The desired task at times t (s), vectorised (module docstring)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        h = RATE_STEP
        local, p, R, u = self._pose(t)
        _, pp, Rp, up = self._pose(t + h)
        _, pm, Rm, um = self._pose(t - h)
        w = _vee(np.einsum("nij,nkj->nik", (Rp - Rm) / (2 * h), R))
        q7, _ = sphere_setpoint(p, R[:, :, 2], *self.sphere(t))
        q7dot = (
            sphere_setpoint(pp, Rp[:, :, 2], *self.sphere(t + h))[0] - sphere_setpoint(pm, Rm[:, :, 2], *self.sphere(t - h))[0]
        ) / (2 * h)
        ang, ang_p, ang_m = _angles(u), _angles(up), _angles(um)
        rates = [(a - b) / (2 * h) for a, b in zip(ang_p, ang_m, strict=True)]
        angles = Angles(ang[0], ang[1], ang[2], rates[0], rates[1], rates[2])
        v = self.timed.velocity(t) @ self.cavity.rotation.T
        return DesiredState(t, p, R, v, w, q7, q7dot, angles, local)

    def sample(self, check: bool | None = None) -> Task:
        """Sample at the rate; raise :class:`InfeasibleTask` at the first violated clearance or set-point."""
        n = self.samples
        t = np.arange(n) / self.rate
        s = self.evaluate(t)
        z = s.R[:, :, 2]
        centre, radius = self.sphere(t)
        _, disc = sphere_setpoint(s.p, z, centre, radius)
        local_axis = z @ self.cavity.rotation
        shaft, crit = shaft_clearances(self.layer_plan.fields, self.tool, s.p_section, local_axis, self.search.shaft_points)
        edge, crossing = rim_clearance(self.cavity, s.p, z)
        if self.check if check is None else check:
            _check(self, t, edge, crossing, shaft, crit, disc, s.q7)
        extras = {
            schema.LAYER: np.abs(self.timed.label(t)).astype(np.int64),
            schema.SHAFT_CLEARANCE: shaft,
            schema.CRITICAL_CLEARANCE: crit,
            schema.SPHERE_CENTRE: centre,
            schema.SPHERE_RADIUS: radius,
        }
        extras.update(self.cavity.arrays())
        extras[schema.TOOL_DIMS] = np.array([getattr(self.tool, k) for k in schema.TOOL_DIM_NAMES], dtype=float)
        extras[schema.LAYER_HEIGHTS] = np.asarray(self.layer_plan.toolpath.heights, dtype=float)
        extras[schema.CAVITY_SKULL] = np.asarray(self.cavity.skull, dtype=float)
        extras[schema.CAVITY_BAND] = np.asarray(rim_band(self.cavity), dtype=float)  # the rim's rule (task/mesh/rim.py)
        extras[schema.LAYER_LEFT] = np.asarray(self.layer_plan.toolpath.left, dtype=float)
        extras[schema.UNREACHED_VOLUME] = np.asarray(self.layer_plan.toolpath.unreached, dtype=float)
        return Task(
            spec=self,
            t=t,
            p=s.p,
            R=s.R,
            v=s.v,
            w=forward_difference_omega(s.R, 1.0 / self.rate),
            q7=s.q7,
            q7dot=forward_difference(s.q7, 1.0 / self.rate),
            w_exact=s.w,
            q7dot_exact=s.q7dot,
            edge_clearance=edge,
            crossing_depth=crossing,
            theta=s.angles.theta,
            phi=s.angles.phi,
            alpha=s.angles.alpha,
            extras=extras,
        )


def _angles(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta, phi, alpha of (4.2) for axes u in the frame R_s Rx(pi): u = (s_t s_p, -c_t s_p, c_p), alpha = -theta."""
    phi = np.arccos(np.clip(u[:, 2], -1.0, 1.0))
    theta = np.where(phi > 1e-9, np.arctan2(u[:, 0], -u[:, 1]), 0.0)
    return theta, phi, -theta


def _vee(S: np.ndarray) -> np.ndarray:
    return 0.5 * np.stack([S[:, 2, 1] - S[:, 1, 2], S[:, 0, 2] - S[:, 2, 0], S[:, 1, 0] - S[:, 0, 1]], axis=1)


def _check(
    spec: MeshTaskSpec,
    t: np.ndarray,
    edge: np.ndarray,
    crossing: np.ndarray,
    shaft: np.ndarray,
    crit: np.ndarray,
    disc: np.ndarray,
    q7: np.ndarray,
) -> None:
    """Raise :class:`InfeasibleTask` at the first violated condition, naming its times, worst value and layer."""
    lo, hi = spec.stroke
    checks = [
        ("the tool axis does not cross the opening towards the outside (k_cl <= 0)", crossing <= 0, crossing, "k_cl"),
        ("the tool axis crosses the opening plane outside the opening (d_cl <= 0, 4.15)", edge <= 0, edge, "d_cl"),
        ("the shaft touches the bone (shaft clearance < 0)", shaft < 0, shaft, "shaft clearance"),
        ("the burr or shaft comes within a critical structure's margin", crit < 0, crit, "critical clearance"),
        ("no prismatic set-point keeps frame 6 on the clearance sphere (4.20)", disc < 0, disc, "discriminant"),
        ("prismatic set-point q7_d outside the stroke", (q7 < lo) | (q7 > hi), -np.abs(q7 - 0.5 * (lo + hi)), "q7_d"),
    ]
    for message, bad, values, what in checks:
        if np.any(bad):
            idx = np.flatnonzero(bad)
            worst = int(idx[np.argmin(values[idx])])
            shown = float(q7[worst] if what == "q7_d" else values[worst])
            layer = int(abs(spec.timed.label(t[worst : worst + 1])[0]))
            raise_violation(spec.name, t, message, idx, worst, what, shown, f"layer {layer}")
