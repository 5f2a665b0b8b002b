"""The layer figure (issue 23, item 5): one line collection a panel holding every segment of the section.

Oracles: the faces of the mesh that the panel's plane cuts, counted from their vertices' heights (a face with
vertices on both sides of the plane gives one segment), and the section of a sphere, a circle of radius
sqrt(R^2 - h^2) (within the mesh's faceting).
"""

import numpy as np
import trimesh
from matplotlib.collections import LineCollection

from robosculpt import schema
from robosculpt.view.figure_base import save
from robosculpt.view.layer_plots import layers

RADIUS_MM = 5.0
HEIGHTS_MM = (-1.0, -2.0, -3.5)


def sphere_task():
    """A ball cavity (mm in the file, m here) in the identity frame, a ring of burr centres on each of three layers."""
    ball = trimesh.creation.icosphere(subdivisions=4, radius=RADIUS_MM * 1e-3)
    s = np.linspace(0.0, 2 * np.pi, 200)
    p, layer = [], []
    for k, h in enumerate(HEIGHTS_MM, start=1):
        r = 0.5 * np.sqrt(RADIUS_MM**2 - h**2) * 1e-3
        p.append(np.column_stack([r * np.cos(s), r * np.sin(s), np.full_like(s, h * 1e-3)]))
        layer.append(np.full(len(s), k))
    return {
        schema.P: np.vstack(p),
        schema.LAYER: np.concatenate(layer),
        schema.CAVITY_VERTICES: ball.vertices,
        schema.CAVITY_FACES: ball.faces,
        schema.CAVITY_FRAME: np.hstack([np.eye(3), np.zeros((3, 1))]),
    }, ball


def test_one_collection_a_panel_with_every_segment_of_the_section(tmp_path):
    data, ball = sphere_task()
    fig = layers(data)
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == len(HEIGHTS_MM)
    for ax, h in zip(panels, HEIGHTS_MM, strict=True):
        collections = [c for c in ax.collections if isinstance(c, LineCollection)]
        assert len(collections) == 1
        assert len(ax.lines) == 1  # the burr-centre path, one line
        segments = collections[0].get_segments()
        z = ball.vertices[ball.faces][:, :, 2] * 1e3
        crossed = ((z.min(axis=1) < h) & (z.max(axis=1) > h)).sum()
        assert len(segments) == crossed > 50
        ends = np.vstack(segments)
        r = np.linalg.norm(ends, axis=1)
        circle = np.sqrt(RADIUS_MM**2 - h**2)
        assert np.abs(r - circle).max() < 0.02 * RADIUS_MM  # on the sphere's section, within the faceting
        # the panel shows the whole section (the collection's extent is in the view's limits)
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        assert x0 <= ends[:, 0].min() and ends[:, 0].max() <= x1 and y0 <= ends[:, 1].min() and ends[:, 1].max() <= y1
    paths = save(fig, tmp_path, "layers")
    assert all(p.stat().st_size > 5_000 for p in paths)
