"""The desired sample at a path time (robosculpt.ik.qp.path): exp3 and log3 against Pinocchio's and their closed
forms, and the interpolation against the formula written with Pinocchio's exp3 and log3."""

import numpy as np
import pinocchio as pin
import pytest

from robosculpt.ik.qp.path import exp3, log3
from robosculpt.ik.qp.stepper import desired_at
from robosculpt.task import load_spec


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-7, 1e-5, 1e-3, 0.3, 1.5, 2.2, 3.0, np.pi - 1e-4, np.pi - 1e-7])
def test_exp3_and_log3_invert_each_other_at_every_angle(angle):
    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    R, w = np.empty((3, 3)), np.empty(3)
    for _ in range(50):
        axis = rng.normal(size=3)
        v = angle * axis / np.linalg.norm(axis)
        exp3(*v, R)
        np.testing.assert_allclose(R, pin.exp3(v), rtol=0, atol=1e-15)
        np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=4e-15)  # a few eps
        log3(pin.exp3(v), w)
        # near pi the axis comes from R's symmetric part: sqrt of a difference of ~1 - cos, 1e-8 relative at 1e-7
        np.testing.assert_allclose(w, v, rtol=0, atol=1e-14 if angle < 3.0 else 1e-8)


def test_log3_of_a_half_turn_has_the_half_turn_angle():
    w = np.empty(3)
    for axis in np.eye(3):
        log3(pin.exp3(np.pi * axis), w)
        assert np.linalg.norm(w) == pytest.approx(np.pi, abs=1e-15)
        assert abs(w @ axis) == pytest.approx(np.pi, abs=1e-15)


def test_desired_at_interpolates_as_the_formula_says():
    task = load_spec("task2").sample()
    rng = np.random.default_rng(3)
    for tau in rng.uniform(0.0, task.t[-1], 300):
        x = tau * task.spec.rate
        i = int(np.floor(x))
        f = x - i
        d = desired_at(task, tau)
        if f < 1e-9 or i >= task.n - 1:
            continue
        R = task.R[i] @ pin.exp3(f * pin.log3(task.R[i].T @ task.R[i + 1]))
        np.testing.assert_allclose(d.R, R, rtol=0, atol=1e-15)
        np.testing.assert_allclose(d.p, (1 - f) * task.p[i] + f * task.p[i + 1], rtol=0, atol=1e-15)
        np.testing.assert_allclose(d.w, (1 - f) * task.w[i] + f * task.w[i + 1], rtol=0, atol=1e-15)
        assert d.q7dot == pytest.approx((1 - f) * task.q7dot[i] + f * task.q7dot[i + 1], abs=1e-15)


def test_desired_at_a_sample_is_that_sample():
    task = load_spec("task1").sample()
    for k in (0, 1, 777, task.n - 1):
        d = desired_at(task, k * task.dt)
        # a copy of the sample's numbers (no arithmetic on them): exact by construction
        assert np.array_equal(d.p, task.p[k]) and np.array_equal(d.R, task.R[k]) and d.q7 == task.q7[k]
    assert np.array_equal(desired_at(task, task.t[-1] + 1.0).p, task.p[-1])  # past the end: the last sample
