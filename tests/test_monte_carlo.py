"""The Monte Carlo path risk (ccgp_torch.planning.monte_carlo): its compiled segment test
against World.segment_distance, its compiled executions against execute_path's in
distribution, and its bound against the Clopper-Pearson closed form."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.stats import norm

from ccgp_torch.config import WorldConfig
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.monte_carlo import (
    _blocks,
    _nearest,
    _segment_collides,
    execution_success,
    kalman_gains,
    monte_carlo_risk,
)
from ccgp_torch.planning.risk import clopper_pearson_upper
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, dubins_robot, linear_robot

WORLD = World.from_config(WorldConfig.model_validate(TINY_WORLD))
PAST_THE_BOX = np.array([[0.5, 2.2], [5.5, 2.2]])  # 0.2 m below the box's side at y = 2.5


def test_the_segment_test_is_the_sign_of_the_segment_distance():
    rng = np.random.default_rng(0)
    start = rng.uniform(1.0, 5.0, (4000, 2))  # around both obstacles
    end = start + rng.normal(0.0, 0.6, (4000, 2))
    end[:50] = start[:50]  # points
    end[50:100, 1] = start[50:100, 1]  # horizontal, parallel to the box's sides
    distance = WORLD.segment_distance(torch.as_tensor(start), torch.as_tensor(end)).numpy()
    geometry = WORLD.disc_geometry()
    ours = [_segment_collides(*a, *b, *geometry) for a, b in zip(start, end, strict=True)]
    assert 0.1 < (distance < 0).mean() < 0.9 and (abs(distance) < 0.02).sum() > 20
    np.testing.assert_array_equal(ours, distance < 0)


def test_the_nearest_waypoint_is_the_brute_force_argmin():
    rng = np.random.default_rng(1)
    for _ in range(200):
        waypoints = np.cumsum(rng.normal(0.0, 0.5, (int(rng.integers(1, 60)), 2)), axis=0)
        waypoints[rng.integers(len(waypoints))] = waypoints[0]  # a tie: the first one wins
        x, target = rng.normal(0.0, 2.0, 2), int(rng.integers(len(waypoints)))
        gaps = ((waypoints[target:] - x) ** 2).sum(-1)
        assert _nearest(waypoints, *_blocks(waypoints), x, target) == target + gaps.argmin()


def test_the_compiled_executions_fail_as_execute_paths_do():
    # Two independent samples of the same failure probability: a two-proportion z-test.
    robot, trials = linear_robot(), 4000
    ours = execution_success(robot, WORLD, PAST_THE_BOX, 0.5, trials, seed=1)
    torch_runs = execute_path(robot, WORLD, PAST_THE_BOX, trials, seed=2, waypoint_spacing=0.5)
    a, b = 1 - ours.mean(), 1 - torch_runs.success_rate
    pooled = (a + b) / 2
    z = (a - b) / np.sqrt(2 * pooled * (1 - pooled) / trials)
    assert 0.1 < b < 0.9
    assert abs(z) < norm.ppf(0.9995)


def test_the_compiled_executions_stop_at_the_goal_and_run_out_of_steps():
    clear = np.array([[0.5, 0.5], [5.5, 0.5]])
    assert execution_success(linear_robot(), WORLD, clear, 0.5, 200, seed=0).all()
    short = linear_robot(max_steps=5)  # 5 m at most 0.75 m a step: never there
    assert not execution_success(short, WORLD, clear, 0.5, 50, seed=0).any()


def test_the_kalman_gains_are_the_robots_until_they_settle():
    robot = linear_robot(initial_covariance=0.5)
    gains = kalman_gains(robot)
    cov = 0.5 * torch.eye(2, dtype=torch.float64)
    for gain in gains:
        expected, cov = robot.kalman_update(cov)
        np.testing.assert_array_equal(gain, expected.numpy())
    np.testing.assert_array_equal(robot.kalman_update(cov)[0].numpy(), gains[-1])


def test_the_estimate_is_the_executions_upper_bound_and_seeded():
    robot = linear_robot()
    risk = monte_carlo_risk(robot, WORLD, PAST_THE_BOX, 0.5, seed=3, trials=500)
    success = execution_success(robot, WORLD, PAST_THE_BOX, 0.5, 500, seed=3)
    assert risk.failures == int((~success).sum()) and risk.trials == 500
    assert risk.bound == pytest.approx(clopper_pearson_upper(risk.failures, 500))
    assert monte_carlo_risk(robot, WORLD, PAST_THE_BOX, 0.5, seed=4, trials=500) != risk


def test_other_robots_run_execute_path():
    robot, states = dubins_robot(), np.array([[0.5, 2.2, 0.0], [5.5, 2.2, 0.0]])
    risk = monte_carlo_risk(robot, WORLD, states, 0.5, seed=5, trials=64)
    trials = execute_path(robot, WORLD, states, 64, seed=5, waypoint_spacing=0.5)
    assert risk.failures == int((~trials.success).sum())
