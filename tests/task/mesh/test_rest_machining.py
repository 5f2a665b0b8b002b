"""Plans that keep their margins on exact geometry and leave what they cannot reach (issue 23).

Oracles: the held-out-style cavities' own closed forms (tests/oracles/cavities.py: signed distances of the
cavity and the nerve, the exact opening), trimesh's exact distances to the written file's mesh
(tests/oracles/exact_plan.py), and trimesh's exact volume of a solid cut by a plane; never the planner's fields.
"""

import numpy as np
import pytest
import trimesh
from oracles import cavities
from oracles.exact_plan import ExactBone, analytic_judge
from oracles.task_docs import layered_doc

from robosculpt import schema
from robosculpt.errors import InvalidInput
from robosculpt.task import load_spec, spec_from_dict

#: The goal: the burr's ball inside the cavity to within this (m), on exact geometry.
OVERCUT = 5e-5


def test_a_nerve_nearer_the_wall_than_its_margin_is_planned_around(tmp_path):
    """Before: the nerve 0.25 mm from the wall (margin 0.4 mm) was reached to -0.12 mm and the task refused."""
    made = cavities.nerve_pocket(tmp_path)
    spec = load_spec(made.toml)
    task = spec.sample()  # accepted: it raises otherwise
    pick = np.arange(0, task.n, 4)
    exact = analytic_judge(made, spec, task, pick)
    assert exact["critical"] >= 0.0, exact["critical"]  # the nerve's closed form, burr and shaft
    assert exact["overcut"] <= OVERCUT, exact["overcut"]
    left = task.extras[schema.LAYER_LEFT]
    critical = left[:, schema.LEFT_CAUSES.index("critical")]
    assert critical.max() > 0.0  # what it left for the nerve is said, at the layers over it
    assert critical[0] == 0.0  # and not at the top, 6 mm above it


@pytest.mark.parametrize("name", ["bowl", "l_pocket"])
def test_the_burr_stays_inside_the_cavity_on_exact_geometry(name, tmp_path):
    """Before: the bowl's label map was overcut 0.235 mm (the ball's erosion sampled at 9 heights)."""
    made = cavities.ALL[name](tmp_path)
    spec = load_spec(made.toml)
    task = spec.sample()
    pick = np.arange(0, task.n, 3)
    bone = ExactBone(spec)  # the written file's mesh: what the planner was given
    overcut = spec.tool.burr_radius - bone.distance(spec.cavity.to_local(task.p[pick]))
    assert overcut.max() <= OVERCUT, overcut.max()


@pytest.mark.parametrize("name", ["two_lobes_mesh", "undercut"])
def test_the_shaft_clears_the_bone_on_exact_geometry(name, tmp_path):
    """Before: the two lobes refused (the shaft in the bone, -0.86 mm reported, -0.05 mm exact); the undercut
    refused once the burr kept to its exact region (the axes' smoothing blended the shaft 0.04 mm into the neck)."""
    made = cavities.ALL[name](tmp_path)
    spec = load_spec(made.toml)
    task = spec.sample()
    pick = np.arange(0, task.n, 25)
    exact = analytic_judge(made, spec, task, pick)
    assert exact["shaft"] >= 0.0, exact["shaft"]
    assert exact["overcut"] <= OVERCUT, exact["overcut"]
    assert task.extras[schema.SHAFT_CLEARANCE].min() >= 0.0


def test_the_hourglass_is_milled_above_its_waist_and_says_what_is_left(tmp_path):
    """Before: refused ("narrows below the burr's diameter"). The chamber below a 2 mm waist is left, its volume
    reported: trimesh's exact volume of the solid below the deepest burr's reach."""
    outline = [(0.0, 0.0), (8.0, 0.0), (8.0, -3.0), (1.0, -4.0), (1.0, -5.0), (8.0, -6.0), (8.0, -12.0), (0.0, -12.0)]
    from shapely.geometry import Polygon

    solid = trimesh.creation.revolve(np.asarray(Polygon(outline).exterior.coords)[:-1][:, [0, 1]], sections=64)
    solid.export(tmp_path / "waist.stl")
    spec = spec_from_dict(layered_doc(tmp_path / "waist.stl"), "waist")
    tp = spec.layer_plan.toolpath
    reach = (tp.heights[-1] - spec.tool.burr_radius) * 1e3  # mm, the access frame's origin on the opening plane
    assert -5.0 < reach < -2.5  # it milled down into the waist
    below = trimesh.intersections.slice_mesh_plane(solid, [0, 0, -1], [0, 0, reach], cap=True)
    assert tp.unreached * 1e9 == pytest.approx(abs(below.volume), rel=0.03)  # mm^3 (revolve winds it inside out)


def test_nothing_to_mill_is_refused_naming_why(tmp_path):
    """A 4.6 mm hole for a 4 mm burr on a shaft as wide: the burr fits, no axis keeps the shaft off the wall."""
    hole = trimesh.creation.cylinder(radius=2.3, height=6.0, sections=96)
    hole.apply_translation([0.0, 0.0, -3.0])
    hole.export(tmp_path / "hole.stl")
    spec = spec_from_dict(layered_doc(tmp_path / "hole.stl", burr_radius=0.002, shaft_radius=0.002), "hole")
    with pytest.raises(InvalidInput, match="nothing can be milled.*shaft") as err:
        _ = spec.layer_plan
    assert err.value.field == "tool.shaft_radius"


def test_robosculpt_task_prints_what_it_left(tmp_path, capsys):
    from robosculpt.cli import main

    made = cavities.nerve_pocket(tmp_path)
    assert main(["task", str(made.toml), "-o", str(tmp_path / "t.npz")]) == 0
    out = capsys.readouterr().out
    assert "left in layer" in out and "critical" in out
    with np.load(tmp_path / "t.npz") as data:
        assert data[schema.LAYER_LEFT].shape[1] == len(schema.LEFT_CAUSES)
