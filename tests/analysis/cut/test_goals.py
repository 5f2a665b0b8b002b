"""Issue 23's goals on the held-out cavities (made outside the planner, tests/oracles/cavities.py) and the shipped
mastoid: plan, track with the IK, simulate the achieved path at 0.05 mm, and judge it twice, by the cut file and by
the cavity's exact geometry (its analytic signed distance or its reference mesh): uncut share of what is reachable
<= 5 %, overcut <= 0.1 mm, every critical margin kept, the shaft never cutting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from oracles import cavities

from robosculpt.cli import main

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("held_out_goals")]

#: The goals of issue 23 (m, share).
MAX_OVERCUT = 1e-4
MAX_UNCUT_OF_REACHABLE = 0.05

CASES = {
    "undercut": cavities.undercut,
    "nerve_pocket": cavities.nerve_pocket,
    "tilted_ellipsoid": cavities.tilted_ellipsoid,
    "two_lobes_mesh": lambda f: cavities.two_lobes(f, "mesh"),
}


def _plan_track_simulate(toml: str, folder: Path) -> dict[str, np.ndarray]:
    run, cut = folder / "run.npz", folder / "cut.npz"
    assert main(["ik", toml, "-o", str(run)]) == 0
    code = main(["simulate", str(run), "--voxel", "5e-5", "-o", str(cut)])
    data = dict(np.load(cut))
    assert code == 0, f"simulate exited {code}: overcut {float(data['max_overcut']) * 1e3:.3f} mm"
    return data


def _exact_depth_into_wall(made: cavities.Made, centres_world: np.ndarray, radius: float) -> np.ndarray:
    """How deep (m) each burr ball reaches beyond the exact cavity's wall: r + sdf(c) (sdf < 0 inside)."""
    local = cavities.to_file(centres_world)
    if made.sdf is not None:
        sdf_mm = made.sdf(local)
    else:
        sdf_mm = -trimesh.proximity.signed_distance(made.mesh, local)  # trimesh: + inside
    return radius + sdf_mm * 1e-3


@pytest.mark.parametrize("name", sorted(CASES))
def test_held_out_cavity_meets_the_goals(name: str, tmp_path: Path) -> None:
    made = CASES[name](tmp_path)
    cut = _plan_track_simulate(str(made.toml), tmp_path)
    radius = float(cut["tool_dims"][0])
    assert float(cut["max_overcut"]) <= MAX_OVERCUT
    assert float(cut["uncut_reachable_fraction"]) <= MAX_UNCUT_OF_REACHABLE
    assert float(cut["max_shaft_depth"]) == 0.0 and np.isinf(float(cut["shaft_first_time"]))
    depth = _exact_depth_into_wall(made, cut["burr_centre"], radius)
    assert depth.max() <= MAX_OVERCUT  # the exact geometry agrees: no ball reaches 0.1 mm beyond the wall
    # the simulation's overcut against the exact one: within a voxel and a half
    assert abs(float(cut["max_overcut"]) - max(depth.max(), 0.0)) <= 1.5 * float(cut["voxel"])
    for (cname, _mesh, margin, sdf), least in zip(made.critical, cut["min_critical_distance"], strict=True):
        exact = sdf(cavities.to_file(cut["burr_centre"])) * 1e-3 - radius
        assert exact.min() >= margin, cname
        assert least >= margin and abs(least - exact.min()) <= 1.5 * float(cut["voxel"])


def test_mastoid_meets_the_goals(tmp_path: Path) -> None:
    cut = _plan_track_simulate("mastoid", tmp_path)
    assert float(cut["max_overcut"]) <= MAX_OVERCUT
    assert float(cut["uncut_reachable_fraction"]) <= MAX_UNCUT_OF_REACHABLE
    assert float(cut["max_shaft_depth"]) == 0.0
    assert np.all(cut["min_critical_distance"] >= cut["critical_margins"])
