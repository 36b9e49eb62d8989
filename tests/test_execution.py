"""Execution trials: collisions on the segments between states, outcomes, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.config import WorldConfig
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.polylines import densify, path_length
from ccgp_torch.worlds import World
from tests.helpers import linear_robot

QUIET = linear_robot(motion_noise=1e-12, observation_noise=1e-12)


def world(*obstacles: dict) -> World:
    cfg = {"bounds": [[0, 10], [0, 10]], "obstacles": list(obstacles)}
    return World.from_config(WorldConfig.model_validate(cfg))


def test_densify_keeps_vertices_spacing_and_length():
    w = densify(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]), 0.5)
    assert np.allclose(w[[0, 4, -1]], [[0, 0], [2, 0], [2, 1]])
    assert np.linalg.norm(np.diff(w, axis=0), axis=1).max() <= 0.5 + 1e-12
    assert path_length(w) == pytest.approx(3.0) and path_length(w[:1]) == 0.0


def test_clear_path_succeeds_and_reports_its_clearance():
    w = world({"type": "circle", "center": [5.0, 5.0], "radius": 1.0})
    r = execute_path(QUIET, w, np.array([[1.0, 1.0], [9.0, 1.0]]), trials=4, seed=0)
    assert r.success.all() and (r.first_collision == -1).all()
    # The straight run along y = 1 passes 4 m from the centre of the r = 1 circle: clearance 3 m.
    np.testing.assert_allclose(r.min_distance, 3.0, atol=1e-5)


def test_collision_between_states_is_caught():
    # A 5 cm wall between two consecutive states: no state is inside it, the segment crosses it.
    w = world({"type": "box", "center": [2.75, 1.0], "size": [0.05, 4.0]})
    path = np.array([[1.0, 1.0], [4.0, 1.0]])
    r = execute_path(QUIET, w, path, trials=3, seed=0)
    states = r.trajectories[0, : r.steps[0] + 1]
    assert (w.signed_distance(torch.as_tensor(states)).numpy() > 0).all()
    assert (r.first_collision >= 0).all() and not r.success.any()
    assert (r.min_distance < 0).all()


def test_noisy_trials_are_reproducible_and_mixed():
    w = world({"type": "box", "center": [5.0, 1.6], "size": [1.0, 1.0]})
    path = np.array([[1.0, 0.5], [9.0, 0.5]])
    robot = linear_robot()
    a = execute_path(robot, w, path, trials=200, seed=3)
    b = execute_path(robot, w, path, trials=200, seed=3)
    np.testing.assert_array_equal(a.success, b.success)
    np.testing.assert_array_equal(a.trajectories, b.trajectories)
    assert 0.0 < a.success_rate < 1.0  # 0.5 m of clearance against sigma ~ 0.3 m of noise
    assert a.summary()["trials"] == 200


@pytest.mark.parametrize("trials", [1, 7])
def test_shapes(trials):
    r = execute_path(QUIET, world(), np.array([[1.0, 1.0], [3.0, 3.0]]), trials=trials, seed=0)
    assert r.success.shape == r.steps.shape == (trials,)
    assert r.trajectories.shape[0] == trials and r.trajectories.shape[2] == 2
