"""The adaptive feed's law (issue 23, item 7) against the closed form of a straight slot with a step in depth.

A straight path of length L whose engaged area steps from A1 to k A1 at L/2, with Q = f A1: the feed is f up to the
step and f / k after it, and every change of speed is at the tangential limit a_t = a_max / sqrt(2), so the speed
obeys v^2 = v0^2 +- 2 a_t (s - s0) (uniform acceleration) and the duration is the sum of closed-form phases.
"""

import numpy as np
import pytest

from robosculpt.errors import InvalidInput
from robosculpt.task.mesh.timing import NODE_SPACING, Engagement, feed_caps, time_path

F, A_MAX, RATE = 0.003, 0.005, 200.0  # a gentle a_max: the speed changes span some 25 nodes
L = 0.02
A1 = 4e-6  # m^2: a 2 mm x 2 mm slot section
A_T = A_MAX / np.sqrt(2.0)


def slot(k, q=F * A1, area_scale=1.0):
    points = np.column_stack([np.linspace(0.0, L, 5), np.zeros(5), np.full(5, -1e-3)])
    s = np.linspace(0.0, L, 4001)
    eng = Engagement(s, np.where(s < L / 2, A1, k * A1) * area_scale)
    timed = time_path(
        points, np.ones(5, int), feed_rate=F, accel_limit=A_MAX, corner_radius=1.5e-4, rate=RATE,
        max_engagement=q, engagement=eng,
    )  # fmt: skip
    return timed, eng


def node_speeds(timed):
    """The time law's speeds at the nodes, from their times: dt_i = 2 ds_i / (v_i + v_i+1) from rest."""
    v = np.zeros(len(timed.node_s))
    for i, (ds, dt) in enumerate(zip(np.diff(timed.node_s), np.diff(timed.node_t), strict=True)):
        v[i + 1] = 2.0 * ds / dt - v[i]
    return v


def step_down_time(k, length):
    """Closed form: from rest to f at a_t, cruise, down to f / k at a_t ending at the step (L / 2), cruise, down to rest
    at a_t at ``length`` (the smoothed path's, a little shorter than L: its ends are rounded too)."""
    slow = F / k
    up, down, stop = F**2 / (2 * A_T), (F**2 - slow**2) / (2 * A_T), slow**2 / (2 * A_T)
    return F / A_T + (L / 2 - up - down) / F + (F - slow) / A_T + (length - L / 2 - stop) / slow + slow / A_T


@pytest.mark.parametrize("k", [2.0, 3.0, 5.0])
def test_a_step_in_depth_drops_the_feed_by_its_ratio_bounded_by_the_acceleration(k):
    timed, eng = slot(k)
    s = timed.node_s
    length = s[-1]
    assert L - 5e-4 < length <= L
    v_nodes = 2.0 * np.diff(s) / np.diff(timed.node_t)  # mean speed of each node interval
    mid = 0.5 * (s[1:] + s[:-1])
    after = mid > L / 2 + 2 * NODE_SPACING
    before = (mid > F**2 / (2 * A_T) + 2 * NODE_SPACING) & (mid < L / 2 - (F**2 - (F / k) ** 2) / (2 * A_T) - 2 * NODE_SPACING)
    # the duration is stretched to whole samples (< one sample): speeds within that share
    tol = 1.0 / (RATE * timed.duration) + 1e-9
    np.testing.assert_allclose(0.5 * v_nodes[before], F, rtol=tol)  # (v_i + v_{i+1}) / 2 = f
    np.testing.assert_allclose(
        0.5 * v_nodes[after & (mid < length - (F / k) ** 2 / (2 * A_T) - 2 * NODE_SPACING)], F / k, rtol=tol
    )
    # the slowing down before the step at a_t: v^2 = (f/k)^2 + 2 a_t (s_step - s), within a node of the step
    node_v = node_speeds(timed)
    ramp = (s > L / 2 - (F**2 - (F / k) ** 2) / (2 * A_T)) & (s < L / 2 - 2 * NODE_SPACING)
    closed = np.sqrt((F / k) ** 2 + 2 * A_T * (L / 2 - s[ramp]))
    assert ramp.sum() >= 3
    assert np.all(node_v[ramp] <= closed * (1 + tol) + 1e-12)
    assert np.all(
        node_v[ramp] >= np.sqrt((F / k) ** 2 + 2 * A_T * np.maximum(L / 2 - NODE_SPACING - s[ramp], 0)) * (1 - tol) - 1e-6
    )
    # the removal rate A v never exceeds Q at the nodes
    area = np.interp(s, eng.s, eng.area)
    assert (area * node_v).max() <= F * A1 * (1 + tol)
    # the duration: the closed-form phases, within a node interval's time at each of the four speed changes
    expected = step_down_time(k, length)
    assert timed.duration == pytest.approx(expected, abs=4 * NODE_SPACING / (F / k) + 1.0 / RATE)
    assert timed.duration > L / F * 1.2  # far from the fixed feed's


def test_light_engagement_keeps_the_feed_rate_the_maximum():
    fast, _ = slot(3.0, area_scale=0.1)  # Q / A >= 3.3 f everywhere: the feed rate bounds it
    plain = time_path(
        np.column_stack([np.linspace(0.0, L, 5), np.zeros(5), np.full(5, -1e-3)]), np.ones(5, int),
        feed_rate=F, accel_limit=A_MAX, corner_radius=1.5e-4, rate=RATE,
    )  # fmt: skip
    assert fast.duration == plain.duration  # the same nodes and bounds: the same arithmetic
    assert plain.duration == pytest.approx(plain.node_s[-1] / F + F / A_T, abs=2.0 / RATE)


def test_feed_caps_take_the_largest_area_of_a_nodes_intervals():
    nodes = np.array([0.0, 1.0, 2.0, 3.0])
    eng = Engagement(np.array([0.0, 0.5, 1.5, 1.6, 3.0]), np.array([1.0, 1.0, 4.0, 2.0, 0.0]))
    # node 1 touches intervals [0,1] (max 1) and [1,2] (max 4): 4; node 2 [1,2] and [2,3]: 4; node 3 only zeros: none
    np.testing.assert_allclose(feed_caps(nodes, eng, 8.0), [8.0, 2.0, 2.0, np.inf])


def test_a_bad_profile_is_refused_naming_it():
    with pytest.raises(InvalidInput, match="engagement"):
        Engagement(np.array([0.0, 1.0]), np.array([1.0, -1.0]))
    with pytest.raises(InvalidInput, match="engagement"):
        Engagement(np.array([0.0, 1.0]), np.array([1.0, np.nan]))
    with pytest.raises(InvalidInput, match="engagement"):
        Engagement(np.array([1.0, 0.0]), np.array([1.0, 1.0]))
