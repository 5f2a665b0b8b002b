"""The column model's crossings of a closed mesh (``_columns.rasterise``) against trimesh's ray casts, on columns
placed exactly through the mesh's edges and vertices: each column must cross a closed surface an even number of
times, at the heights the rays find."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from robosculpt.analysis.cut import _columns


def _crossings(mesh: trimesh.Trimesh, x: float, y: float) -> np.ndarray:
    start, z = _columns.rasterise(
        vertices=np.ascontiguousarray(mesh.vertices, dtype=float),
        faces=np.ascontiguousarray(mesh.faces, dtype=np.int64),
        x0=x,
        y0=y,
        h=1.0,
        nx=1,
        ny=1,
    )
    return z[start[0] : start[1]]


@pytest.mark.parametrize("subdivisions", [2, 3])
def test_a_column_through_an_edge_crosses_the_sphere_twice(subdivisions: int) -> None:
    """Every edge's midpoint (rounded, as a lattice point on it is) of an icosphere tilted off the axes: two
    crossings at the sphere's heights there (the faceted sphere's, by trimesh's ray), never one, three or four."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1e-2)
    rot = trimesh.transformations.rotation_matrix(0.3, [1.0, 2.0, 0.5])
    mesh.apply_transform(rot)
    edges = mesh.edges_unique
    mids = 0.5 * (mesh.vertices[edges[:, 0]] + mesh.vertices[edges[:, 1]])
    rng = np.random.default_rng(23)
    picked = mids[rng.choice(len(mids), size=min(400, len(mids)), replace=False)]
    tried = 0
    for x, y, _ in picked:
        if np.hypot(x, y) > 0.95e-2:  # near the silhouette the faceted sphere may be grazed
            continue
        tried += 1
        got = _crossings(mesh, float(x), float(y))
        assert len(got) == 2, (x, y, got)
        loc, _, _ = mesh.ray.intersects_location([[x, y, -1.0]], [[0.0, 0.0, 1.0]])
        assert np.allclose(got, np.unique(np.round(loc[:, 2], 12))[[0, -1]], atol=1e-12)
    assert tried > 100


def test_a_column_through_a_shared_diagonal_is_not_cut_in_two() -> None:
    """A box whose top and bottom are split along the diagonal through the column: the column is inside from the
    bottom to the top (two crossings), not two empty intervals at each face (four, as counting both triangles gives)."""
    box = trimesh.creation.box(extents=[2e-3, 2e-3, 1e-3])
    got = _crossings(box, 0.0, 0.0)
    np.testing.assert_allclose(got, [-5e-4, 5e-4], atol=1e-15)


def test_a_column_through_a_vertex_of_a_fan_crosses_once_per_side() -> None:
    """A regular octahedron's apex above the column: the four faces meeting there give one crossing, not four."""
    octa = trimesh.Trimesh(
        vertices=[[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
        faces=[[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]],
    )
    assert octa.is_watertight and octa.is_winding_consistent
    got = _crossings(octa, 0.0, 0.0)
    np.testing.assert_allclose(got, [-1.0, 1.0])
