"""The Monte Carlo path risk (ccgp_torch.planning.monte_carlo): its compiled segment test
against World.segment_distance and its screened arm check against ArmRobot.swept_clearance,
its compiled executions (the disc's, the Panda's) against execute_path's in distribution,
and its bound against the Clopper-Pearson closed form."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import torch
from scipy.stats import norm

from ccgp_torch.config import ArmRobotConfig, SceneConfig, WorldConfig, validate_config
from ccgp_torch.planning.compiled_arm import (
    arm_arrays,
    arm_collides,
    dense_reference,
    sample_count,
    unsure,
)
from ccgp_torch.planning.compiled_executions import (
    _blocks,
    _nearest,
    _segment_collides,
)
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.monte_carlo import (
    compiled_executions,
    execution_success,
    kalman_gains,
    monte_carlo_risk,
)
from ccgp_torch.planning.risk import clopper_pearson_upper
from ccgp_torch.polylines import densify
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import World, load_world
from ccgp_torch.worlds.scene import Scene
from tests.helpers import REPO, TINY_WORLD, dubins_robot, linear_robot

WORLD = World.from_config(WorldConfig.model_validate(TINY_WORLD))
PAST_THE_BOX = np.array([[0.5, 2.2], [5.5, 2.2]])  # 0.2 m below the box's side at y = 2.5


@pytest.mark.parametrize("radius", [0.1, 0.0])  # a point robot (random10's) enters boxes
def test_the_segment_test_is_the_sign_of_the_segment_distance(radius):
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD | {"robot_radius": radius}))
    rng = np.random.default_rng(0)
    start = rng.uniform(1.0, 5.0, (4000, 2))  # around both obstacles
    end = start + rng.normal(0.0, 0.6, (4000, 2))
    end[:50] = start[:50]  # points
    end[50:100, 1] = start[50:100, 1]  # horizontal, parallel to the box's sides
    distance = world.segment_distance(torch.as_tensor(start), torch.as_tensor(end)).numpy()
    geometry = world.disc_geometry()
    ours = [_segment_collides(*a, *b, *geometry) for a, b in zip(start, end, strict=True)]
    assert 0.1 < (distance < 0).mean() < 0.9 and (abs(distance) < 0.02).sum() > 20
    np.testing.assert_array_equal(ours, distance < 0)


def test_the_nearest_waypoint_is_the_brute_force_argmin():
    # Along a wandering x, with the lazy block bounds kept from step to step as the tracker
    # keeps them (and the target moving ahead as it does).
    rng = np.random.default_rng(1)
    for _ in range(100):
        waypoints = np.cumsum(rng.normal(0.0, 0.5, (int(rng.integers(1, 120)), 2)), axis=0)
        waypoints[rng.integers(len(waypoints))] = waypoints[0]  # a tie: the first one wins
        centres, spans = _blocks(waypoints)
        kept = rng.random() < 0.8  # bounds kept from step to step, or none kept
        keys, travel, target = np.full(len(centres) if kept else 0, -np.inf), 0.0, 0
        x = rng.normal(0.0, 2.0, 2)
        for _ in range(40):
            step = rng.normal(0.0, rng.choice([0.01, 0.3, 2.0]), 2)
            x, travel = x + step, travel + float(np.linalg.norm(step))
            target = min(len(waypoints) - 1, target + int(rng.integers(0, 2)))
            gaps = ((waypoints[target:] - x) ** 2).sum(-1)
            found = _nearest(waypoints, centres, spans, x, target, keys, travel)
            assert found == target + gaps.argmin()


def test_the_compiled_executions_fail_as_execute_paths_do():
    robot, trials = linear_robot(), 4000
    ours = execution_success(robot, WORLD, PAST_THE_BOX, 0.5, trials, seed=1)
    torch_runs = execute_path(robot, WORLD, PAST_THE_BOX, trials, seed=2, waypoint_spacing=0.5)
    _assert_same_failure(ours, torch_runs.success)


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


def test_the_compiled_car_fails_as_execute_paths_does():
    car, states = dubins_robot(), np.array([[0.5, 2.36, 0.0], [5.5, 2.36, 0.0]])  # 2 cm clear
    ours = execution_success(car, WORLD, states, 0.5, 3000, seed=1)
    torch_runs = execute_path(car, WORLD, states, 600, seed=2, waypoint_spacing=0.5)
    _assert_same_failure(ours, torch_runs.success)


def test_a_mesh_world_runs_execute_path():
    world, robot = load_world(REPO / "configs" / "worlds" / "indoor.yaml"), linear_robot()
    states = np.array([[1.0, 1.0], [3.0, 1.5]])
    assert not compiled_executions(robot, world)
    risk = monte_carlo_risk(robot, world, states, 0.5, seed=5, trials=64)
    trials = execute_path(robot, world, states, 64, seed=5, waypoint_spacing=0.5)
    assert risk.failures == int((~trials.success).sum())


def _assert_same_failure(ours: np.ndarray, theirs: np.ndarray) -> None:
    """Two independent samples of one failure probability: a two-proportion z-test at 0.1 %."""
    a, b = 1 - ours.mean(), 1 - theirs.mean()
    pooled = (a + b) / 2
    z = (a - b) / np.sqrt(pooled * (1 - pooled) * (1 / len(ours) + 1 / len(theirs)))
    assert 0.05 < b < 0.95
    assert abs(z) < norm.ppf(0.9995)


def test_with_a_target_a_close_verdict_gets_more_executions():
    robot = linear_robot()
    once = monte_carlo_risk(robot, WORLD, PAST_THE_BOX, 0.5, seed=6, trials=200)
    assert 0.05 < once.rate < 0.9
    # Clearly within, clearly over: the first batch decides, at the Bonferroni confidence.
    for target in (0.999, once.rate / 4):
        risk = monte_carlo_risk(robot, WORLD, PAST_THE_BOX, 0.5, seed=6, target=target, trials=200)
        assert risk.trials == 200 and risk.failures == once.failures
        assert risk.confidence == pytest.approx(1 - 0.05 / 4)
    near = monte_carlo_risk(robot, WORLD, PAST_THE_BOX, 0.5, seed=6, target=once.upper, trials=200)
    assert near.trials > 200


# ------------------------------------------------------------------ an arm made of spheres
@pytest.fixture(scope="module")
def shelf():
    """The shipped spherized Panda with a large motion noise, and a shelf board, a post and
    a ball in front of it (tests/test_compiled_arm.py's scene)."""
    files = {"urdf": "panda/panda_spherized.urdf", "srdf": "panda/panda.srdf"}
    config = ArmRobotConfig(**files, group="panda_arm", self_collision=True, motion_noise=1e-3)
    obstacles = [
        {"type": "box", "center": [0.55, 0.0, 0.45], "size": [0.3, 0.8, 0.04]},
        {"type": "box", "center": [-0.4, -0.4, 0.5], "size": [0.1, 0.1, 1.0]},
        {"type": "sphere", "center": [0.4, 0.35, 0.7], "radius": 0.1},
    ]
    scene = validate_config(SceneConfig, {"kind": "scene", "obstacles": obstacles}, "t", None)
    return make_robot(config), Scene.from_config(scene)


def test_the_screened_arm_check_is_the_sampled_check(shelf):
    # Motions from configurations near a reference path: the screen (a bound from the dense
    # reference's clearances) never skips a motion the sampled check finds colliding.
    arm, scene = shelf
    rng = np.random.default_rng(2)
    low, high = arm.state_bounds(None).T
    arrays = arm_arrays(None, arm, scene)
    verdicts = []
    for _ in range(12):
        a = rng.uniform(low, high)
        waypoints = densify(np.array([a, np.clip(a + rng.normal(0, 0.5, 7), low, high)]), 0.1)
        dense, clearances, reach = dense_reference(waypoints, arrays)
        hint = np.zeros(2, int)  # kept from motion to motion: scans start anywhere
        for _ in range(20):
            target = int(rng.integers(len(waypoints)))
            start = waypoints[target] + rng.normal(0.0, 0.04, 7)
            end = start + rng.normal(0.0, 0.04, 7)
            count, out = sample_count(start, end, 0.02), np.empty((64, 7))
            screen = (dense, clearances, reach, arrays[3][1], arrays[3][4], hint, out)
            doubtful = unsure(start, end, 0, count, target, *screen)
            ours = doubtful > 0 and arm_collides(out[:doubtful], arrays)
            sampled = arm.swept_clearance(scene, torch.as_tensor(start), torch.as_tensor(end))
            verdicts.append((ours, bool(sampled < 0)))
    ours, truth = np.array(verdicts).T
    assert 0.1 < truth.mean() < 0.9
    np.testing.assert_array_equal(ours, truth)


def test_the_compiled_arm_executions_fail_as_execute_paths_do(shelf):
    arm, scene = shelf
    states = np.array(
        [
            [-1.88, 1.70, 1.79, -1.59, 1.86, 2.27, 0.92],
            [-1.37, 1.40, 2.84, -1.47, 1.63, 3.80, 0.73],
        ]
    )
    assert compiled_executions(arm, scene)
    ours = execution_success(arm, scene, states, 0.1, 2000, seed=1)
    torch_runs = execute_path(arm, scene, states, 1000, seed=2, waypoint_spacing=0.1)
    _assert_same_failure(ours, torch_runs.success)


# ------------------------------------------------------------------ an arm of cylinders
@pytest.fixture(scope="module")
def arm7():
    """The shipped 7-DoF arm (capsules: cylinders with end spheres) in its table scene."""
    robot = ArmRobotConfig(urdf="arm_7dof.urdf", motion_noise=1e-3, observation_noise=1e-4)
    return make_robot(robot), load_world(REPO / "configs/worlds/arm7_table.yaml")


def test_the_sphere_cover_contains_the_arms_cylinders(arm7):
    # Points uniform in every cylinder lie in a cover sphere on the same link; so the cover's
    # clearance is at most the arm's, and (measured) within 2 mm of it.
    arm, scene = arm7
    cover = arm.sphere_cover
    assert cover is not None and cover.sphere_cover is cover
    rng = np.random.default_rng(0)
    spheres = [(link, pose[:3, 3], shape.radius) for link, shape, pose in cover.shapes]
    cylinders = [s for s in arm.shapes if isinstance(s[1], fcl.Cylinder)]
    assert cylinders and len(cover.shapes) > len(arm.shapes)
    for link, cylinder, pose in cylinders:
        r, half = cylinder.radius, cylinder.lz / 2
        radius, angle = r * np.sqrt(rng.uniform(size=2000)), rng.uniform(0, 2 * np.pi, 2000)
        local = np.c_[
            radius * np.cos(angle), radius * np.sin(angle), rng.uniform(-half, half, 2000)
        ]
        points = local @ pose[:3, :3].T + pose[:3, 3]
        own = [(c, R) for carrier, c, R in spheres if carrier == link]
        inside = np.min([np.linalg.norm(points - c, axis=1) - R for c, R in own], axis=0)
        assert inside.max() <= 1e-12
    low, high = arm.state_bounds(scene).T
    q = torch.as_tensor(rng.uniform(low, high, size=(1000, 7)))
    theirs, ours = arm.clearance(scene, q).numpy(), cover.clearance(scene, q).numpy()
    assert np.all(ours[theirs < 0] < 0)
    free = theirs > 0
    assert 0.05 < free.mean() < 0.95
    assert np.all((theirs - ours)[free] >= -1e-12) and np.all((theirs - ours)[free] < 2e-3)


@pytest.mark.slow
def test_the_covered_arm_executions_fail_as_execute_paths_do(arm7):
    # The 8.38 rad path the 7-DoF pipeline returned with collection seed 23 (it grazes the
    # table: about half of its executions collide).
    arm, scene = arm7
    states = np.array(
        [
            [-2.5, 0.9, 0.0, 0.9, 0.0, 0.3, 0.0],
            [-0.029, 1.205, 0.462, 0.541, 1.044, -0.17, 1.251],
            [1.307, 1.107, -0.735, 0.03, -0.819, 1.39, 1.085],
            [1.5, 0.3, 0.0, 0.9, 0.0, 0.3, 0.0],
        ]
    )
    assert compiled_executions(arm, scene)
    ours = execution_success(arm, scene, states, 0.1, 2000, seed=1)
    torch_runs = execute_path(arm, scene, states, 150, seed=2, waypoint_spacing=0.1)
    _assert_same_failure(ours, torch_runs.success)
