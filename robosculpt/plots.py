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
* :func:`placement_comparison` — figure 6.7: mu1 and |qdot| at each placement (``robosculpt placement -o``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InvalidInput

__all__ = [
    "task_views",
    "desired_task",
    "joints",
    "errors",
    "singular_values",
    "collision_distances",
    "point_cloud",
    "grid_section",
    "placement_comparison",
    "save",
    "plot_run",
]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _need(data: dict, *keys: str) -> None:
    missing = [k for k in keys if k not in data]
    if missing:
        raise InvalidInput("the result file lacks arrays for this figure", field="file", value=missing)


def _title(data: dict, what: str) -> str:
    name = str(data["task_name"]) if "task_name" in data else "task"
    return f"{name}: {what}"


def desired_task(data: dict):
    """Figures 4.21-4.22: desired tool position (m), angles theta/phi/alpha (rad) and q7_d (m) vs time (s)."""
    _need(data, "p", "theta", "phi", "alpha", "q7")
    plt = _plt()
    t = data["task_t"] if "task_t" in data else data["t"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, name in enumerate("xyz"):
        ax[0].plot(t, data["p"][:, k], label=f"p_{name}")
    ax[0].set_ylabel("position (m)")
    for key, label in (("theta", "approach θ"), ("phi", "inclination φ"), ("alpha", "self-rotation α")):
        ax[1].plot(t, data[key], label=label)
    ax[1].set_ylabel("angle (rad)")
    ax[2].plot(t, data["q7"], label="q7_d")
    ax[2].set_ylabel("q7_d (m)")
    ax[2].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(_title(data, "desired task trajectories"))
    fig.tight_layout()
    return fig


def _section_frame(data: dict):
    from .cavity import Cone

    _need(data, "cone_origin", "cone_rotation", "cone_dims")
    return Cone.from_arrays(data)


def task_views(data: dict, axes: int = 40, axis_length: float | None = None):
    """Figures 4.19-4.20: desired tool-tip path and tool axes in the section frame, three views.

    (a) front: x_s-y_s, looking into the cavity along -z_s; (b) side: y_s-z_s; (c) top:
    x_s-z_s. Coordinates p_s = R_s^T (p - o_s) in mm; the cone's outline (r_s at the
    section, r_b at the opening, down to depth h_c) and ``axes`` desired tool-axis
    segments of length L (default h_c) from the tip back along z_tool.
    """
    _need(data, "p", "R")
    cone = _section_frame(data)
    plt = _plt()
    p = cone.to_section(data["p"]) * 1e3
    n = p.shape[0]
    pick = np.unique(np.linspace(0, n - 1, axes).round().astype(int))
    z_tool = data["R"][pick][:, :, 2] @ cone.rotation  # tool axes in section coordinates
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


def joints(data: dict):
    """Figures 5.1-5.2: joint displacements (rad, m), velocities and accelerations vs time (s)."""
    _need(data, "t", "q", "qdot", "qddot")
    plt = _plt()
    t = data["t"]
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


def errors(data: dict):
    """Figures 5.3-5.6: |e_p| (m) and |e_o| (rad) vs time (s), log scale."""
    _need(data, "t", "err_pos", "err_ori")
    plt = _plt()
    t = data["t"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    floor = 1e-18
    ax[0].semilogy(t, np.maximum(np.linalg.norm(data["err_pos"], axis=1), floor), label="|e_p|")
    ax[0].set_ylabel("position error (m)")
    ax[1].semilogy(t, np.maximum(np.linalg.norm(data["err_ori"], axis=1), floor), label="|e_o|", color="C1")
    ax[1].set_ylabel("orientation error (rad)")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right")
        a.grid(alpha=0.3, which="both")
    fig.suptitle(_title(data, "tracking errors"))
    fig.tight_layout()
    return fig


def singular_values(data: dict):
    """Figure 6.7: singular values of J_aug and mu1 along the run vs time (s)."""
    _need(data, "t", "sigma", "manipulability")
    plt = _plt()
    t = data["t"]
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(data["sigma"].shape[1]):
        ax[0].plot(t, data["sigma"][:, j], label=f"σ{j + 1}")
    ax[0].set_ylabel("singular value of J_aug")
    ax[0].legend(loc="upper right", fontsize=8, ncol=4)
    ax[1].plot(t, data["manipulability"], label="μ1 = |det J_aug|")
    ax[1].set_ylabel("manipulability μ1")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(loc="upper right")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(_title(data, "singular values and manipulability"))
    fig.tight_layout()
    return fig


def collision_distances(data: dict):
    """Minimum arm-head, arm-table and self distances (mm) along the run vs time (s), with the margin."""
    _need(data, "collision_t", "collision_margin")
    plt = _plt()
    t = data["collision_t"]
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = {"arm_head": "arm - head", "arm_table": "arm - table", "self": "self (non-adjacent links)"}
    for group, label in labels.items():
        d = data.get(f"min_distance_{group}")
        if d is not None and np.isfinite(d).any():
            ax.plot(t, 1e3 * d, label=label)
    ax.axhline(1e3 * float(data["collision_margin"]), color="red", ls="--", lw=1, label="safety margin")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("minimum distance (mm)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(_title(data, "collision distances (negative: penetration)"))
    fig.tight_layout()
    return fig


def placement_comparison(data: dict):
    """Figure 6.7: mu1 (top) and |qdot| (bottom) along the task at each placement (``robosculpt placement -o``)."""
    _need(data, "labels")
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    drawn = 0
    for i, label in enumerate(np.atleast_1d(data["labels"])):
        if f"t_{i}" not in data:
            continue  # a rejected placement has no run
        ax[0].plot(data[f"t_{i}"], data[f"mu1_{i}"], label=str(label))
        ax[1].plot(data[f"t_{i}"], data[f"qdot_norm_{i}"], label=str(label))
        drawn += 1
    if not drawn:
        raise InvalidInput("every placement was rejected: nothing to plot", field="file")
    ax[0].set_ylabel("manipulability μ1")
    ax[1].set_ylabel("joint velocity norm |qdot|")
    ax[1].set_xlabel("time (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle("manipulability and joint effort at each placement")
    fig.tight_layout()
    return fig


def point_cloud(data: dict, max_points: int = 50000):
    """Figures 6.1-6.2, 6.5: sampled tool positions (m) coloured by mu1 (3-D, side view)."""
    _need(data, "position", "mu1")
    plt = _plt()
    pos, mu = data["position"], data["mu1"]
    if pos.shape[0] > max_points:
        sel = np.linspace(0, pos.shape[0] - 1, max_points).astype(int)
        pos, mu = pos[sel], mu[sel]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(pos[:, 0], pos[:, 1], pos[:, 2], c=mu, s=2, cmap="viridis")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=0, azim=-90)
    fig.colorbar(sc, ax=ax, label="μ1", shrink=0.7)
    ax.set_title(f"manipulability samples ({pos.shape[0]} shown)")
    return fig


def grid_section(data: dict, z: float | None = None):
    """Figure 6.3: horizontal section at height z (m) of the grid of mean mu1."""
    _need(data, "grid_mean", "grid_count", "grid_origin", "grid_resolution")
    plt = _plt()
    origin, res = data["grid_origin"], float(data["grid_resolution"])
    count = data["grid_count"]
    if z is None:
        k = int(np.argmax(count.sum(axis=(0, 1))))
        z = origin[2] + (k + 0.5) * res
    k = int(np.floor((z - origin[2]) / res))
    if not 0 <= k < count.shape[2]:
        raise InvalidInput("height outside the grid", field="z", value=z)
    mean = np.where(count[:, :, k] > 0, data["grid_mean"][:, :, k], np.nan)
    fig, ax = plt.subplots(figsize=(6, 5))
    extent = [origin[0], origin[0] + res * count.shape[0], origin[1], origin[1] + res * count.shape[1]]
    im = ax.imshow(mean.T, origin="lower", extent=extent, cmap="viridis", aspect="equal")
    fig.colorbar(im, ax=ax, label="mean μ1")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"grid section at z = {z:.3f} m (cells of {res:g} m)")
    return fig


def save(fig, folder: str | os.PathLike, stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.pdf`` in ``folder`` (atomically); return the paths."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidInput("output folder does not exist", field="output", value=str(folder))
    out = []
    for ext in ("png", "pdf"):
        path = folder / f"{stem}.{ext}"
        tmp = folder / f".{stem}.tmp.{ext}"
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
        out.append(path)
    _plt().close(fig)
    return out


RUN_FIGURES = (
    ("task_views", task_views),
    ("desired_task", desired_task),
    ("joints", joints),
    ("errors", errors),
    ("singular_values", singular_values),
    ("collision_distances", collision_distances),
)
MAP_FIGURES = (
    ("point_cloud", point_cloud),
    ("grid_section", grid_section),
    ("placement_comparison", placement_comparison),
)


def plot_run(data: dict, folder: str | os.PathLike) -> list[Path]:
    """Every figure the arrays allow (IK run, task or manipulability map) into ``folder``."""
    written = []
    for stem, fn in RUN_FIGURES + MAP_FIGURES:
        try:
            written += save(fn(data), folder, stem)
        except InvalidInput as exc:
            if "lacks arrays" not in str(exc):
                raise
    if not written:
        raise InvalidInput("nothing to plot: not a task, IK or manipulability result", field="file")
    return written
