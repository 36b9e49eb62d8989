"""LQG-MP (van den Berg, Abbeel and Goldberg, IJRR 2011), the baseline, for the linear robot.

Plan K candidate paths with RRT and a plain collision check, propagate the a-priori
distribution of the closed-loop system (Kalman filter + LQR) along each, and keep the path most
likely to avoid collision. Choices, following the paper's code: the nominal trajectory is the
path's waypoints (one per time step), the LQR weights are C = D = I, the initial covariance
is 0.1 I, control limits are ignored (the method is linear-Gaussian), and the score is
prod_i P(no collision at waypoint i) with P = Phi(d(w_i) / sigma_i), sigma_i the standard
deviation of the position along its worst direction (the largest eigenvalue).

Deviation dynamics about the nominal (y = x - w, y_hat = x_hat - w, u = u* - L y_hat):
    y'     = y - L y_hat + m
    y_hat' = (I - L) y_hat + K (y - y_hat + m + n)      (K: the filter's gain at t + 1)
so X = [y; y_hat] evolves as X' = F X + G [m; n] and Sigma' = F Sigma F^T + G W G^T.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch
from scipy.stats import norm

from ccgp_torch.config import WAYPOINT_SPACING
from ccgp_torch.polylines import densify
from ccgp_torch.robots import LinearRobot
from ccgp_torch.seeds import lqg_mp_seeds
from ccgp_torch.worlds import World


def lqg_mp_robot(robot: LinearRobot) -> LinearRobot:
    """The robot as LQG-MP models it: LQR weights C = D = I, initial covariance 0.1 I."""
    return replace(robot, state_weight=1.0, control_weight=1.0, initial_covariance=0.1)


def position_covariances(robot: LinearRobot, steps: int) -> np.ndarray:
    """A-priori covariance of the true position's deviation at steps 0 .. steps.

    Returns:
        (steps + 1, 2, 2) covariances, m^2.
    """
    eye, zero = np.eye(2), np.zeros((2, 2))
    gain_lqr = robot.lqr_gain()
    noise = np.block([[robot.motion_noise * eye, zero], [zero, robot.observation_noise * eye]])
    p0 = robot.initial_covariance * eye
    sigma = np.block([[p0, zero], [zero, zero]])  # the estimate starts at the nominal start
    cov = torch.as_tensor(p0)
    out = [sigma[:2, :2]]
    for _ in range(steps):
        gain_kf, cov = robot.kalman_update(cov)
        k = gain_kf.numpy()
        f = np.block([[eye, -gain_lqr], [k, eye - gain_lqr - k]])
        g = np.block([[eye, zero], [k, k]])
        sigma = f @ sigma @ f.T + g @ noise @ g.T
        out.append(sigma[:2, :2])
    return np.stack(out)


def path_score(world: World, waypoints: np.ndarray, covariances: np.ndarray) -> float:
    """prod_i Phi(d(w_i) / sigma_i) over the (W, 2) waypoints with their (W, 2, 2) covariances."""
    d = world.signed_distance(torch.as_tensor(waypoints)).numpy()
    sigma = np.sqrt(np.linalg.eigvalsh(covariances)[:, -1])
    return float(np.prod(norm.cdf(d / np.maximum(sigma, 1e-12))))


@dataclass(frozen=True)
class LQGMPResult:
    """The chosen path, its score, and every candidate's score."""

    states: np.ndarray
    score: float
    scores: np.ndarray
    planning_time_s: float


def plan_lqg_mp(
    world: World,
    robot: LinearRobot,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    candidates: int = 100,
    planner: str = "RRT",
    time_per_candidate: float = 1.0,
    waypoint_spacing: float = WAYPOINT_SPACING,
    seed: int = 0,
) -> LQGMPResult:
    """Plan `candidates` geometric paths and return the one LQG-MP scores best.

    Raises:
        PlanningError: from the planner, when start or goal is invalid.
    """
    from ccgp_torch.planning.ompl import plan_path  # OMPL only where planning happens
    from ccgp_torch.planning.validators import GeometricValidator

    model = lqg_mp_robot(robot)
    best, best_score, scores, elapsed = None, -1.0, [], 0.0
    for candidate_seed in lqg_mp_seeds(seed, candidates):
        result = plan_path(
            GeometricValidator(world, robot),
            world.bounds,
            start,
            goal,
            planner=planner,
            time_limit=time_per_candidate,
            seed=candidate_seed,
        )
        elapsed += result.planning_time_s
        if not result.solved:
            continue
        waypoints = densify(result.states, waypoint_spacing)
        score = path_score(world, waypoints, position_covariances(model, len(waypoints) - 1))
        scores.append(score)
        if score > best_score:
            best, best_score = result.states, score
    return LQGMPResult(
        states=best if best is not None else np.zeros((0, 2)),
        score=best_score if best is not None else float("nan"),
        scores=np.array(scores),
        planning_time_s=elapsed,
    )
