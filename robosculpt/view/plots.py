"""The thesis's figures with matplotlib (Agg backend: no display needed), one function each.

Each function takes the arrays of a result file (``robosculpt task`` / ``ik`` /
``manipulability`` output, as a dict) and returns a ``matplotlib.figure.Figure``;
:func:`save` writes it as PNG and PDF atomically.

* :func:`task_views` — figures 4.19-4.20: desired path and tool axes on the section, three views;
* :func:`desired_task` — figures 4.21-4.22: desired position, theta/phi/alpha, q7_d vs time;
* :func:`joints` — figures 5.1-5.2: joint displacements, velocities, accelerations;
* :func:`errors` — figures 5.3-5.6: position and orientation error norms (log scale);
* :func:`singular_values` — figure 6.7: singular values of J_aug and mu1 along the run;
* :func:`collision_distances` — beyond the thesis: minimum arm-head / self distances and the margin;
* :func:`point_cloud` — figures 6.1-6.2, 6.5: sampled tool positions coloured by mu1;
* :func:`grid_section` — figure 6.3: horizontal section of the gridded mean mu1;
* :func:`placement_comparison` — figure 6.7: mu1 and |qdot| at each placement (``robosculpt placement -o``);
* :mod:`.cut_plots` — a simulated cut (``robosculpt simulate``): engagement, residual wall, uncut per layer.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import schema
from ..errors import InvalidInput
from ..model.collision import DEFAULT_MARGIN
from ..task.cone.cavity import Cone

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from .cut_plots import CUT_CAPTIONS, engagement, layer_uncut, residual_map
from .figure_base import Data, save
from .figure_base import need as _need
from .figure_base import pyplot as _plt
from .figure_base import title as _title
from .layer_plots import layers
from .map_plots import grid_section, placement_comparison, point_cloud


def desired_task(data: Data) -> Figure:
    """Figures 4.21-4.22: desired tool position (m), angles theta/phi/alpha (rad) and q7_d (m) vs time (s)."""
    _need(data, schema.P, schema.THETA, schema.PHI, schema.ALPHA, schema.Q7)
    plt = _plt()
    t = data[schema.TASK_T] if schema.TASK_T in data else data[schema.T]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, name in enumerate("xyz"):
        ax[0].plot(t, data[schema.P][:, k], label=f"p_{name}")
    ax[0].set_ylabel("position (m)")
    alpha = schema.TASK_PREFIX + schema.ALPHA if schema.PATH_TIME in data else schema.ALPHA  # a constrained run's own alpha
    for key, label in ((schema.THETA, "approach θ"), (schema.PHI, "inclination φ"), (alpha, "self-rotation α")):
        ax[1].plot(t, data[key], label=label)
    ax[1].set_ylabel("angle (rad)")
    ax[2].plot(t, data[schema.Q7], label="q7_d")
    ax[2].set_ylabel("q7_d (m)")
    ax[2].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(_title(data, "desired task trajectories"))
    fig.tight_layout()
    return fig


def _section_frame(data: Data) -> Cone:
    _need(data, schema.CONE_ORIGIN, schema.CONE_ROTATION, schema.CONE_DIMS)
    return Cone.from_arrays(data)


def task_views(data: Data, axes: int = 40, axis_length: float | None = None) -> Figure:
    """Figures 4.19-4.20: desired tool-tip path and tool axes in the section frame, three views.

    (a) front: x_s-y_s, looking into the cavity along -z_s; (b) side: y_s-z_s; (c) top:
    x_s-z_s. Coordinates p_s = R_s^T (p - o_s) in mm; the cone's outline (r_s at the
    section, r_b at the opening, down to depth h_c) and ``axes`` desired tool-axis
    segments of length L (default h_c) from the tip back along z_tool.
    """
    _need(data, schema.P, schema.R)
    cone = _section_frame(data)
    plt = _plt()
    p = cone.to_section(data[schema.P]) * 1e3
    n = p.shape[0]
    pick = np.unique(np.linspace(0, n - 1, axes).round().astype(int))
    z_tool = data[schema.R][pick][:, :, 2] @ cone.rotation  # tool axes in section coordinates
    tails = p[pick] - (axis_length or cone.height) * 1e3 * z_tool
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.6))
    ring = np.linspace(0, 2 * np.pi, 200)
    r_s, r_b, h_s, h_c = (1e3 * v for v in (cone.section_radius, cone.opening_radius, cone.section_depth, cone.height))
    bottom = 1e3 * float(cone.radius_at_depth(cone.height))
    views = (("x_s", 0, "y_s", 1, "(a) front"), ("y_s", 1, "z_s", 2, "(b) side"), ("x_s", 0, "z_s", 2, "(c) top"))
    for a, (hname, h, vname, v, title) in zip(ax, views, strict=True):
        for k in range(len(pick)):
            a.plot([tails[k, h], p[pick[k], h]], [tails[k, v], p[pick[k], v]], color="0.6", lw=0.7)
        a.plot(p[:, h], p[:, v], color="C0", lw=1.0, label="desired tip path")
        if v == 1:
            for r, label in ((r_s, "section r_s"), (r_b, "opening r_b")):
                a.plot(r * np.cos(ring), r * np.sin(ring), "--", lw=0.8, label=label)
        else:
            outline = np.array([[-r_b, h_s], [-r_s, 0.0], [-bottom, h_s - h_c], [bottom, h_s - h_c], [r_s, 0.0], [r_b, h_s]])
            a.plot(outline[:, 0], outline[:, 1], "--", color="C1", lw=0.8, label="cone wall")
            a.axhline(0.0, color="C2", lw=0.8, label="section plane")
        a.set_xlabel(f"{hname} (mm)")
        a.set_ylabel(f"{vname} (mm)")
        a.set_title(title)
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
    ax[0].plot([], [], color="0.6", lw=0.7, label="desired tool axes")
    ax[0].legend(loc="upper right", fontsize=7)
    ax[1].legend(loc="upper right", fontsize=7)
    fig.suptitle(_title(data, "desired path and tool axes on the cone section"))
    fig.tight_layout()
    return fig


def joints(data: Data) -> Figure:
    """Figures 5.1-5.2: joint displacements (rad, m), velocities and accelerations vs time (s)."""
    _need(data, schema.T, schema.Q, schema.QDOT, schema.QDDOT)
    plt = _plt()
    t = data[schema.T]
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for key, a, label in (
        ("q", ax[0], "displacement (rad, m)"),
        ("qdot", ax[1], "velocity (rad/s, m/s)"),
        ("qddot", ax[2], "acceleration (rad/s², m/s²)"),
    ):
        for j in range(data[key].shape[1]):
            a.plot(t, data[key][:, j], label=f"q{j + 1}")
        a.set_ylabel(label)
        a.grid(alpha=0.3)
    ax[0].legend(loc="upper right", fontsize=8, ncol=4)
    ax[2].set_xlabel("time (s)")
    fig.suptitle(_title(data, "joint trajectories"))
    fig.tight_layout()
    return fig


def errors(data: Data) -> Figure:
    """Figures 5.3-5.6: |e_p| (m) and |e_o| (rad) vs time (s), log scale."""
    _need(data, schema.T, schema.ERR_POS, schema.ERR_ORI)
    plt = _plt()
    t = data[schema.T]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    floor = 1e-18
    ax[0].semilogy(t, np.maximum(np.linalg.norm(data[schema.ERR_POS], axis=1), floor), label="|e_p|")
    ax[0].set_ylabel("position error (m)")
    ax[1].semilogy(t, np.maximum(np.linalg.norm(data[schema.ERR_ORI], axis=1), floor), label="|e_o|", color="C1")
    ax[1].set_ylabel("orientation error (rad)")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right")
        a.grid(alpha=0.3, which="both")
    fig.suptitle(_title(data, "tracking errors"))
    fig.tight_layout()
    return fig


def singular_values(data: Data) -> Figure:
    """Figure 6.7: singular values of J_aug and mu1 along the run vs time (s)."""
    _need(data, schema.T, schema.SIGMA, schema.MANIPULABILITY)
    plt = _plt()
    t = data[schema.T]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(data[schema.SIGMA].shape[1]):
        ax[0].plot(t, data[schema.SIGMA][:, j], label=f"σ{j + 1}")
    ax[0].set_ylabel("singular value of J_aug")
    ax[0].legend(loc="upper right", fontsize=8, ncol=4)
    ax[1].plot(t, data[schema.MANIPULABILITY], label="μ1 = |det J_aug|")
    ax[1].set_ylabel("manipulability μ1")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(loc="upper right")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(_title(data, "singular values and manipulability"))
    fig.tight_layout()
    return fig


#: Legend labels of the collision pair groups.
GROUP_LABELS = {"arm_head": "arm - head", "arm_table": "arm - table", "self": "self (non-adjacent links)"}


def constraints(data: Data) -> Figure:
    """A constrained run: the path-speed scaling alpha and the path time reached (top), the minimum
    arm-head, arm-table and self distances the dampers saw (lower bounds) against the margin (bottom)."""
    _need(data, schema.T, schema.SPEED_SCALE, schema.PATH_TIME)
    plt = _plt()
    t = data[schema.T]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t, data[schema.SPEED_SCALE], label="α (path-speed scaling)")
    ax[0].plot(t, data[schema.PATH_TIME] / max(float(data[schema.PATH_TIME][-1]), 1e-12), "--", label="path time / end")
    ax[0].set_ylim(-0.05, 1.05)
    ax[0].set_ylabel("α, path progress")
    for group, label in GROUP_LABELS.items():
        d = np.asarray(data.get(schema.min_distance(group), np.full(t.shape, np.inf)))
        # the collision report's exact distances (on collision_t) replace the dampers' when both were computed
        x = data[schema.COLLISION_T] if schema.COLLISION_T in data and d.shape != t.shape else t
        if np.isfinite(d).any():
            ax[1].plot(x, 1e3 * np.where(np.isfinite(d), d, np.nan), label=label)
    margin = float(data[schema.COLLISION_MARGIN]) if schema.COLLISION_MARGIN in data else DEFAULT_MARGIN
    ax[1].axhline(1e3 * margin, color="red", ls="--", lw=1, label="safety margin")
    ax[1].set_ylabel("distance (mm)")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(_title(data, "constraints of the constrained IK"))
    fig.tight_layout()
    return fig


def collision_distances(data: Data) -> Figure:
    """Minimum arm-head, arm-table and self distances (mm) along the run vs time (s), with the margin."""
    _need(data, schema.COLLISION_T, schema.COLLISION_MARGIN)
    plt = _plt()
    t = data[schema.COLLISION_T]
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = GROUP_LABELS
    for group, label in labels.items():
        d = data.get(schema.min_distance(group))
        if d is not None and np.isfinite(d).any():
            ax.plot(t, 1e3 * d, label=label)
    ax.axhline(1e3 * float(data[schema.COLLISION_MARGIN]), color="red", ls="--", lw=1, label="safety margin")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("minimum distance (mm)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(_title(data, "collision distances (negative: penetration)"))
    fig.tight_layout()
    return fig


#: Each figure's caption, with the thesis's figure numbers (the report's figure list).
CAPTIONS = {
    "task_views": "Figures 4.19-4.20: the desired tool-tip path and tool axes on the cone section, front, side and top",
    "desired_task": "Figures 4.21-4.22: desired position, orientation angles (theta, phi, alpha) and q7_d against time",
    "joints": "Figures 5.1-5.2: joint displacements, velocities and accelerations from the IK",
    "errors": "Figures 5.3-5.6: position and orientation tracking errors (log scale)",
    "singular_values": "Beyond the thesis: singular values of J_aug and mu1 along the run (the data of figure 6.7)",
    "collision_distances": "Beyond the thesis: minimum arm-head, arm-table and self distances against the safety margin",
    "constraints": "Beyond the thesis: the constrained IK's path-speed scaling and the distances its dampers kept",
    "point_cloud": "Figures 6.1-6.2 and 6.5: sampled tool positions coloured by mu1",
    "grid_section": "Figure 6.3: a horizontal section of the gridded mean mu1",
    "placement_comparison": "Figure 6.7: mu1 and the joint-velocity norm along the task at each placement",
    "layers": "Beyond the thesis (7.2): the burr-centre path of each layer of a mesh cavity over its section",
    **CUT_CAPTIONS,
}

#: The figures of each kind of result file (:mod:`robosculpt.schema`), in the order they are drawn.
FIGURES: dict[str, tuple[tuple[str, Callable[[Data], Figure]], ...]] = {
    schema.RUN.kind: (
        ("task_views", task_views),
        ("layers", layers),
        ("desired_task", desired_task),
        ("joints", joints),
        ("errors", errors),
        ("singular_values", singular_values),
        ("collision_distances", collision_distances),
        ("constraints", constraints),
    ),
    schema.TASK.kind: (("task_views", task_views), ("layers", layers), ("desired_task", desired_task)),
    schema.MAP.kind: (("point_cloud", point_cloud), ("grid_section", grid_section)),
    schema.PLACEMENT.kind: (("placement_comparison", placement_comparison),),
    schema.TRAJECTORY.kind: (("joints", joints),),
    schema.CUT.kind: (("engagement", engagement), ("residual_map", residual_map), ("layer_uncut", layer_uncut)),
}
#: Figures drawn only when the file holds their arrays (collisions computed, a grid asked for).
_OPTIONAL = {
    "collision_distances": schema.COLLISION_T,
    "grid_section": schema.GRID_MEAN,
    "constraints": schema.PATH_TIME,
    "layers": schema.LAYER,
    "residual_map": schema.WALL_THICKNESS,
}


def figures_for(data: Data) -> list[str]:
    """Stems of the figures :func:`plot_run` draws for this result file, chosen by its schema."""
    kind = schema.kind_of(data)
    if kind is None:
        raise InvalidInput(
            "nothing to plot: not a task, IK, manipulability, placement or cut result",
            field="file",
            expected="a file written by robosculpt task, ik, manipulability, placement or simulate",
        )
    stems = [stem for stem, _ in FIGURES[kind.kind] if stem not in _OPTIONAL or _OPTIONAL[stem] in data]
    if schema.CAVITY_VERTICES in data:  # a mesh cavity: its layers' figure, not the cone section's
        stems = [stem for stem in stems if stem != "task_views"]
    if kind is schema.TRAJECTORY and schema.QDDOT not in data:
        raise InvalidInput(
            "nothing to plot: a bare joint trajectory has no rates", field="file", expected="a run of robosculpt ik"
        )
    return stems


def plot_run(data: Data, folder: str | os.PathLike[str]) -> list[Path]:
    """Every figure of the file's kind (:func:`figures_for`) into ``folder``, PNG and PDF."""
    stems = figures_for(data)
    kind = schema.kind_of(data)
    assert kind is not None
    written: list[Path] = []
    for stem, fn in FIGURES[kind.kind]:
        if stem in stems:
            written += save(fn(data), folder, stem)
    return written
