"""LQR and Kalman filter against their scalar closed forms; the tracker's behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ccgp_torch.config import CollectConfig, load_config
from ccgp_torch.errors import ConfigError
from ccgp_torch.polylines import random_lines
from ccgp_torch.stages import run_collect
from tests.helpers import linear_robot


def test_lqr_gain_matches_scalar_riccati():
    robot = linear_robot(state_weight=10.0, control_weight=0.1)
    q, r = 10.0, 0.1
    # A = B = 1: P = Q + P - P^2 / (R + P)  =>  P^2 - Q P - Q R = 0,  K = P / (R + P).
    p = (q + math.sqrt(q * q + 4 * q * r)) / 2
    np.testing.assert_allclose(robot.lqr_gain(), p / (r + p) * np.eye(2), rtol=1e-10)


def test_kalman_covariance_converges_to_closed_form():
    robot = linear_robot(motion_noise=0.1, observation_noise=0.01)
    q, r = 0.1, 0.01
    # Posterior variance fixed point of p -> (p + q) r / (p + q + r):  p^2 + q p - q r = 0.
    p_star = (-q + math.sqrt(q * q + 4 * q * r)) / 2
    cov = torch.zeros(2, 2, dtype=torch.float64)
    for _ in range(50):
        _, cov = robot.kalman_update(cov)
    np.testing.assert_allclose(cov.numpy(), p_star * np.eye(2), rtol=1e-10)


def _straight(num: int, length: float, spacing: float = 0.5) -> tuple[torch.Tensor, torch.Tensor]:
    count = int(length / spacing) + 1
    xs = torch.linspace(0, length, count, dtype=torch.float64)
    path = torch.stack([xs, torch.zeros_like(xs)], -1)
    return path.expand(num, count, 2).clone(), torch.full((num,), count)


def test_estimation_error_matches_kalman_covariance():
    robot = linear_robot(max_steps=30)
    waypoints, lengths = _straight(4000, 100.0)  # long enough that no robot finishes
    rollout = robot.track(waypoints, lengths, torch.Generator().manual_seed(0))
    err = (rollout.estimates[-1] - rollout.true_states[-1]).numpy()  # (R, 2)
    p_star = (-0.1 + math.sqrt(0.01 + 4 * 0.1 * 0.01)) / 2
    np.testing.assert_allclose(np.cov(err.T), p_star * np.eye(2), atol=0.1 * p_star)


def test_noise_free_tracker_reaches_goal_with_monotone_targets():
    robot = linear_robot(motion_noise=1e-12, observation_noise=1e-12)
    waypoints, lengths = _straight(3, 6.0)
    rollout = robot.track(waypoints, lengths, torch.Generator().manual_seed(0))
    assert rollout.reached.all()
    target_x = rollout.targets[..., 0][rollout.active]
    assert torch.all(target_x.reshape(-1, 3).diff(dim=0) >= 0)
    # Each step moves at most the control limit per axis, and the robot ends near the goal.
    steps = rollout.true_states.diff(dim=0).abs()
    assert steps.max() <= robot.control_limit + 1e-9
    assert (rollout.estimates[-1] - waypoints[:, -1]).norm(dim=-1).max() < robot.goal_tolerance


def test_rollouts_are_reproducible_from_the_generator():
    robot = linear_robot(max_steps=50)
    waypoints, lengths = _straight(5, 10.0)
    a = robot.track(waypoints, lengths, torch.Generator().manual_seed(7))
    b = robot.track(waypoints, lengths, torch.Generator().manual_seed(7))
    assert torch.equal(a.true_states, b.true_states)


def test_collection_ends_a_rollout_where_the_robot_leaves_the_map(monkeypatch):
    """With motion noise the controller cannot hold, robots leave the 6 x 6 map: every pair
    collected is labelled at a state within the bounds grown by the paths' margin and the
    robot's stray distance (its distance at most that region's largest clearance, from a dense
    grid), while the same collection without the rule labels pairs metres beyond."""
    from ccgp_torch.collect import collect_rollouts
    from ccgp_torch.config import WorldConfig
    from ccgp_torch.worlds import World
    from tests.helpers import TINY_WORLD

    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    reach = 1.0 + linear_robot().stray  # the margin collected with below, and the stray
    side = torch.linspace(-reach, 6 + reach, 801)
    grid = torch.stack(torch.meshgrid(side, side, indexing="ij"), -1)
    most = float(world.signed_distance(grid.reshape(-1, 2).double()).max())
    robot = linear_robot(motion_noise=4.0)
    _, d, _, _ = collect_rollouts(robot, world, 300, 0, "true", 1.0, 0.5, 40)
    assert float(d.max()) <= most + 1e-9
    monkeypatch.setattr(
        type(robot), "off_map", lambda self, w, s, m: torch.zeros(s.shape[:-1], dtype=torch.bool)
    )
    _, d, _, _ = collect_rollouts(robot, world, 300, 0, "true", 1.0, 0.5, 40)
    assert float(d.max()) > most + 1.0


def test_pair_order_rollouts_keeps_whole_rollouts_where_time_keeps_first_steps():
    """A batch of 40 lines, half of its pairs kept, against the whole batch: `time` keeps the
    time-major sequence cut (each rollout's first steps, many rollouts without their ends),
    `rollouts` whole rollouts one after another, each equal to the whole batch's pairs of that
    rollout, at most the last one cut. Inputs, labels (state and swept) and the recorded swept
    column stay together."""
    from ccgp_torch.collect import collect_rollouts
    from ccgp_torch.config import WorldConfig
    from ccgp_torch.worlds import World
    from tests.helpers import TINY_WORLD

    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    common = {"seed": 0, "label_state": "true", "line_margin": 1.0, "waypoint_spacing": 0.5}
    common |= {"robots_per_batch": 40, "record_swept": True}
    for label in ("state", "swept"):
        x, d, ids, swept = collect_rollouts(
            linear_robot(), world, 3000, label=label, pair_order="time", **common
        )
        batch = int((ids < 40).sum())  # the first batch, whole, then more
        assert 200 < batch < 3000 - 40
        whole = {int(r): (x[ids == r], d[ids == r], swept[ids == r]) for r in ids[:batch]}
        for order in ("time", "rollouts"):
            kx, kd, kept_ids, ks = collect_rollouts(
                linear_robot(), world, batch // 2, label=label, pair_order=order, **common
            )
            kept, counts = kept_ids.unique(return_counts=True)
            for r, count in zip(kept.tolist(), counts.tolist(), strict=True):
                for column, expected in zip((kx, kd, ks), whole[r], strict=True):
                    same = column[kept_ids == r], expected[:count]  # a prefix, in time order
                    torch.testing.assert_close(*same, rtol=0, atol=0, equal_nan=True)
            full = torch.tensor([len(whole[r][0]) for r in kept.tolist()])
            blocks = len(kept_ids.unique_consecutive())
            if order == "rollouts":
                assert blocks == len(kept) < 40  # one block each, in order
                assert torch.equal(counts[:-1], full[:-1])  # whole, but for the last
            else:
                assert blocks > len(kept)  # interleaved, step by step
                assert int((counts < full).sum()) > 10
                assert torch.equal(kx, x[: batch // 2])  # the time-major sequence, cut


def test_focused_collection_anchors_its_share_of_paths_and_leaves_the_rest_as_before():
    bounds, focus = np.array([[0.0, 10.0], [0.0, 10.0]]), torch.tensor([[1.0, 2.0], [8.0, 7.0]])
    plain = random_lines(bounds, 400, 1.0, 0.5, torch.Generator().manual_seed(5))
    unset = random_lines(bounds, 400, 1.0, 0.5, torch.Generator().manual_seed(5), None, 0.5)
    assert all(torch.equal(a, b) for a, b in zip(plain, unset, strict=True))
    paths, lengths = random_lines(
        bounds, 400, 1.0, 0.5, torch.Generator().manual_seed(5), focus, 0.3
    )
    start, end = paths[:, 0], paths[torch.arange(400), lengths - 1]
    at = [(s[:, None] == focus).all(-1) for s in (start, end)]  # (400, 2) each: which focus state
    anchored = at[0].any(-1) | at[1].any(-1)
    # Binomial(400, 0.3): 120 +- 9.2; each end and each focus state about half of them.
    assert 90 < int(anchored.sum()) < 150
    for share in (at[0].any(-1), at[1].any(-1), at[0][:, 0] | at[1][:, 0]):
        assert 0.3 < float(share.sum()) / float(anchored.sum()) < 0.7
    assert not (at[0].any(-1) & at[1].any(-1)).any()  # one end only


def test_focus_states_must_have_the_robots_dimension(tiny_configs, tmp_path):
    config = load_config(CollectConfig, tiny_configs["collect"], ["focus=[[1.0, 2.0, 3.0]]"])
    with pytest.raises(ConfigError, match="field 'focus': each state needs 2 values"):
        run_collect(config, tmp_path / "data")
