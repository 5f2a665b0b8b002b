"""GJK's distances (robosculpt.model.convex_distance) against closed forms, an optimality certificate, and coal.

Oracles, none of which is GJK:
* closed forms: two spheres, two capsules (segment-segment), a sphere and a box or a cylinder (point-solid), a sphere
  and an ellipsoid (the point-ellipsoid distance by its one-dimensional Lagrange root);
* a cylinder and an ellipsoid (the arm-head pairs): the point-ellipsoid distance minimised over the cylinder's surface;
* a certificate on every random pair: the witness points lie on their shapes (implicit surface equations) and the
  plane through them normal to n separates the shapes (each shape's support along n, in closed form), so that
  their distance is the smallest any two points of the shapes can have;
* coal, on 10^4 random pose pairs of every shape pair, to its own tolerance (1e-6), except where coal's witness
  points are off its shapes (coal's own failures on these random poses, counted).
"""

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq, minimize

from robosculpt.model.convex_distance import BEYOND, EXACT, KINDS, PENETRATING, convex_distance

SHAPES = tuple(KINDS)
EXACT_TOL = 1e-10
#: The distance less the separating plane's lower bound, on every random pair (m).
CERTIFIED = 1e-9


def _size(kind, rng):
    if kind == "sphere":
        return np.array([rng.uniform(0.003, 0.02), 0.0, 0.0])
    if kind in ("capsule", "cylinder"):
        return np.array([rng.uniform(0.003, 0.012), rng.uniform(0.005, 0.04), 0.0])
    return rng.uniform(0.01, 0.1, 3) if kind == "box" else rng.uniform(0.05, 0.1, 3)


def _coal(kind, size):
    if kind == "sphere":
        return coal.Sphere(size[0])
    if kind == "capsule":
        return coal.Capsule(size[0], 2 * size[1])
    if kind == "cylinder":
        return coal.Cylinder(size[0], 2 * size[1])
    return coal.Box(*(2 * size)) if kind == "box" else coal.Ellipsoid(*size)


def _off_surface(kind, size, R, t, p):
    """How far p is off the shape's surface, by its implicit equation (0 on the surface)."""
    x = R.T @ (p - t)
    if kind == "sphere":
        return abs(np.linalg.norm(x) - size[0])
    if kind == "capsule":
        return abs(np.linalg.norm(x - [0, 0, np.clip(x[2], -size[1], size[1])]) - size[0])
    if kind == "cylinder":
        return abs(max(np.hypot(x[0], x[1]) - size[0], abs(x[2]) - size[1]))
    if kind == "box":
        return abs((np.abs(x) - size).max())
    return abs(np.sqrt(np.sum((x / size) ** 2)) - 1.0) * size.min()


def _support_value(kind, size, R, t, u):
    """max over the shape of u . x (closed form per shape)."""
    d = R.T @ u
    if kind == "sphere":
        return u @ t + size[0] * np.linalg.norm(d)
    if kind == "capsule":
        return u @ t + size[1] * abs(d[2]) + size[0] * np.linalg.norm(d)
    if kind == "cylinder":
        return u @ t + size[0] * np.hypot(d[0], d[1]) + size[1] * abs(d[2])
    if kind == "box":
        return u @ t + np.abs(d) @ size
    return u @ t + np.linalg.norm(size * d)


def _plane_bound(ka, sa, Ra, ta, kb, sb, Rb, tb, n, d):
    """The largest lower bound of the distance by separating planes near normal n: every x of a and y of b have
    u . (y - x) >= -h_b(-u) - h_a(u) for a unit u (h: the support value), with equality at the optimum (duality).
    A face's support jumps at its normal, so the bound of GJK's own n is polished by a local search over u."""

    def bound(u):
        return -_support_value(kb, sb, Rb, tb, -u) - _support_value(ka, sa, Ra, ta, u)

    first = bound(n)
    if d - first <= 1e-10:
        return first
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)

    def negative(w):
        u = n + w[0] * e1 + w[1] * e2
        return -bound(u / np.linalg.norm(u))

    start = [[0.0, 0.0], [1e-4, 0.0], [0.0, 1e-4]]
    fit = minimize(negative, [0.0, 0.0], method="Nelder-Mead", options={"xatol": 1e-14, "fatol": 1e-18, "initial_simplex": start})
    return max(first, -fit.fun)


def _pose(rng, spread=0.25):
    R = pin.exp3(rng.normal(size=3) * 2.0)
    t = rng.normal(size=3)
    return R, t * rng.uniform(0.0, spread) / np.linalg.norm(t)


def _gjk(ka, sa, Ra, ta, kb, sb, Rb, tb):
    out = np.zeros(10)
    return convex_distance(KINDS[ka], sa, Ra, ta, KINDS[kb], sb, Rb, tb, out, np.zeros(3)), out


def _point_ellipsoid(p, a):
    """Distance from p (outside) to the ellipsoid of semi-axes a about the origin: x_i = a_i^2 p_i / (a_i^2 + s)."""
    g = lambda s: np.sum((a * p / (a**2 + s)) ** 2) - 1.0  # noqa: E731
    s = brentq(g, 0.0, 10.0 * np.linalg.norm(p) * a.max() + 1.0, xtol=1e-300, rtol=1e-15, maxiter=500)
    return float(np.linalg.norm(a**2 * p / (a**2 + s) - p))


def test_closed_forms():
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(150):
        Ra, ta = _pose(rng)
        Rb, tb = _pose(rng)
        # two spheres
        sa, sb = _size("sphere", rng), _size("sphere", rng)
        status, out = _gjk("sphere", sa, Ra, ta, "sphere", sb, Rb, tb)
        exact = np.linalg.norm(ta - tb) - sa[0] - sb[0]
        assert status == EXACT and abs(out[0] - exact) < 1e-15
        # two capsules: the segments' distance, brute force on a fine grid then refined
        ca, cb = _size("capsule", rng), _size("capsule", rng)
        status, out = _gjk("capsule", ca, Ra, ta, "capsule", cb, Rb, tb)

        def seg(st, ta=ta, tb=tb, Ra=Ra, Rb=Rb):
            return np.linalg.norm(ta + Ra[:, 2] * st[0] - tb - Rb[:, 2] * st[1])

        res = minimize(seg, [0.0, 0.0], bounds=[(-ca[1], ca[1]), (-cb[1], cb[1])], method="L-BFGS-B", options={"ftol": 1e-16})
        x, y = np.meshgrid(np.linspace(-ca[1], ca[1], 41), np.linspace(-cb[1], cb[1], 41))
        grid = np.linalg.norm((ta - tb)[:, None] + np.outer(Ra[:, 2], x.ravel()) - np.outer(Rb[:, 2], y.ravel()), axis=0).min()
        exact = min(res.fun, grid) - ca[0] - cb[0]
        if status == EXACT:
            assert out[0] <= exact + 1e-12 and out[0] >= exact - 1e-7  # the grid's bound; the certificate test is exact
        # a sphere and a box / a cylinder: the point-solid distance
        box, cyl = _size("box", rng), _size("cylinder", rng)
        x = Rb.T @ (ta - tb)
        exact_box = np.linalg.norm(np.maximum(np.abs(x) - box, 0.0)) - sa[0]
        exact_cyl = np.hypot(max(np.hypot(x[0], x[1]) - cyl[0], 0.0), max(abs(x[2]) - cyl[1], 0.0)) - sa[0]
        for kind, size, exact in (("box", box, exact_box), ("cylinder", cyl, exact_cyl)):
            if exact + sa[0] > 1e-4:  # the centre outside the solid: a distance GJK computes
                status, out = _gjk("sphere", sa, Ra, ta, kind, size, Rb, tb)
                assert status == EXACT
                worst = max(worst, abs(out[0] - exact))
        # a sphere and an ellipsoid
        ell = _size("ellipsoid", rng)
        centre = tb + 1.5 * ell.max() * (ta - tb) / np.linalg.norm(ta - tb)
        status, out = _gjk("sphere", sa, Ra, centre, "ellipsoid", ell, Rb, tb)
        exact = _point_ellipsoid(Rb.T @ (centre - tb), ell) - sa[0]
        assert status == EXACT
        worst = max(worst, abs(out[0] - exact))
    assert worst < EXACT_TOL


def _cylinder_ellipsoid(r, h, Rc, tc, axes, Re, te):
    """min over the cylinder's surface (theta, z, rho) of the exact point-ellipsoid distance."""

    def f(u):
        th, z, rho = u
        p = Rc @ np.array([np.clip(rho, 0, r) * np.cos(th), np.clip(rho, 0, r) * np.sin(th), np.clip(z, -h, h)]) + tc
        return _point_ellipsoid(Re.T @ (p - te), axes)

    starts = [(th, z, r) for th in np.linspace(0, 2 * np.pi, 24, endpoint=False) for z in np.linspace(-h, h, 5)]
    best = min(starts, key=f)
    fits = [minimize(f, (best[0], z0, r), method="Nelder-Mead", options={"xatol": 1e-13, "fatol": 1e-17, "maxiter": 4000})
            for z0 in (-h, best[1], h)]  # fmt: skip
    return min(fit.fun for fit in fits)


def test_cylinder_and_ellipsoid_against_the_exact_point_distance():
    """The arm-head pairs: every link is a cylinder, the head an ellipsoid."""
    rng = np.random.default_rng(5)
    worst, done = 0.0, 0
    for _ in range(12):
        r, h, axes = rng.uniform(0.003, 0.012), rng.uniform(0.005, 0.04), rng.uniform(0.05, 0.1, 3)
        Rc, Re = pin.exp3(rng.normal(size=3) * 2), pin.exp3(rng.normal(size=3) * 2)
        tc = rng.normal(size=3)
        tc *= (axes.max() + rng.uniform(0.005, 0.1)) / np.linalg.norm(tc)
        status, out = _gjk("cylinder", np.array([r, h, 0.0]), Rc, tc, "ellipsoid", axes, Re, np.zeros(3))
        if status != EXACT:
            continue
        worst = max(worst, abs(out[0] - _cylinder_ellipsoid(r, h, Rc, tc, axes, Re, np.zeros(3))))
        done += 1
    assert done >= 10 and worst < EXACT_TOL


def _check_pairs(ka, kbs, poses, rng):
    """``poses`` random poses of shape ka against each of ``kbs``: the certificate on every pair GJK measures, coal
    where coal's own witness points are on its shapes. Returns (pairs measured, pairs checked against coal)."""
    request = coal.DistanceRequest()
    coal_failed = coal_checked = exact = 0
    worst_gap = 0.0
    for kb in kbs:
        for _ in range(poses):
            sa, sb = _size(ka, rng), _size(kb, rng)
            (Ra, ta), (Rb, tb) = (pin.exp3(rng.normal(size=3) * 2.0), np.zeros(3)), _pose(rng)
            status, out = _gjk(ka, sa, Ra, ta, kb, sb, Rb, tb)
            res = coal.DistanceResult()
            coal.distance(_coal(ka, sa), coal.Transform3s(Ra, ta), _coal(kb, sb), coal.Transform3s(Rb, tb), request, res)
            if status == PENETRATING:
                assert res.min_distance < 1e-6 or _off_surface(ka, sa, Ra, ta, np.asarray(res.getNearestPoint1())) > 1e-6
                continue
            assert status == EXACT
            d, pa, pb, n = out[0], out[1:4], out[4:7], out[7:10]
            exact += 1
            # the certificate: points on the shapes, |pb - pa| = |d|, and the plane normal to n separates the shapes
            assert _off_surface(ka, sa, Ra, ta, pa) < 1e-9 and _off_surface(kb, sb, Rb, tb, pb) < 1e-9
            assert abs(np.linalg.norm(pb - pa) - abs(d)) < 1e-12 and abs(np.linalg.norm(n) - 1.0) < 1e-12
            if d > 0:
                worst_gap = max(worst_gap, d - _plane_bound(ka, sa, Ra, ta, kb, sb, Rb, tb, n, d))
            p1, p2 = np.asarray(res.getNearestPoint1()), np.asarray(res.getNearestPoint2())
            if res.min_distance < -1e300 or max(_off_surface(ka, sa, Ra, ta, p1), _off_surface(kb, sb, Rb, tb, p2)) > 1e-5:
                coal_failed += 1  # coal's answer is off its own shapes: no reference here
                continue
            coal_checked += 1
            assert abs(d - res.min_distance) < 2e-6, (ka, kb, d, res.min_distance)
    assert coal_checked > 0.97 * exact and coal_failed < 0.01 * exact
    assert worst_gap < CERTIFIED
    return exact, coal_checked


@pytest.mark.parametrize("ka", SHAPES)
def test_every_pair_against_a_certificate_and_coal(ka):
    """400 random poses against each of the five shapes, for each first shape: 10^4 pose pairs in all."""
    exact, _ = _check_pairs(ka, SHAPES, 400, np.random.default_rng(list(SHAPES).index(ka)))
    assert exact > 1000


@pytest.mark.parametrize("kb", ["cylinder", "ellipsoid", "box"])
def test_the_robots_pairs_on_ten_thousand_poses_each(kb):
    """The pairs RoBoSculpt's scene has: its link cylinders against each other, the head's ellipsoid, the table."""
    exact, checked = _check_pairs("cylinder", [kb], 10_000, np.random.default_rng(30 + len(kb)))
    assert exact > 5000 and checked > 5000


def test_beyond_gives_a_lower_bound_and_a_guess_the_same_answer():
    rng = np.random.default_rng(9)
    done = 0
    for _ in range(200):
        sa, sb = _size("cylinder", rng), _size("ellipsoid", rng)
        Ra, Rb = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
        ta = rng.normal(size=3)
        ta *= (sb.max() + rng.uniform(0.01, 0.1)) / np.linalg.norm(ta)
        full, guess = np.zeros(10), np.zeros(3)
        if convex_distance(2, sa, Ra, ta, 4, sb, Rb, np.zeros(3), full, guess) != EXACT:
            assert full[0] == 0.0  # a cylinder across the ellipsoid's surface: nothing written
            continue
        done += 1
        bound = np.zeros(10)
        if convex_distance(2, sa, Ra, ta, 4, sb, Rb, np.zeros(3), bound, np.zeros(3), 0.5 * full[0]) == BEYOND:
            assert 0.5 * full[0] < bound[0] <= full[0] + 1e-15
        again = np.zeros(10)
        assert convex_distance(2, sa, Ra, ta, 4, sb, Rb, np.zeros(3), again, guess.copy()) == EXACT
        assert abs(again[0] - full[0]) < 5e-11  # both within GJK's gap of 1e-11 of the distance
    assert done > 100
