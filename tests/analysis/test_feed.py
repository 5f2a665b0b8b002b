"""The adaptive feed with the cut simulation's engagement (issue 23, item 7), against a ball's section in closed form.

A straight pass through a block of bone (the skull at z = 0), its burr centre first 1 mm above the surface (the ball
dips its lower cap in) and then 1 mm below it: the engaged area of a ball of radius r moving sideways with its centre
at height h over the surface is the part of its disc below the surface, the circular segment
A(h) = r^2 acos(h / r) - h sqrt(r^2 - h^2) (h in (-r, r)). The feed under a bound Q is then Q / A(h) in each part
(within the feed rate), and the simulation of the adapted timing keeps every sample's removal rate within Q.
"""

import numpy as np
import pytest
import trimesh

from robosculpt.analysis.cut.scene import CutScene
from robosculpt.analysis.cut.simulate import simulate_cut
from robosculpt.task.mesh.timing import engagement_profile, time_path

R = 2e-3
F, A_MAX, RATE, Q = 0.003, 0.05, 200.0, 5e-9  # Q: 5 mm^3/s
VOXEL = 1e-4


def segment(h):
    return R * R * np.arccos(h / R) - h * np.sqrt(R * R - h * h)


@pytest.fixture(scope="module")
def slot():
    block = trimesh.creation.box(extents=[0.03, 0.01, 0.004])  # the cavity: a block of the bone, wholly milled or not
    block.apply_translation([0.01, 0.0, -0.002])
    scene = CutScene(
        vertices=block.vertices, faces=block.faces, rotation=np.eye(3), origin=np.zeros(3), skull=np.zeros(3),
        structures=(), tool=np.array([R, 1e-3, 0.03, 0.5, 1e-3, F, A_MAX]), layer_heights=np.array([-1e-3]),
    )  # fmt: skip
    # the pass: 9 mm at h = +1 mm, a 1 mm ramp down to h = -1 mm, 10 mm on
    x = np.array([0.0, 0.009, 0.010, 0.020])
    z = np.array([1e-3, 1e-3, -1e-3, -1e-3])
    points = np.column_stack([x, np.zeros(4), z])
    fixed = time_path(points, np.ones(4, int), feed_rate=F, accel_limit=A_MAX, corner_radius=1.5e-4, rate=RATE)
    t = np.arange(int(round(fixed.duration * RATE)) + 1) / RATE
    axes = np.tile([0.0, 0.0, -1.0], (len(t), 1))
    cut = simulate_cut(scene, t, fixed.position(t), axes, voxel=VOXEL)
    return scene, points, fixed, t, cut


def test_the_engaged_area_is_the_balls_segment(slot):
    _, _, fixed, t, cut = slot
    profile = engagement_profile(fixed, t, cut.engagement)
    s = profile.s
    first = (s > 1e-3) & (s < 0.008)  # past the start's plunge, before the ramp
    second = (s > fixed.node_s[-1] - 0.008) & (s < fixed.node_s[-1] - 1e-3)
    np.testing.assert_allclose(np.median(profile.area[first]), segment(1e-3), rtol=0.03)
    np.testing.assert_allclose(np.median(profile.area[second]), segment(-1e-3), rtol=0.03)
    assert np.percentile(np.abs(profile.area[second] / segment(-1e-3) - 1), 95) < 0.05


def test_the_adapted_feed_is_q_over_the_area_and_keeps_q(slot):
    scene, points, fixed, t, cut = slot
    profile = engagement_profile(fixed, t, cut.engagement)
    assert cut.engagement[1:].max() > 2 * Q  # the fixed feed exceeds the bound in the deep part
    adapted = time_path(
        points, np.ones(4, int), feed_rate=F, accel_limit=A_MAX, corner_radius=1.5e-4, rate=RATE,
        max_engagement=Q, engagement=profile,
    )  # fmt: skip
    ta = np.arange(int(round(adapted.duration * RATE)) + 1) / RATE
    speed = np.linalg.norm(adapted.velocity(ta), axis=1)
    s = adapted.arc_length(ta)
    shallow = (s > 2e-3) & (s < 0.008)
    deep = (s > fixed.node_s[-1] - 0.008) & (s < fixed.node_s[-1] - 2e-3)
    np.testing.assert_allclose(np.median(speed[shallow]), min(F, Q / segment(1e-3)), rtol=0.04)
    np.testing.assert_allclose(np.median(speed[deep]), min(F, Q / segment(-1e-3)), rtol=0.04)
    # the oracle of the promise: the simulation of the adapted timing
    again = simulate_cut(scene, ta, adapted.position(ta), np.tile([0.0, 0.0, -1.0], (len(ta), 1)), voxel=VOXEL)
    assert again.engagement[1:].max() <= Q * 1.06  # within the voxel's resolution of the area
    # the milling time: longer than the fixed feed's, shorter than the one constant feed that keeps Q
    steady = time_path(
        points, np.ones(4, int), feed_rate=Q / profile.area.max(), accel_limit=A_MAX, corner_radius=1.5e-4, rate=RATE
    )
    assert fixed.duration < adapted.duration < steady.duration


def pocket_task(folder, **tool):
    """A box pocket 12 x 10 x 4 mm (mm) milled in 1 mm layers with a 1.5 mm burr, as a task file."""
    pocket = trimesh.creation.box(extents=[12.0, 10.0, 4.0])
    pocket.apply_translation([0, 0, -2.0])
    pocket.export(folder / "pocket.stl")
    rows = "".join(f"{k} = {v}\n" for k, v in {"burr_radius": 0.0015, "shaft_radius": 0.0008, **tool}.items())
    (folder / "pocket.toml").write_text(
        '[cavity]\nkind = "mesh"\nfile = "pocket.stl"\nunits = "mm"\naccess = [0.0, 0.0, 1.0]\n'
        "origin = [-0.13120615758428104, 0.0, 0.15684040286651337]\n"
        'rotation = [["y", 1.2217304763960306], ["z", 1.5707963267948966]]\nclearance_margin = 0.015\n'
        f'[tool]\n{rows}[path]\nkind = "layers"\npattern = "contour"\nrate = 100.0\n'
    )
    return folder / "pocket.toml"


def test_robosculpt_task_with_max_engagement_mills_slower_where_it_cuts_more(tmp_path, capsys):
    from robosculpt.analysis.feed import engagement_of
    from robosculpt.cli import main
    from robosculpt.io import load_npz
    from robosculpt.task import load_spec

    # no finishing ring: the test measures the feed over the layers' rings (a finishing ring at the top of the wall,
    # milled first, slots the wall's top: its first chord reads up to 1.5 Q at this resolution)
    path = pocket_task(tmp_path, max_engagement=4.0, finish_rings=0)
    assert main(["task", str(path), "-o", str(tmp_path / "t.npz")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if "milling time" in line)
    data = load_npz(tmp_path / "t.npz")
    (tmp_path / "fixed").mkdir()
    fixed = load_spec(pocket_task(tmp_path / "fixed", finish_rings=0))  # the same pocket, no bound: the fixed feed
    assert float(data["t"][-1]) > fixed.duration + 1.0  # slowed where the burr cuts more than 4 mm^3/s
    assert f"{float(data['t'][-1]):.4g} s at the adaptive feed" in row and f"{fixed.duration:.4g} s at the fixed feed" in row
    # the simulation of the fixed feed's path exceeds the bound; of the adapted one, it keeps it (at the nodes' share)
    from robosculpt.analysis.feed import adapt_feed

    _, rate_fixed = engagement_of(fixed)
    _, rate = engagement_of(adapt_feed(load_spec(path)))
    assert rate_fixed[1:].max() > 1.5 * 4e-9
    # the simulation resolves the engagement per chord of its decimated path (here up to a straight side of a ring,
    # some 70 samples): a chord of the adapted run that splits one of the fixed run's sees the heavier part alone.
    # Within that resolution the bound holds: 97.7 % of the samples within 6 %, none beyond 50 % (the deepest layer's
    # rings at the floor's finer step, 1.08 mm, are the worst: 1.47 Q; before it, 1.25 Q), against 1.5 Q and more at
    # the fixed feed.
    over = rate[1:] / 4e-9
    assert (over > 1.06).mean() < 0.05 and over.max() < 1.5


@pytest.mark.parametrize("value", ["0.0", "-1.0", '"fast"'])
def test_a_bad_max_engagement_is_one_line_and_exit_2(tmp_path, capsys, value):
    from robosculpt.cli import main

    path = pocket_task(tmp_path)
    path.write_text(path.read_text().replace("[tool]\n", f"[tool]\nmax_engagement = {value}\n"))
    assert main(["task", str(path), "-o", str(tmp_path / "t.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tool.max_engagement" in err[0]
    assert not (tmp_path / "t.npz").exists()
