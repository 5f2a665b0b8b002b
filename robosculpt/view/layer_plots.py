"""The figure of a mesh task (issue 14): each layer's path over its outline, in the access frame.

A panel's section is one :class:`~matplotlib.collections.LineCollection` of all its segments (issue 23): a line
object a segment made some 4,500 artists for the shipped mastoid, half of the time of its report.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import schema
from .figure_base import Data, need, pyplot, title

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["layers"]

#: At most this many layers are drawn (evenly chosen when there are more).
MAX_PANELS = 12


def layers(data: Data) -> Figure:
    """Each layer's burr-centre path (mm, access frame x_s-y_s) over the cavity's section at its height."""
    import trimesh
    from matplotlib.collections import LineCollection

    need(data, schema.P, schema.LAYER, schema.CAVITY_VERTICES, schema.CAVITY_FACES, schema.CAVITY_FRAME)
    frame = np.asarray(data[schema.CAVITY_FRAME])
    R, o_b = frame[:, :3], frame[:, 3]
    n = len(data[schema.LAYER])
    local = (np.asarray(data[schema.P])[:n] - o_b) @ R
    layer = np.asarray(data[schema.LAYER])
    ids = np.unique(layer)
    if len(ids) > MAX_PANELS:
        ids = ids[np.linspace(0, len(ids) - 1, MAX_PANELS).round().astype(int)]
    mesh = trimesh.Trimesh((np.asarray(data[schema.CAVITY_VERTICES]) - o_b) @ R, data[schema.CAVITY_FACES], process=False)
    plt = pyplot()
    cols = min(4, len(ids))
    rows = -(-len(ids) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
    for ax, k in zip(axes.ravel(), ids, strict=False):
        pts = local[layer == k] * 1e3
        height = float(np.median(local[layer == k, 2]))
        lines = trimesh.intersections.mesh_plane(mesh, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, height]))
        segments = np.reshape(lines, (-1, 2, 3))[:, :, :2] * 1e3  # (S, 2, 2): the section's segments, mm
        ax.add_collection(LineCollection(list(segments), colors="C1", linewidths=0.8, capstyle="projecting"))
        ax.plot(pts[:, 0], pts[:, 1], color="k", lw=0.5)
        ax.autoscale_view()
        ax.set_title(f"layer {int(k)}: {-height * 1e3:.1f} mm deep", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(ids) :]:
        ax.axis("off")
    fig.suptitle(title(data, "burr-centre path of each layer (black) over the cavity's section (orange), mm"))
    fig.tight_layout()
    return fig
