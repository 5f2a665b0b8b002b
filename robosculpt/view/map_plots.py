"""The figures of chapter 6's analyses: workspace maps (6.1-6.3, 6.5) and placements (6.7)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import schema
from ..errors import InvalidInput
from .figure_base import Data
from .figure_base import need as _need
from .figure_base import pyplot as _plt

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["placement_comparison", "point_cloud", "grid_section"]


def placement_comparison(data: Data) -> Figure:
    """Figure 6.7: mu1 (top) and |qdot| (bottom) along the task at each placement (``robosculpt placement -o``)."""
    _need(data, schema.LABELS)
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    drawn = 0
    for i, label in enumerate(np.atleast_1d(data[schema.LABELS])):
        t_i = schema.placement_array("t", i)
        if t_i not in data:
            continue  # a rejected placement has no run
        ax[0].plot(data[t_i], data[schema.placement_array("mu1", i)], label=str(label))
        ax[1].plot(data[t_i], data[schema.placement_array("qdot_norm", i)], label=str(label))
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


def point_cloud(data: Data, max_points: int = 50000) -> Figure:
    """Figures 6.1-6.2, 6.5: sampled tool positions (m) coloured by mu1 (3-D, side view)."""
    _need(data, schema.POSITION, schema.MU1)
    plt = _plt()
    pos, mu = data[schema.POSITION], data[schema.MU1]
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


def grid_section(data: Data, z: float | None = None) -> Figure:
    """Figure 6.3: horizontal section at height z (m) of the grid of mean mu1."""
    _need(data, schema.GRID_MEAN, schema.GRID_COUNT, schema.GRID_ORIGIN, schema.GRID_RESOLUTION)
    plt = _plt()
    origin, res = data[schema.GRID_ORIGIN], float(data[schema.GRID_RESOLUTION])
    count = data[schema.GRID_COUNT]
    if z is None:
        k = int(np.argmax(count.sum(axis=(0, 1))))
        z = origin[2] + (k + 0.5) * res
    k = int(np.floor((z - origin[2]) / res))
    if not 0 <= k < count.shape[2]:
        raise InvalidInput("height outside the grid", field="z", value=z)
    mean = np.where(count[:, :, k] > 0, data[schema.GRID_MEAN][:, :, k], np.nan)
    fig, ax = plt.subplots(figsize=(6, 5))
    extent = [origin[0], origin[0] + res * count.shape[0], origin[1], origin[1] + res * count.shape[1]]
    im = ax.imshow(mean.T, origin="lower", extent=extent, cmap="viridis", aspect="equal")
    fig.colorbar(im, ax=ax, label="mean μ1")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"grid section at z = {z:.3f} m (cells of {res:g} m)")
    return fig
