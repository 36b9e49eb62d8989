"""The closed-form Dubins path against OMPL's DubinsStateSpace (its length and interpolation)."""

from __future__ import annotations

import numpy as np
from ompl import base as ob

from ccgp_torch.robots.dubins import dubins_curve
from ccgp_torch.robots.dubins_path import DubinsSegments


def ompl_poses(space, start, goal, t):
    a, b, c = space.allocState(), space.allocState(), space.allocState()
    for state, pose in ((a, start), (b, goal)):
        state.setX(pose[0])
        state.setY(pose[1])
        state.setYaw(pose[2])
    out = []
    for ti in t:
        space.interpolate(a, b, float(ti), c)
        out.append((c.getX(), c.getY(), c.getYaw()))
    return np.array(out), space.distance(a, b)


def test_the_closed_form_is_ompls_curve_on_random_and_near_pairs():
    rng, t = np.random.default_rng(0), np.linspace(0, 1, 11)
    for radius in (0.5, 1.3):
        space = ob.DubinsStateSpace(radius)
        for k in range(400):
            start = np.r_[rng.uniform(0, 3, 2), rng.uniform(-np.pi, np.pi)]
            goal = np.r_[rng.uniform(0, 3, 2), rng.uniform(-np.pi, np.pi)]
            if k % 4 == 0:  # goals within a turning circle: the CCC words
                goal[:2] = start[:2] + rng.normal(0, 0.1 * radius, 2)
            theirs, length = ompl_poses(space, start, goal, t)
            segments = DubinsSegments.shortest(start, goal, radius)
            ours = segments.poses(t)
            assert segments.matches(length, theirs[5])
            np.testing.assert_allclose(ours[:, :2], theirs[:, :2], atol=1e-9)
            turn = (ours[:, 2] - theirs[:, 2] + np.pi) % (2 * np.pi) - np.pi
            np.testing.assert_allclose(turn, 0, atol=1e-9)
            assert segments.length == np.float64(length) or abs(segments.length - length) < 1e-9


def test_a_different_curve_does_not_match():
    segments = DubinsSegments.shortest(np.zeros(3), np.array([2.0, 1.0, 1.0]), 0.5)
    middle = segments.poses(np.array([0.5]))[0]
    assert not segments.matches(segments.length, middle + [0.01, 0, 0])
    assert not segments.matches(segments.length + 0.01, middle)


def test_the_reference_curve_is_ompls_interpolation():
    start, goal = np.array([0.0, 0.0, 0.3]), np.array([1.5, -0.4, 2.5])
    ours = dubins_curve(start, goal, 0.5, 0.1)
    theirs, _ = ompl_poses(ob.DubinsStateSpace(0.5), start, goal, np.linspace(0, 1, len(ours)))
    np.testing.assert_allclose(ours[:, :2], theirs[:, :2], atol=1e-9)
