"""LQG-MP: the propagated covariance against Monte Carlo rollouts, and the path choice."""

from __future__ import annotations

import numpy as np
import torch

from ccgp_torch.config import WorldConfig
from ccgp_torch.planning.lqg_mp import lqg_mp_robot, path_score, plan_lqg_mp, position_covariances
from ccgp_torch.worlds import World
from tests.helpers import linear_robot


def test_covariance_matches_monte_carlo_of_the_closed_loop():
    # Regulation to one fixed waypoint, no control clipping and no stopping: exactly the
    # linear-Gaussian closed loop LQG-MP propagates.
    robot = lqg_mp_robot(linear_robot(control_limit=1e6, goal_tolerance=1e-12))
    steps, trials = 12, 20_000
    target = torch.tensor([[[2.0, 3.0]]], dtype=torch.float64).expand(trials, 1, 2).contiguous()
    rollout = robot.track(
        target,
        torch.ones(trials, dtype=torch.long),
        torch.Generator().manual_seed(0),
        max_steps=steps,
    )
    dev = (rollout.true_states - target[:, 0]).numpy()  # (T, N, 2)
    predicted = position_covariances(robot, steps)
    for t in (0, 4, steps - 1):
        empirical = np.cov(dev[t].T)
        np.testing.assert_allclose(empirical, predicted[t + 1], atol=0.05 * predicted[t + 1][0, 0])


def test_score_prefers_the_path_with_more_clearance():
    world = World.from_config(
        WorldConfig.model_validate(
            {
                "bounds": [[0, 10], [0, 10]],
                "obstacles": [{"type": "box", "center": [5, 5], "size": [2, 2]}],
            }
        )
    )
    cov = position_covariances(lqg_mp_robot(linear_robot()), 20)
    near = np.stack([np.linspace(1, 9, 21), np.full(21, 3.6)], -1)
    far = np.stack([np.linspace(1, 9, 21), np.full(21, 1.0)], -1)
    assert 0 < path_score(world, near, cov) < path_score(world, far, cov) <= 1


def test_plan_lqg_mp_picks_the_best_scoring_candidate():
    world = World.from_config(
        WorldConfig.model_validate(
            {
                "bounds": [[0, 10], [0, 10]],
                "obstacles": [{"type": "box", "center": [5, 5], "size": [3, 3]}],
            }
        )
    )
    result = plan_lqg_mp(
        world,
        linear_robot(),
        np.array([1.0, 1.0]),
        np.array([9.0, 9.0]),
        candidates=5,
        time_per_candidate=0.5,
    )
    assert len(result.scores) == 5 and result.score == result.scores.max()
    assert len(result.states) >= 2
