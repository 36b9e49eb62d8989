"""A path's risk by Monte Carlo in the known world: executions of the noisy robot, counted.

`monte_carlo_risk` executes the path `trials` times with the robot's own noise model,
estimator and tracker in the world the plan names, and reports the observed failure with its
one-sided Clopper-Pearson bound at `confidence`. Assumptions, stated once:
- the world and the noise model are the true ones (what `ccgp plan`'s executions use): the
  estimate is of the execution's failure as the toolkit simulates it, not of a robot whose
  noise or world differs;
- executions are independent, so `bound` >= the true failure with probability `confidence`
  (exact binomial; an estimate with a confidence level, not a deterministic bound), and each
  execution counts once however many of its steps collide (no double count, no per-step model).
The GP takes no part in the number.

The linear robot in a world of boxes and circles runs compiled (`_linear_trials`, a twin of
LinearRobot.track and World.segment_distance's sign written for one execution at a time, so
that it stops at the first collision); every other robot and world runs
execution.execute_path (torch, batched). Both draw their own noise from the seed; their
failure rates agree in distribution (tests/test_monte_carlo.py).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np
import torch

from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.risk import ObservedRisk
from ccgp_torch.robots import Robot
from ccgp_torch.robots.linear import LinearRobot
from ccgp_torch.worlds import Scene, World

MONTE_CARLO_TRIALS = 1000  # executions behind an estimate: a 2 % risk is bounded by ~2.8 %
MONTE_CARLO_CONFIDENCE = 0.95
BLOCK = 8  # waypoints per ball of the compiled tracker's nearest-waypoint search


def monte_carlo_risk(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    waypoint_spacing: float,
    seed: int,
    trials: int = MONTE_CARLO_TRIALS,
    confidence: float = MONTE_CARLO_CONFIDENCE,
) -> ObservedRisk:
    """The risk of executing the path `states` (M, D), from `trials` executions (module
    docstring): its `bound` is their one-sided upper bound at `confidence`; `seed` fixes their
    noise."""
    states = np.asarray(states, dtype=np.float64)
    success = execution_success(robot, world, states, waypoint_spacing, trials, seed)
    return ObservedRisk.of(success, confidence)


def execution_success(
    robot: Robot,
    world: World | Scene,
    states: np.ndarray,
    waypoint_spacing: float,
    trials: int,
    seed: int,
) -> np.ndarray:
    """(trials,) whether each execution of the path `states` (M, D) reached the goal without
    a collision (execute_path's verdict; compiled where the module docstring says)."""
    if isinstance(robot, LinearRobot) and isinstance(world, World) and not world.num_bodies:
        waypoints = robot.reference_path(states, waypoint_spacing)
        first, reached = _linear_trials(
            np.ascontiguousarray(waypoints, dtype=np.float64),
            robot.lqr_gain(),
            kalman_gains(robot),
            *world.disc_geometry(),
            math.sqrt(robot.motion_noise),
            math.sqrt(robot.observation_noise),
            math.sqrt(robot.initial_covariance),
            robot.control_limit,
            robot.goal_tolerance,
            robot.max_steps,
            trials,
            np.random.default_rng(seed),
        )
        return reached & (first < 0)
    return execute_path(robot, world, states, trials, seed, waypoint_spacing).success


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


@numba.njit(cache=True)
def _box_gap(ax, ay, bx, by, cx, cy, hx, hy):
    """The distance between the segment a-b and the box of centre c, half sizes h (0 when they
    meet): Liang-Barsky clipping tests the crossing; disjoint, the closest pair has an end of
    the segment or a corner of the box."""
    dx, dy = bx - ax, by - ay
    low, high = 0.0, 1.0
    for start, step, lo, hi in ((ax, dx, cx - hx, cx + hx), (ay, dy, cy - hy, cy + hy)):
        if step == 0.0:
            if start < lo or start > hi:
                low, high = 1.0, 0.0
        else:
            s0, s1 = (lo - start) / step, (hi - start) / step
            low, high = max(low, min(s0, s1)), min(high, max(s0, s1))
    if low <= high:
        return 0.0
    gap = np.inf
    for px, py in ((ax, ay), (bx, by)):
        qx, qy = max(abs(px - cx) - hx, 0.0), max(abs(py - cy) - hy, 0.0)
        gap = min(gap, math.hypot(qx, qy))
    length2 = dx * dx + dy * dy
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            kx, ky = cx + sx * hx, cy + sy * hy
            s = 0.0 if length2 == 0.0 else ((kx - ax) * dx + (ky - ay) * dy) / length2
            s = min(max(s, 0.0), 1.0)
            gap = min(gap, math.hypot(ax + s * dx - kx, ay + s * dy - ky))
    return gap


@numba.njit(cache=True)
def _segment_collides(ax, ay, bx, by, boxes, half, circles, radii, radius):
    """Whether the robot disc collides anywhere on the segment a-b: World.segment_distance < 0
    (a box's signed distance is below the radius only where the segment comes nearer than it;
    inside a box its gap is 0)."""
    # The segment's bounding box grown by the radius: an obstacle outside it is too far.
    low_x, high_x = min(ax, bx) - radius, max(ax, bx) + radius
    low_y, high_y = min(ay, by) - radius, max(ay, by) + radius
    for j in range(len(boxes)):
        cx, cy, hx, hy = boxes[j, 0], boxes[j, 1], half[j, 0], half[j, 1]
        if cx + hx < low_x or cx - hx > high_x or cy + hy < low_y or cy - hy > high_y:
            continue
        if _box_gap(ax, ay, bx, by, cx, cy, hx, hy) < radius:
            return True
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    for j in range(len(circles)):
        cx, cy, r = circles[j, 0], circles[j, 1], radii[j]
        if cx + r < low_x or cx - r > high_x or cy + r < low_y or cy - r > high_y:
            continue
        s = 0.0 if length2 == 0.0 else ((cx - ax) * dx + (cy - ay) * dy) / length2
        s = min(max(s, 0.0), 1.0)
        if math.hypot(ax + s * dx - cx, ay + s * dy - cy) < r + radius:
            return True
    return False


@numba.njit(cache=True)
def _blocks(waypoints):
    """(B, D) centres and (B,) radii of balls around each BLOCK consecutive waypoints (their
    mean; the farthest of them), for `_nearest` to skip the blocks too far to hold it."""
    count = (len(waypoints) + BLOCK - 1) // BLOCK
    centres, spans = np.zeros((count, waypoints.shape[1])), np.zeros(count)
    for b in range(count):
        block = waypoints[b * BLOCK : (b + 1) * BLOCK]
        for d in range(waypoints.shape[1]):
            centres[b, d] = block[:, d].mean()
        for k in range(len(block)):
            spans[b] = max(spans[b], np.sqrt(np.sum((block[k] - centres[b]) ** 2)))
    return centres, spans


@numba.njit(cache=True)
def _nearest(waypoints, centres, spans, x, target):
    """The first index k >= target of the waypoint nearest to x (LinearRobot.track's argmin),
    scanning only the blocks whose ball comes nearer than the best so far."""
    nearest, best = target, np.inf
    for b in range(target // BLOCK, len(centres)):
        reach = 0.0
        for d in range(len(x)):
            reach += (centres[b, d] - x[d]) ** 2
        reach = math.sqrt(reach) - spans[b]
        if reach > 0.0 and reach * reach > best * (1.0 + 1e-9):
            continue  # every waypoint of the block is farther than the best
        for k in range(max(target, b * BLOCK), min((b + 1) * BLOCK, len(waypoints))):
            gap = 0.0
            for d in range(len(x)):
                gap += (waypoints[k, d] - x[d]) ** 2
            if gap < best:
                nearest, best = k, gap
    return nearest


@numba.njit(cache=True)
def _linear_trials(
    waypoints,
    lqr,
    kalman,
    boxes,
    half,
    circles,
    radii,
    radius,
    motion_std,
    observation_std,
    initial_std,
    control_limit,
    goal_tolerance,
    max_steps,
    trials,
    rng,
):
    """(trials,) the first colliding step of each execution (-1: none) and whether it reached
    the goal: LinearRobot.track's tracker and stopping rule, one execution at a time, each
    step's segment (from the previous true state; the first from waypoint 0) checked in the
    plane (its first two coordinates), until the first collision. `rng` is a numpy
    Generator (its normals in numba are numpy's ziggurat, 7x faster than np.random's)."""
    last, dim = len(waypoints) - 1, waypoints.shape[1]
    centres, spans = _blocks(waypoints)
    first = np.full(trials, -1)
    reached = np.zeros(trials, dtype=np.bool_)
    x, x_hat = np.empty(dim), np.empty(dim)
    u, z, innovation = np.empty(dim), np.empty(dim), np.empty(dim)
    for trial in range(trials):
        for d in range(dim):
            x[d] = waypoints[0, d] + initial_std * rng.standard_normal()
            x_hat[d] = waypoints[0, d]
        px, py = waypoints[0, 0], waypoints[0, 1]
        target = 0
        for step in range(max_steps):
            # Target: the waypoint after the nearest one at or ahead of the current target.
            nearest = _nearest(waypoints, centres, spans, x_hat, target)
            target = max(target, min(nearest + 1, last))
            for d in range(dim):
                u[d] = 0.0
                for e in range(dim):
                    u[d] -= lqr[d, e] * (x_hat[e] - waypoints[target, e])
                u[d] = min(max(u[d], -control_limit), control_limit)
            for d in range(dim):
                x[d] += u[d] + motion_std * rng.standard_normal()
            for d in range(dim):
                z[d] = x[d] + observation_std * rng.standard_normal()
            settled = min(step, len(kalman) - 1)  # (an index: a view costs a refcount)
            for d in range(dim):
                x_hat[d] += u[d]  # the prior
                innovation[d] = z[d] - x_hat[d]
            for d in range(dim):
                for e in range(dim):
                    x_hat[d] += kalman[settled, d, e] * innovation[e]
            if _segment_collides(px, py, x[0], x[1], boxes, half, circles, radii, radius):
                first[trial] = step
                break
            px, py = x[0], x[1]
            if target == last:
                gap = 0.0
                for d in range(dim):
                    gap += (x_hat[d] - waypoints[last, d]) ** 2
                if math.sqrt(gap) < goal_tolerance:
                    reached[trial] = True
                    break
    return first, reached
