"""The opening and the first layer on cavities made outside the planner (issue 23), against their exact geometry.

Oracles: the closed-form outlines of :mod:`tests.oracles.cavities` (discs, ellipses, the L polygon, the conic section
of a tilted ellipsoid), the label maps' own voxels read back by nibabel (the area of the top layer of labelled voxels,
counted), and trimesh's exact geometry of the shipped mastoid's STL for its NIfTI twin.
"""

import functools
import math
import re
from dataclasses import replace

import nibabel as nib
import numpy as np
import pytest
import shapely
import trimesh
from shapely import affinity

from robosculpt._resources import preset_path
from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec
from robosculpt.task.mesh.distance_field import Grid, occupancy
from robosculpt.task.mesh.layers import plan_layers
from tests.oracles import cavities, nearest_faces

SHIFTS = (0.0, 0.25, 0.5, 0.75)


def found_opening(spec):
    """The planner's opening in the file's frame (shapely, mm): the access frame is the file's turned by the
    placement's rotation, about o_b (access = the file's z)."""
    o_b = cavities.to_file(spec.cavity.opening_centre[None])[0]
    return affinity.scale(affinity.translate(spec.cavity.opening, o_b[0] * 1e-3, o_b[1] * 1e-3), 1e3, 1e3, origin=(0, 0)), o_b


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("cavities")


@functools.cache
def bowl(folder, shift):
    """The bowl written and read once a grid shift (the tool is replaced, not rewritten)."""
    made = cavities.bowl(folder, shift)
    return made, load_spec(made.toml)


def test_the_factory_is_its_closed_forms(folder):
    """The oracle itself: the two lobes' opening is 2 pi R^2 less the lens (148.9 mm^2), the reference meshes hold the
    volume that the exact containment gives on a seeded Monte Carlo sample, and a label map's cap lies on its voxels'
    faces (within half a voxel of z = 0)."""
    made = cavities.two_lobes(folder, "mesh")
    lens = 2 * 25 * math.acos(0.8) - 4 * math.sqrt(100 - 64)
    assert made.opening.area == pytest.approx(2 * math.pi * 25 - lens, rel=1e-4)
    rng = np.random.default_rng(23)
    for made in (made, cavities.tilted_ellipsoid(folder), cavities.undercut(folder)):  # noqa: B020
        lo, hi = made.mesh.bounds
        pts = rng.uniform(lo, hi, (40_000, 3))
        share = made.inside(pts).mean()
        box = float(np.prod(hi - lo))
        sigma = math.sqrt(share * (1 - share) / len(pts)) * box
        assert abs(made.mesh.volume - share * box) < 4 * sigma, made.name
    for s in SHIFTS:
        made, _ = bowl(folder, s)
        assert abs(made.cap) <= 0.125 + 1e-12 and made.voxel == (0.25, 0.25, 0.25)


OPENINGS = {  # name: (the area's relative tolerance, the outline's Hausdorff bound, mm)
    "two_lobes_mesh": (0.005, 0.02),  # the boolean of 96-gons
    "two_lobes_mc": (0.005, 0.2),  # marching cubes at 0.3 mm: the cusp is cut by a pitch
    "two_lobes_label": (0.01, 0.26),  # 0.25 mm voxels: the cusp by a voxel
    "l_pocket": (1e-6, 1e-3),  # exact: the cap's outline
    "undercut": (0.002, 0.01),  # the neck: a 128-gon
    "nerve_pocket": (0.003, 0.02),  # a clipped icosphere
    "tilted_ellipsoid": (0.005, 0.16),  # 0.3 x 0.25 mm voxels: half the larger
}


@pytest.mark.parametrize("name", sorted(OPENINGS))
def test_the_opening_is_the_exact_outline(folder, name):
    """The opening found on each file is one piece whose area and outline match the exact shape's; before, a section
    1e-8 m below the cap gave 135 mm^2 (marching cubes) and 106 mm^2 in 7 pieces (NIfTI) for 148.9 mm^2, 152 mm^2 in 8
    pieces for the nerve pocket's 188.5, and 7.65 mm^2 for the tilted ellipsoid's 135.8."""
    made = cavities.ALL[name](folder)
    spec = load_spec(made.toml)
    found, o_b = found_opening(spec)
    exact = made.opening
    rel, bound = OPENINGS[name]
    assert len(spec.cavity.opening.geoms if hasattr(spec.cavity.opening, "geoms") else [spec.cavity.opening]) == 1
    assert found.area == pytest.approx(exact.area, rel=rel)
    assert shapely.hausdorff_distance(found.boundary, exact.boundary, densify=0.05) < bound
    assert abs(o_b[2] - made.cap) < 0.01  # the opening plane is the file's cap (marching cubes: 1.7e-3 mm below)


def top_voxel_area(path):
    """The area (mm^2) of the top layer of labelled voxels, counted from the file by nibabel (z is the third axis)."""
    image = nib.load(str(path))
    labels, affine = np.asarray(image.dataobj) > 0, image.affine
    layers = np.flatnonzero(labels.any(axis=(0, 1)))
    top = layers[np.argmax(affine[2, 2] * layers + affine[2, 3])]
    return labels[:, :, top].sum() * abs(affine[0, 0] * affine[1, 1])


@pytest.mark.parametrize("shift", SHIFTS + ((0.0, 0.0, 0.5), (0.5, 0.25, 0.75)))
def test_a_label_maps_opening_is_its_top_voxels_wherever_the_grid_falls(folder, shift):
    """The 18 x 12 mm bowl at 0.25 mm voxels, its grid shifted by a share of a voxel: the opening holds the top voxel
    layer's area (0.03 % measured; the voxels' own area moves by 1 % with the grid) and its outline is within half a
    voxel of the exact ellipse. Before, the shifts 0.25 and 0.5 gave 42.8 and 101.3 mm^2 for about 169.7."""
    made, spec = bowl(folder, shift)
    found, _ = found_opening(spec)
    assert found.area == pytest.approx(top_voxel_area(made.file), rel=2e-3)
    assert found.area == pytest.approx(made.opening.area, rel=0.01)
    assert shapely.hausdorff_distance(found.boundary, made.opening.boundary, densify=0.05) < 0.126


def test_the_tilted_ellipsoids_opening_is_its_top_voxels(folder):
    made = cavities.tilted_ellipsoid(folder)
    found, _ = found_opening(load_spec(made.toml))
    assert found.area == pytest.approx(top_voxel_area(made.file), rel=2e-3)


@pytest.mark.parametrize("name", ["two_lobes_label", "two_lobes_mc", "tilted_ellipsoid"])
def test_a_vertical_axis_over_every_burr_centre_crosses_inside_the_opening(folder, name):
    """Issue 23, item 4: on voxel-derived rims the opening came out smaller than the section below it and the axis was
    judged to cross the opening plane outside it (d_cl <= 0, 4.15) where the burr fits. Every centre of the layered
    path, with the axis straight along the access, crosses within the opening by at least the burr's radius less the
    rim's chamfer (the path keeps r from the wall)."""
    made = cavities.ALL[name](folder)
    spec = load_spec(made.toml)
    cav = spec.cavity
    tp = plan_layers(cav, spec.tool, spec.pattern, spec.corner_radius / 3)
    pts = cav.to_world(tp.points[tp.layer > 0])
    d_cl, _ = cav.rim_clearance(pts, np.tile(-cav.z_axis, (len(pts), 1)))
    assert d_cl.min() > spec.tool.burr_radius - 2 * cav.band - 1e-5, d_cl.min()


BURRS, LAYERS = (0.0015, 0.002), (0.0008, 0.0009, 0.001)


@pytest.mark.parametrize("burr", BURRS)
@pytest.mark.parametrize("layer", LAYERS)
def test_the_first_layer_does_not_depend_on_where_the_grid_falls(folder, burr, layer):
    """Issue 23, item 6: the bowl at 0.25 mm voxels was refused at some grid placements (the burr 'does not fit the
    first layer') and planned at others. At every shift, burr and layer depth the layers are planned, and the first
    layer's burr region matches the exact bowl's (the intersection over the ball's heights of the exact ellipses eroded
    by the ball's slice) to within the voxel's half times the region's perimeter."""
    first = []
    for s in SHIFTS:
        made, spec = bowl(folder, s)
        tool = replace(spec.tool, burr_radius=burr, layer_depth=layer, finish_rings=0)  # the first layer, no ring above
        tp = plan_layers(spec.cavity, tool, spec.pattern, spec.corner_radius / 3)
        assert tp.heights[0] == pytest.approx(-layer)
        first.append(tp.regions[0].area * 1e6)
        h = made.cap - layer * 1e3  # the first layer, in the file's frame (mm): below the label map's cap
        exact = None
        for dz in np.linspace(-burr * 1e3, burr * 1e3, 41):
            z = min(h + dz, min(made.cap, 0.0) - 1e-9)
            shrunk = made.section(z).buffer(-math.sqrt(max((burr * 1e3) ** 2 - dz * dz, 0.0)))
            exact = shrunk if exact is None else exact.intersection(shrunk)
        assert abs(first[-1] - exact.area) < 0.125 * exact.length + 1.0, (s, first[-1], exact.area)
    assert max(first) - min(first) < 0.06 * max(first), first


@pytest.mark.slow
@pytest.mark.parametrize(("burr", "layer"), [(0.002, 0.001), (0.0015, 0.0008)])
def test_the_bowls_coverage_does_not_depend_on_where_the_grid_falls(folder, burr, layer):
    """The whole task (path, axes, clearances) at every shift: all planned, the volume within the burr's reach of an
    independent 0.25 mm grid of the exact bowl within 1.5 points of each other (measured: 94.5-95.2 % and 95.0-95.6 %)."""
    shares = []
    for s in SHIFTS:
        made, spec = bowl(folder, s)
        # no finishing rings: what the grid's placement could change is the opening and the layers' regions; the
        # rings would add the same wall passes at every shift, and double the planning
        spec = replace(spec, tool=replace(spec.tool, burr_radius=burr, layer_depth=layer, finish_rings=0))
        task = spec.sample()
        axes = [np.arange(-9.0, 9.0, 0.25) + 0.125, np.arange(-6.0, 6.0, 0.25) + 0.125, np.arange(-8.0, 0.0, 0.25) + 0.125]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        voxels = grid[made.inside(grid)]
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(cavities.to_file(task.p)).query(voxels, distance_upper_bound=burr * 1e3)
        shares.append(float(np.isfinite(dist).mean()))
    assert min(shares) > 0.9 and max(shares) - min(shares) < 0.015, shares


def test_a_refusal_says_what_did_not_fit_where(folder):
    """The message names the layer and its depth, the section that is too narrow, its widest circle and the ball's
    slice there; the exact bowl at 2.55 mm deep is 12 sqrt(1 - (2.55 / 8)^2) = 11.37 mm across."""
    _, spec = bowl(folder, 0.0)

    def refusal(**tool):
        with pytest.raises(InvalidInput) as info:
            plan_layers(spec.cavity, replace(spec.tool, **tool), spec.pattern, spec.corner_radius / 3)
        assert info.value.index == 1
        return info.value

    err = refusal(burr_radius=0.0062)
    assert err.field == "tool.burr_radius"
    text = r"first layer at depth 1 mm: the section at depth 2\.5\d* mm holds a circle 11\.[34]\d* mm across at most, "
    assert re.search(text + r"the burr's ball is 12\.\d mm across there \(its diameter 12\.4 mm\)", str(err)), str(err)
    err = refusal(burr_radius=0.007, layer_depth=0.004)
    assert re.search(r"the burr's ball reaches depth 9\.\d+ mm, below the cavity's bottom \(8 mm\)", str(err)), str(err)
    err = refusal(burr_radius=0.0045, layer_depth=0.0085)
    assert "the cavity is only 8 mm deep" in str(err) and err.field == "tool.layer_depth"


@pytest.mark.parametrize("noise", [1e-18, -1e-18, 0.0])
def test_a_voxel_centre_level_with_a_flat_cap_is_inside(noise):
    """A field voxel whose centre lies on the cap (a label map's cap on the fields' lattice) was bone or cavity by the
    sign of a 1e-18 m rounding: the opening's whole layer became bone and the shaft 'touched' it everywhere."""
    box = trimesh.creation.box(bounds=[[-2e-3, -2e-3, -3e-3], [2e-3, 2e-3, 0.0]])
    grid = Grid(np.array([-2.9e-3, -2.9e-3, -4e-3 + noise]), 2e-4, (30, 30, 25))  # z = 0 is the 21st centre
    inside = occupancy(box, grid)
    assert grid.axis(2)[20] == pytest.approx(0.0, abs=1e-15)
    assert inside[5:25, 5:25, 20].all() and not inside[:, :, 21].any() and inside[5:25, 5:25, 6:20].all()


def test_the_shipped_mastoids_nifti_opens_like_its_stl(tmp_path):
    """The preset's alternative (kind = "label", mastoid/cavity.nii.gz) has the STL's opening: area within 1 %, outline
    within half a voxel (0.125 mm) of the STL's."""
    text = preset_path("mastoid").read_text()
    data = (preset_path("mastoid").parent / "mastoid").as_posix()
    label = text.replace('kind = "mesh"', 'kind = "label"').replace('"mastoid/cavity.stl"', f'"{data}/cavity.nii.gz"')
    (tmp_path / "label.toml").write_text(label.replace('"mastoid/nerve.stl"', f'"{data}/nerve.stl"'))
    stl, nii = load_spec("mastoid").cavity, load_spec(tmp_path / "label.toml").cavity
    a, b = stl.opening, affinity.translate(nii.opening, *(nii.opening_centre - stl.opening_centre) @ stl.rotation[:, :2])
    assert b.area == pytest.approx(a.area, rel=0.01)
    assert shapely.hausdorff_distance(a.boundary, b.boundary, densify=0.25) < 1.3e-4


@pytest.mark.slow
def test_the_shipped_mastoids_nifti_plans_like_its_stl(tmp_path):
    """Planned through its NIfTI the mastoid keeps the STL's coverage within 2.5 points (measured 95.9 % against 96.7 %
    with the opening fixed; 94.3 % against 96.3 % once the regions are also held to the exact wall, issue 23).
    Its burr centres come to 1.83 mm of the STL's wall (0.17 mm inside the burr's radius: the label map's surface is
    half a voxel from the smooth one, and the planner erodes the NIfTI's); held here within a voxel, 0.25 mm. The
    overcut this leaves is issue 23's simulation's to judge."""
    text = preset_path("mastoid").read_text()
    data = (preset_path("mastoid").parent / "mastoid").as_posix()
    label = text.replace('kind = "mesh"', 'kind = "label"').replace('"mastoid/cavity.stl"', f'"{data}/cavity.nii.gz"')
    (tmp_path / "label.toml").write_text(label.replace('"mastoid/nerve.stl"', f'"{data}/nerve.stl"'))
    stl, nii = load_spec("mastoid"), load_spec(tmp_path / "label.toml")
    p_stl, p_nii = stl.sample().p, nii.sample().p
    assert abs(stl.coverage(p_nii) - stl.coverage(p_stl)) < 0.025
    cav = stl.cavity
    wall = cav.local_vertices[cav.faces][:, :, 2].min(axis=1) < -2e-5  # the STL's wall, its cap left out
    _, dist, _ = nearest_faces.closest_point(trimesh.Trimesh(cav.vertices, cav.faces[wall]), p_nii[::20])
    assert dist.min() > stl.tool.burr_radius - 2.5e-4, dist.min()
