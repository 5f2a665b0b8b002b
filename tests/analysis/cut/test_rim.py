"""One rule for the bone at a smoothed cavity's rim (issue 25, robosculpt/task/mesh/rim.py): the planner's shaft
clearance and the simulation's shaft contact agree there.

A label map of a cylinder on 0.4 x 0.4 x 0.6 mm voxels (the shipped patient's grid), smoothed as a segmentation's
cavity is (Gaussian sigma 1 voxel, marching cubes): its cap rounds below the fitted skull plane towards the rim. The
simulation took the sliver between them for bone and found a vertical shaft 0.03-0.23 mm in it where the planner had it
0.2-0.4 mm clear (the patient's 0.198 mm contact at the rim, issue 24). The oracle is the planner's own figure and its
stated accuracy (half a field voxel's diagonal), against the simulation's exact depth on its columns: where the
planner says clear by more than its accuracy, the shaft does not touch bone; where it says inside by more, it does.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from robosculpt.analysis.cut.scene import CutScene
from robosculpt.analysis.cut.simulate import simulate_cut
from robosculpt.task.imaging.surface import MERGE_DIGITS_MM, closed_mesh, mask_vertices, merged_mesh
from robosculpt.task.mesh.axis_search import shaft_clearances
from robosculpt.task.mesh.cavity import MeshCavity
from robosculpt.task.mesh.distance_field import Grid, cavity_fields, occupancy
from robosculpt.task.mesh.rim import rim_band, snap_to_skull
from robosculpt.task.mesh.tool import Tool

#: The fields' pitch (m) and their documented accuracy: half a voxel's diagonal.
PITCH = 2e-4
FIELD_ACCURACY = PITCH * np.sqrt(3) / 2
RADIUS, DEPTH = 6e-3, 6e-3
TOOL = Tool(burr_radius=1e-3, shaft_radius=0.5e-3, shaft_length=0.02, step_over=0.5, layer_depth=1e-3)


@pytest.fixture(scope="module")
def smoothed_cylinder():
    """The cylinder's cavity placed with its opening up (access +z), and its planner's fields."""
    p, pz = 0.4, 0.6  # mm
    n, k = int(2 * RADIUS * 1e3 / p) + 6, int(DEPTH * 1e3 / pz)
    centres = (np.arange(n) - n / 2 + 0.5) * p
    X, Y = np.meshgrid(centres, centres, indexing="ij")
    mask = np.zeros((n, n, k + 4), dtype=bool)
    mask[:, :, 2 : 2 + k] = (np.hypot(X, Y) <= RADIUS * 1e3)[:, :, None]
    affine = np.diag([p, p, pz, 1.0])
    affine[:3, 3] = [centres[0], centres[0], -(2 + k - 0.5) * pz]  # the mask's top face at z = 0
    v, f = mask_vertices(mask, affine, smoothing=1.0)
    mesh = closed_mesh(merged_mesh(trimesh.Trimesh(v, f, process=False), MERGE_DIGITS_MM), "cavity", "cylinder")
    mesh.apply_scale(1e-3)
    placed = MeshCavity.place(mesh, origin=np.zeros(3), rotation=np.eye(3), access=[0.0, 0.0, 1.0])
    cavity = replace(placed, smoothed=True)  # as a blurred label map's cavity is (tables.py, segments.py)
    assert rim_band(cavity) == cavity.band > 0.0 and rim_band(placed) == 0.0
    return cavity, cavity_fields(cavity, pitch=PITCH, margin=3e-3)


def test_the_cap_rounds_below_the_skull_plane_within_the_band(smoothed_cylinder):
    """The premise: the smoothed cap's crossings near the rim lie below the fitted plane, deeper than the
    simulation's own half-voxel snap (25 um), and within the band the planner found."""
    cavity, _ = smoothed_cylinder
    ring = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
    starts = np.column_stack([5.5e-3 * np.cos(ring), 5.5e-3 * np.sin(ring), np.full(32, -0.02)])
    locs, idx, _ = cavity.local_mesh.ray.intersects_location(starts, np.tile([0.0, 0.0, 1.0], (32, 1)), multiple_hits=True)
    top = np.array([locs[idx == i, 2].max() for i in range(32)])
    sliver = cavity.skull_height(starts[:, 0], starts[:, 1]) - top
    assert np.all(sliver > 2.5e-5) and np.all(sliver < cavity.band), (sliver, cavity.band)


def test_where_the_planner_has_the_shaft_clear_the_simulation_finds_no_contact(smoothed_cylinder):
    cavity, fields = smoothed_cylinder
    radii = np.array([4.4e-3, 4.8e-3, 5.0e-3, 5.4e-3, 5.6e-3])  # the shaft's axis, the burr's top on the opening plane
    centres = np.column_stack([radii, np.zeros_like(radii), np.full_like(radii, -TOOL.burr_radius)])
    down = np.tile([0.0, 0.0, -1.0], (len(radii), 1))  # z_e towards the tip: the shaft stands up from the burr
    planner, _ = shaft_clearances(fields, TOOL, centres, down, 13)
    scene = CutScene(
        cavity.vertices, cavity.faces, cavity.rotation, cavity.opening_centre, np.asarray(cavity.skull, dtype=float), (),
        np.array([TOOL.burr_radius, TOOL.shaft_radius, TOOL.shaft_length, 0.5, 1e-3, 3e-3, 0.05]), np.array([-1e-3]),
        rim_band(cavity),
    )  # fmt: skip
    depth = np.array(
        [
            simulate_cut(scene, np.zeros(1), cavity.to_world(c[None]), down[:1] @ cavity.rotation.T, voxel=5e-5).max_shaft_depth
            for c in centres
        ]
    )
    clear, inside = planner > FIELD_ACCURACY, planner < -FIELD_ACCURACY
    assert clear.sum() >= 3 and inside.sum() >= 1, planner  # the poses span both sides of the rim
    assert np.all(depth[clear] == 0.0), (planner, depth)  # exact: no column of bone met at all
    assert np.all(depth[inside] > 0.0), (planner, depth)  # the simulation is not made blind to the rim
    # and where it touches, as deep as the planner says, to the fields' accuracy
    assert np.all(depth <= np.maximum(-planner, 0.0) + FIELD_ACCURACY), (planner, depth)


def test_the_planners_voxels_and_the_simulations_columns_apply_the_same_rule():
    """A flat cap 0.1 mm below the plane over a disc: the crossing is within a 0.15 mm band, so both models take the
    cavity up to the plane (no sliver of bone); with a 0.05 mm band both keep the sliver."""
    disc = trimesh.creation.cylinder(radius=3e-3, height=4e-3, sections=64)
    disc.apply_translation([0.0, 0.0, -2e-3 - 1e-4])  # top at -0.1 mm
    grid = Grid(np.array([-4e-3, -4e-3, -4.95e-3]), 1e-4, (81, 81, 51))  # a layer at -0.05 mm
    z = grid.axis(2)
    sliver = (z > -1e-4) & (z < 0.0)
    assert sliver.any()
    for band, taken in ((1.5e-4, True), (5e-5, False)):
        inside = occupancy(disc, grid, (np.zeros(3), band))
        assert inside[40, 40, sliver].all() == taken and not inside[0, 0, :].any()
        crossings = np.array([-4.1e-3, -1e-4])
        snapped = snap_to_skull(crossings.copy(), np.zeros(2), band)
        assert (snapped[1] == 0.0) == taken and snapped[0] == crossings[0]
