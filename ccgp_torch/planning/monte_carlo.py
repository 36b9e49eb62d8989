"""A path's risk by Monte Carlo in the known world: executions of the noisy robot, counted.

`monte_carlo_risk` executes the path `trials` times with the robot's own noise model,
estimator and tracker in the world the plan names, and reports the observed failure with its
one-sided Clopper-Pearson bound at `confidence`. Assumptions, stated once:
- the world and the noise model are the true ones (what `ccgp plan`'s executions use): the
  estimate is of the execution's failure as the toolkit simulates it, not of a robot whose
  noise or world differs;
- executions are independent, so `bound` >= the true failure with probability `confidence`
  (exact binomial; an estimate with a confidence level, not a deterministic bound), and each
  execution counts once however many of its steps collide (no double count, no per-step model);
- the allocation estimates several paths and keeps the shortest within the budget, which
  selects the lucky estimates a little: a required verification (fresh seeds) is the check
  of the one returned.
The GP takes no part in the number.

The linear robot and the Dubins car in a world of boxes and circles and an arm of spheres and
cylinders in a Scene run compiled (compiled_executions.py: one execution at a time, each
stopping at its first collision); the other robots and worlds run execution.execute_path
(torch, batched: a mesh world, an arm with boxes). An arm's cylinders execute as the spheres
that contain them (ArmRobot.sphere_cover: its clearance is at most the arm's, 0-1.7 mm less
for the shipped 7-DoF arm on 4000 random configurations), so such an execution collides
whenever the arm's would: the estimate is then of a slightly larger event, an upper bound of
the arm's failure in distribution. Both draw their own noise from the seed; their failure
rates agree in distribution (tests/test_monte_carlo.py).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import torch

from ccgp_torch.planning.compiled_arm import arm_arrays, made_of_spheres
from ccgp_torch.planning.compiled_executions import dubins_trials, tracked_trials
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.risk import ObservedRisk, observe_until
from ccgp_torch.robots import ArmRobot, DubinsRobot, Robot
from ccgp_torch.robots.linear import LinearRobot
from ccgp_torch.seeds import derive
from ccgp_torch.worlds import Scene, World
from ccgp_torch.worlds.world import NO_DISC_GEOMETRY

MONTE_CARLO_TRIALS = 1000  # executions behind an estimate: a 2 % risk is bounded by ~2.8 %
MONTE_CARLO_CONFIDENCE = 0.95
MONTE_CARLO_LOOKS = 4  # batches of MONTE_CARLO_TRIALS a path near the allocation's target gets
_NO_ARM = arm_arrays(None, None, None)


def monte_carlo_risk(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    waypoint_spacing: float,
    seed: int,
    target: float | None = None,
    trials: int = MONTE_CARLO_TRIALS,
    confidence: float = MONTE_CARLO_CONFIDENCE,
) -> ObservedRisk:
    """The risk of executing the path `states` (M, D) from executions (module docstring);
    `seed` fixes their noise. Without a `target`: `trials` executions, `bound` their upper
    bound at `confidence`. With one (the allocation's): up to MONTE_CARLO_LOOKS batches of
    `trials`, until the bound is within the target or cannot get there (risk.observe_until,
    each look's bound Bonferroni-corrected), so a path near the target gets more executions."""
    states = np.asarray(states, dtype=np.float64)

    def run(count: int, look: int) -> np.ndarray:
        look_seed = seed if look == 0 else derive(seed, look)
        return execution_success(robot, world, states, waypoint_spacing, count, look_seed)

    if target is None:
        return ObservedRisk.of(run(trials, 0), confidence)
    return observe_until(run, MONTE_CARLO_LOOKS * trials, MONTE_CARLO_LOOKS, target, confidence)


def execution_success(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    waypoint_spacing: float,
    trials: int,
    seed: int,
) -> np.ndarray:
    """(trials,) whether each execution of the path `states` (M, D) reached the goal without
    a collision (execute_path's verdict; compiled where `compiled_executions` says)."""
    if not compiled_executions(robot, world):
        return execute_path(robot, world, states, trials, seed, waypoint_spacing).success
    first, reached = compiled_outcomes(robot, world, states, waypoint_spacing, trials, seed)
    return reached & (first < 0)


def compiled_outcomes(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    waypoint_spacing: float,
    trials: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(trials,) each compiled execution's first colliding step (-1: none) and whether it
    reached the goal, for a robot and world `compiled_executions` accepts."""
    waypoints = np.ascontiguousarray(robot.reference_path(states, waypoint_spacing))
    if isinstance(robot, DubinsRobot):
        assert isinstance(world, World)  # (for mypy)
        return _dubins_outcomes(robot, world, waypoints, trials, seed)
    if isinstance(robot, ArmRobot):  # its joints track as the linear robot does
        spheres = robot.sphere_cover  # (itself when made of spheres)
        assert spheres is not None and spheres.joints is not None  # (for mypy)
        assert spheres.check_spacing is not None and isinstance(world, Scene)
        tracker, planar, spacing = spheres.joints, NO_DISC_GEOMETRY, spheres.check_spacing
        arm = arm_arrays(None, spheres, world)
    else:
        assert isinstance(robot, LinearRobot) and isinstance(world, World)  # (for mypy)
        tracker, planar, spacing = robot, world.disc_geometry(), 0.0
        arm = _NO_ARM
    noise = np.array(
        [
            math.sqrt(tracker.motion_noise),
            math.sqrt(tracker.observation_noise),
            math.sqrt(tracker.initial_covariance),
            tracker.control_limit,
            tracker.goal_tolerance,
        ]
    )
    return tracked_trials(
        waypoints,
        lqr_gain(tracker),
        kalman_gains(tracker),
        noise,
        tracker.max_steps,
        trials,
        np.random.default_rng(seed),
        planar,
        arm,
        spacing,
    )


def _dubins_outcomes(
    car: DubinsRobot, world: World, references: np.ndarray, trials: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """compiled_outcomes of the Dubins car along its dense reference poses (W, 3)."""
    width = len(references)
    settings = [car.speed, car.dt, car.max_turn_rate, car.goal_tolerance, car.step_limit(width)]
    return dubins_trials(
        references,
        car.turn_rates(torch.as_tensor(references)).numpy(),
        np.ascontiguousarray(lqr_gain(car)[0]),
        np.array(settings + [min(width, car.search_window)], dtype=np.float64),
        np.array(car.control_noise, dtype=np.float64),
        np.array(car.observation_noise, dtype=np.float64),
        trials,
        np.random.default_rng(seed),
        world.disc_geometry(),
    )


def compiled_executions(robot: Robot, world: World | Scene) -> bool:
    """Whether the robot's executions in `world` run compiled: the linear robot and the Dubins
    car in a world of boxes and circles, and an arm of spheres and cylinders in a Scene (the
    MotionBenchMaker Panda, the shipped arms: the cylinders as the spheres that contain them),
    thousands in milliseconds to a second where torch takes seconds to minutes."""
    if isinstance(robot, ArmRobot):
        checks = robot.joints is not None and robot.check_spacing is not None
        spheres = robot.sphere_cover
        return checks and spheres is not None and made_of_spheres(spheres, world)
    planar = isinstance(robot, LinearRobot | DubinsRobot)
    return planar and isinstance(world, World) and not world.num_bodies


@lru_cache(maxsize=16)
def lqr_gain(robot: LinearRobot | DubinsRobot) -> np.ndarray:
    """The robot's LQR gain, once a robot (its Riccati solve took 0.5-5 ms a call, a third of
    an estimate's time on the demo's path; shared, not to be written)."""
    return robot.lqr_gain()


@lru_cache(maxsize=16)
def kalman_gains(robot: LinearRobot) -> np.ndarray:
    """(S, D, D) the Kalman gain of each step (LinearRobot.kalman_update from the initial
    covariance; data-independent), up to the step where it stops changing: later steps use
    the last."""
    cov = robot.initial_covariance * torch.eye(robot.state_dim, dtype=torch.float64)
    gains: list[torch.Tensor] = []
    for _ in range(robot.max_steps):
        gain, cov = robot.kalman_update(cov)
        if gains and torch.equal(gain, gains[-1]):
            break
        gains.append(gain)
    return torch.stack(gains).numpy()
