import copy
import sys

import numpy as np
import pytest

from robosculpt.errors import InfeasibleTask, InvalidInput
from robosculpt.model import rot_x, rot_y, rot_z
from robosculpt.task import (
    Cone,
    OrientationLaw,
    Raster,
    SideToSide,
    Spiral,
    TaskSpec,
    UpAndDown,
    forward_difference_omega,
    preset_path,
    spec_from_dict,
)

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

R_S = rot_y(7 * np.pi / 18) @ rot_z(np.pi / 2)


def _doc(name="task1"):
    with preset_path(name).open("rb") as fh:
        return tomllib.load(fh)


def test_cone_derived_quantities(task1_spec):
    c = task1_spec.cone
    assert np.allclose(c.rotation, R_S, atol=1e-15)
    # o_b lies on the cone's axis, hbar_s = 20 mm above o_s
    assert np.allclose(c.to_section(c.opening_centre), [0.0, 0.0, 0.020], atol=1e-15)
    v, f = c.mesh(32)
    sec = c.to_section(v[:-1])  # the last vertex is the centre of the section disc
    r = np.hypot(sec[:, 0], sec[:, 1])
    depth = c.section_depth - sec[:, 2]
    # the preset's cavity: r_b = 30 mm at the opening, r_s = 20 mm 20 mm deeper, the wall meets the axis at h_c = 60 mm
    for d, radius in ((0.0, 0.030), (0.020, 0.020), (0.060, 0.0)):
        ring = np.abs(depth - d) < 1e-12
        assert ring.sum() == 32 and np.allclose(r[ring], radius, atol=1e-12)
    # (4.21): the clearance sphere about o_s passes c_cl = 5 mm outside every point of the opening's rim
    rim = v[:-1][np.abs(depth) < 1e-12]
    assert np.allclose(np.linalg.norm(rim - c.origin, axis=1) + 0.005, c.sphere_radius, atol=1e-12)
    assert f.max() < len(v)


def test_rotations_are_rotations(task1, task2):
    for task in (task1, task2):
        R = task.R
        err = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max()
        assert err < 1e-12
        assert np.abs(np.linalg.det(R) - 1).max() < 1e-12


def test_zero_angles_point_into_section(task1_spec):
    spec = TaskSpec(task1_spec.cone, task1_spec.path, OrientationLaw(0.0, 0.0, np.pi / 6, 0.0), 800.0)
    s = spec.evaluate(np.linspace(0, 60, 7))
    assert np.abs(s.R[:, :, 2] + spec.cone.z_axis).max() < 1e-12


PATHS = [
    SideToSide(0.02, 10, 60.0),
    UpAndDown(0.02, 10, 30.0),
    Spiral(0.02, 40.0, 4e-5, 0.05),
    Raster(0.02, 5, 30.0, 0.001),
    Raster(0.02, 20, 30.0, 0.002),
]


@pytest.mark.parametrize("path", PATHS, ids=lambda p: type(p).__name__)
def test_paths_in_plane_inside_disc_and_differentiable(path):
    T = path.duration
    t = np.linspace(0, T, 20001)
    p = path.position(t)
    assert np.abs(p[:, 2]).max() == 0.0
    assert np.hypot(p[:, 0], p[:, 1]).max() <= 0.02 + 1e-12
    h = 1e-6 * T
    tt = np.linspace(0.01 * T, 0.99 * T, 997)
    fd = (path.position(tt + h) - path.position(tt - h)) / (2 * h)
    scale = np.abs(path.velocity(tt)).max()
    assert np.abs(path.velocity(tt) - fd).max() < 1e-6 * scale
    acc_fd = (path.velocity(tt + h) - path.velocity(tt - h)) / (2 * h)
    ascale = np.abs(path.acceleration(tt)).max()
    assert np.abs(path.acceleration(tt) - acc_fd).max() < 1e-5 * ascale

    # C^2: the largest change of the second difference between neighbouring samples shrinks
    # in proportion to the spacing (a jump in acceleration would not shrink)
    def accel_jump(n):
        tt = np.linspace(0.05 * T, 0.95 * T, n)
        dt = tt[1] - tt[0]
        a = np.diff(path.position(tt), 2, axis=0) / dt**2
        return np.abs(np.diff(a, axis=0)).max()

    assert accel_jump(40001) < 0.6 * accel_jump(20001)


def test_side_to_side_velocity_finite_and_zero_at_ends():
    path = SideToSide(0.02, 10, 60.0)
    v = path.velocity(np.array([0.0, 60.0]))
    assert np.all(np.isfinite(v))
    assert v[:, 1] == pytest.approx([0.0, 0.0], abs=1e-15)
    with pytest.raises(InvalidInput, match="even"):
        SideToSide(0.02, 9, 60.0)


def test_prismatic_setpoint_on_sphere_far_side(task1, task2):
    for task in (task1, task2):
        z = task.R[:, :, 2]
        o6 = task.p - task.q7[:, None] * z
        dist = np.linalg.norm(o6 - task.cone.origin, axis=1)
        assert np.abs(dist - task.cone.sphere_radius).max() < 1e-12
        # far side from the tool tip: frame 6 is behind the tip along the tool axis
        assert np.all(task.q7 > 0)
        assert np.all(np.einsum("ij,ij->i", o6 - task.cone.origin, z) < 0)


def test_presets_feasible_with_expected_q7_range(task1, task2):
    for task in (task1, task2):
        assert task.edge_clearance.min() > 0
        assert task.crossing_depth.min() > 0
        # CONVENTIONS.md: 0.029..0.047 m, given to the millimetre (Task 1 peaks at 0.04721 m)
        assert task.q7.min() >= 0.0285 and task.q7.max() < 0.0475
    assert task1.n == 48001 and task2.n == 60001


def test_edge_clearance_geometry(task1):
    z = task1.R[:, :, 2]
    oc = task1.p - task1.crossing_depth[:, None] * z  # (4.13)
    sec = task1.cone.to_section(oc)
    assert np.abs(sec[:, 2] - task1.cone.section_depth).max() < 1e-12
    assert np.allclose(task1.edge_clearance, 0.030 - np.hypot(sec[:, 0], sec[:, 1]), atol=1e-12)


def test_bad_inclination_is_rejected_with_times():
    doc = _doc()
    doc["orientation"]["inclination"] = 1.4
    with pytest.raises(InfeasibleTask, match=r"d_cl <= 0.*t = ") as info:
        spec_from_dict(doc).sample()
    assert info.value.time is not None and 0 <= info.value.time <= 60


def test_parallel_axis_and_negative_crossing_rejected():
    doc = _doc()
    doc["orientation"]["inclination"] = np.pi / 2
    doc["orientation"]["approach"] = 0.0
    with pytest.raises(InfeasibleTask, match="parallel"):
        spec_from_dict(doc).sample()
    doc["orientation"]["inclination"] = np.pi
    with pytest.raises(InfeasibleTask, match="k_cl <= 0"):
        spec_from_dict(doc).sample()


def test_q7_outside_stroke_rejected():
    doc = _doc()
    doc["cone"]["clearance_margin"] = 0.05
    with pytest.raises(InfeasibleTask, match="stroke"):
        spec_from_dict(doc).sample()


def test_forward_difference_omega_matches_exact_to_step_order(task1_spec):
    errs = []
    for rate in (200.0, 400.0, 800.0):
        spec = TaskSpec(task1_spec.cone, task1_spec.path, task1_spec.orientation, rate)
        task = spec.sample()
        inner = slice(int(0.05 * task.n), int(0.95 * task.n))
        # the forward difference is the exact rate at the midpoint, to second order
        mid = spec.evaluate(task.t[inner] + 0.5 / rate).w
        assert np.abs(task.w[inner] - mid).max() < 1e-6
        errs.append(np.abs(task.w[inner] - task.w_exact[inner]).max())
    # first order in dt against the exact rate at t_k
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)
    assert errs[1] / errs[2] == pytest.approx(2.0, rel=0.1)


def test_q7dot_forward_difference_and_exact(task1):
    dt = task1.dt
    assert task1.q7dot[-1] == task1.q7dot[-2]
    # the forward difference is the exact rate at the interval's midpoint, to second order
    # (the exact rate at t_k, or a central difference, misses it by ~7e-4 of the peak rate)
    inner = slice(1000, -1000)
    mid = task1.spec.evaluate(task1.t[inner] + 0.5 * dt).q7dot
    assert np.abs(task1.q7dot[inner] - mid).max() < 1e-6 * np.abs(task1.q7dot_exact).max()


def test_omega_exact_matches_rotation_derivative(task1_spec):
    t = np.linspace(1, 59, 50)
    h = 1e-6
    s = task1_spec.evaluate(t)
    Rp, Rm = task1_spec.evaluate(t + h).R, task1_spec.evaluate(t - h).R
    W = np.einsum("nij,nkj->nik", (Rp - Rm) / (2 * h), s.R)
    w = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    assert np.abs(w - s.w).max() < 1e-7


def test_forward_difference_omega_constant_rotation_rate():
    dt = 0.01
    ang = 0.3 * np.arange(5) * dt
    R = np.stack([rot_x(0.2) @ rot_z(a) for a in ang])
    w = forward_difference_omega(R, dt)
    expected = rot_x(0.2) @ np.array([0, 0, 0.3])
    assert np.allclose(w, expected, atol=1e-7)


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda d: d["cone"].update(colour=1), "cone.colour: unknown key"),
        (lambda d: d["cone"].update(section_radius=-0.01), r"cone.section_radius: out of range \(got -0.01, expected > 0"),
        (lambda d: d["cone"].update(section_radius=0.04), "cone.section_radius: section radius must be smaller"),
        (lambda d: d["path"].update(rate=0.0), r"path.rate: out of range \(got 0.0, expected > 0"),
        (lambda d: d["path"].update(duration=-1.0), r"path.duration: out of range \(got -1.0, expected > 0"),
        (lambda d: d["path"].update(kind="zigzag"), "path.kind: unknown path kind"),
        (lambda d: d["path"].update(turns="ten"), "path.turns"),
        (lambda d: d["orientation"].update(approach="sideways"), "orientation.approach: unknown law"),
        (lambda d: d["cone"].update(rotation=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]), "cone.rotation: not a rotation"),
        (lambda d: d["cone"].update(origin=[0, 0]), "cone.origin"),
        (lambda d: d.pop("cone"), r"\[cone\]: missing table"),
    ],
)
def test_bad_task_files(mutate, match):
    doc = copy.deepcopy(_doc())
    mutate(doc)
    with pytest.raises(InvalidInput, match=match):
        spec_from_dict(doc)


def test_rotation_matrix_accepted():
    doc = _doc()
    doc["cone"]["rotation"] = R_S.tolist()
    spec = spec_from_dict(doc)
    assert np.allclose(spec.cone.rotation, R_S)


def test_spiral_and_raster_tasks_sample():
    for path in (
        {"kind": "spiral", "duration": 20.0, "rate": 100.0, "radial_step": 4e-5, "angular_step": 0.05},
        {"kind": "raster", "duration": 20.0, "rate": 100.0, "layers": 5, "step": 0.001},
    ):
        doc = _doc()
        doc["path"] = path
        doc["orientation"]["inclination"] = 0.2
        task = spec_from_dict(doc).sample()
        assert task.n == 2001 and np.all(np.isfinite(task.w))


def test_cone_direct_validation():
    with pytest.raises(InvalidInput, match="cone.height"):
        Cone(np.zeros(3), np.eye(3), height=0.01)


def test_cone_round_trips_through_result_arrays(task1_spec, tmp_path):
    from robosculpt.io import load_npz, save_npz

    cone = task1_spec.cone
    save_npz(tmp_path / "c.npz", cone.arrays())
    back = Cone.from_arrays(load_npz(tmp_path / "c.npz"))
    assert np.array_equal(back.origin, cone.origin) and np.array_equal(back.rotation, cone.rotation)
    assert (back.section_radius, back.opening_radius, back.section_depth, back.clearance_margin, back.height) == (
        0.020,
        0.030,
        0.020,
        0.005,
        0.060,
    )
    assert back.sphere_radius == cone.sphere_radius
    with pytest.raises(InvalidInput, match="does not describe the cavity"):
        Cone.from_arrays({"cone_origin": cone.origin})
    with pytest.raises(InvalidInput, match="cone_dims needs 5 values"):
        Cone.from_arrays({**cone.arrays(), "cone_dims": np.ones(4)})


def test_a_rate_that_does_not_divide_the_duration_is_refused_on_the_command_line(tmp_path, capsys):
    from robosculpt.cli import main

    assert main(["task", "task1", "--rate", "3.33", "-o", str(tmp_path / "t.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["robosculpt: error: path.rate: duration * rate must be a whole number of steps (got 3.33, expected a "
                   "rate making duration*rate an integer (got 199.8))"]  # fmt: skip
    assert not (tmp_path / "t.npz").exists()
