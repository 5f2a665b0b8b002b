"""The figures of a simulated cut (issue 23, a ``cut`` file): the engagement along the path, the residual wall, the
uncut share of each layer.

* :func:`engagement` — the material removal rate (mm^3/s) against time, each layer's span marked, and the
  volume removed so far (its integral);
* :func:`residual_map` — the cavity wall's vertices in the access frame coloured by the residual thickness
  (mm), from above and from the side;
* :func:`layer_uncut` — the uncut share of each layer's slab of the cavity.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import schema
from .figure_base import Data, need, pyplot, title

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["engagement", "residual_map", "layer_uncut", "removed_so_far", "CUT_CAPTIONS"]

CUT_CAPTIONS = {
    "engagement": "Issue 23: the material removal rate along the achieved path (each layer shaded) and the volume removed",
    "residual_map": "Issue 23: the residual thickness on the cavity wall (0: the burr reached the wall), access frame",
    "layer_uncut": "Issue 23: the share of each layer's slab of the cavity the burr left uncut",
}


def removed_so_far(t: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """The volume removed up to each sample (units of rate x s): a sample's rate holds over the step that ends at it
    (the first sample's over the first step), as the simulation counts it, so the last value is the volume removed."""
    t, rate = np.asarray(t, dtype=float), np.asarray(rate, dtype=float)
    if len(t) < 2:
        return np.zeros(len(t))
    dt = np.r_[t[1] - t[0], np.diff(t)]
    return np.cumsum(rate * dt)


def _layer_spans(layer: np.ndarray) -> list[tuple[int, int, int]]:
    """(layer, first, last) sample of each run of one layer (0, between layers, left out)."""
    edges = np.flatnonzero(np.diff(layer)) + 1
    starts, ends = np.r_[0, edges], np.r_[edges, len(layer)] - 1
    return [(int(layer[a]), int(a), int(b)) for a, b in zip(starts, ends, strict=True) if layer[a] > 0]


def engagement(data: Data) -> Figure:
    """The engagement (mm^3/s) against time (s), each layer's span shaded, and the volume removed so far (mm^3)."""
    need(data, schema.T, schema.ENGAGEMENT)
    plt = pyplot()
    t = np.asarray(data[schema.T], dtype=float)
    rate = np.asarray(data[schema.ENGAGEMENT], dtype=float) * 1e9
    removed = removed_so_far(t, rate)
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    layer = np.asarray(data.get(schema.LAYER, np.zeros(len(t), dtype=int)))
    for k, a, b in _layer_spans(layer):
        for axis in ax:
            axis.axvspan(t[a], t[b], color=("0.93" if k % 2 else "#dbe9f4"), lw=0)
        ax[0].text(0.5 * (t[a] + t[b]), 1.0, str(k), transform=ax[0].get_xaxis_transform(), ha="center", va="bottom", fontsize=7)
    ax[0].plot(t, rate, color="C0", lw=0.6, label="engagement (burr)")
    typical = float(np.percentile(rate, 99.5)) if rate.size else 0.0
    if rate.size and typical > 0 and rate.max() > 5 * typical:  # a plunge (the first ball) would flatten the rest
        ax[0].set_ylim(0.0, 1.3 * typical)
        k = int(np.argmax(rate))
        ax[0].annotate(
            f"peak {rate[k]:.4g} mm³/s at t = {t[k]:.4g} s (off the scale)",
            (t[k], 1.25 * typical),
            fontsize=7,
            color="C0",
            ha="left",
            va="top",
        )
    ax[0].set_ylabel("removal rate (mm³/s)")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, removed, color="C3", lw=1.0, label=f"removed: {removed[-1]:.4g} mm³")
    ax[1].set_ylabel("removed (mm³)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(loc="lower right", fontsize=8)
    for axis in ax:
        axis.grid(alpha=0.3)
    fig.suptitle(title(data, "engagement along the achieved path (layers numbered)"))
    fig.tight_layout()
    return fig


def _access_frame(data: Data, points: np.ndarray) -> np.ndarray:
    frame = np.asarray(data[schema.CAVITY_FRAME], dtype=float)
    return (np.asarray(points, dtype=float) - frame[:, 3]) @ frame[:, :3]


def residual_map(data: Data) -> Figure:
    """The cavity wall's vertices (mm, access frame) coloured by the residual thickness (mm): (a) from above
    (x_s-y_s), (b) from the side (x_s-z_s); the thickest drawn last."""
    need(data, schema.WALL_THICKNESS, schema.CAVITY_VERTICES, schema.CAVITY_FRAME)
    plt = pyplot()
    local = _access_frame(data, data[schema.CAVITY_VERTICES]) * 1e3
    thick = np.asarray(data[schema.WALL_THICKNESS], dtype=float) * 1e3
    order = np.argsort(thick, kind="stable")
    local, thick = local[order], thick[order]
    top = max(float(thick.max()) if thick.size else 0.0, 1e-3)
    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    shown = None
    for a, (h, v, label) in zip(ax, ((0, 1, "(a) from above: x_s-y_s"), (0, 2, "(b) from the side: x_s-z_s")), strict=True):
        shown = a.scatter(local[:, h], local[:, v], c=thick, s=3, cmap="viridis", vmin=0.0, vmax=top, linewidths=0)
        a.set_xlabel(f"{'xyz'[h]}_s (mm)")
        a.set_ylabel(f"{'xyz'[v]}_s (mm)")
        a.set_title(label, fontsize=10)
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
    fig.colorbar(shown, ax=list(ax), label="residual thickness (mm)", shrink=0.85)
    reached = float(np.mean(thick <= 0.0)) if thick.size else 0.0
    fig.suptitle(title(data, f"residual thickness on the cavity wall ({reached:.0%} of its vertices reached, max {top:.3g} mm)"))
    return fig


def layer_uncut(data: Data) -> Figure:
    """The uncut share (%) of each layer's slab of the cavity, at its depth, with the whole cavity's."""
    need(data, schema.LAYER_UNCUT_FRACTION, schema.LAYER_HEIGHTS, schema.UNCUT_FRACTION)
    plt = pyplot()
    share = np.asarray(data[schema.LAYER_UNCUT_FRACTION], dtype=float) * 100
    depth = -np.asarray(data[schema.LAYER_HEIGHTS], dtype=float) * 1e3
    k = np.arange(1, len(share) + 1)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(k, share, color="C0", label="uncut share of the layer's slab")
    ax.axhline(float(data[schema.UNCUT_FRACTION]) * 100, color="C3", ls="--", lw=1, label="the whole cavity")
    ax.set_xticks(k, [f"{i}\n{d:.1f}" for i, d in zip(k, depth, strict=True)], fontsize=7)
    ax.set_xlabel("layer / depth (mm)")
    ax.set_ylabel("uncut (%)")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title(data, "uncut share of each layer"))
    fig.tight_layout()
    return fig
