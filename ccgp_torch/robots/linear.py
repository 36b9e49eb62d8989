"""The paper's 2D linear point robot with a Kalman filter and an infinite-horizon LQR tracker.

    x[t+1] = x[t] + u[t] + m,  m ~ N(0, q I)      (motion)
    z[t+1] = x[t+1] + n,       n ~ N(0, r I)      (observation)

The tracker follows a waypoint path: its target is the waypoint after the one nearest to the
estimate, searching only ahead of the current target, so the target index never decreases;
u = clip(-K (x_hat - target), +-u_max) with K from the discrete algebraic Riccati equation.
Rollouts are batched over R robots, each with its own padded waypoint path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import torch

from ccgp_torch.config import LinearRobotConfig
from ccgp_torch.devices import TensorOptions, options_of
from ccgp_torch.polylines import densify, random_lines
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.robots.rollout import Rollout, track_loop
from ccgp_torch.worlds import Scene, World


@dataclass(frozen=True)
class LinearRobot(PlanarRobot):
    """Dynamics, noise, Kalman filter and LQR of the linear robot (all isotropic; 2D for the
    point robot, one dimension per joint inside ArmRobot). The fields are LinearRobotConfig's
    (its defaults and units are the only ones): make one with `from_config`."""

    motion_noise: float
    observation_noise: float
    initial_covariance: float
    state_weight: float
    control_weight: float
    control_limit: float
    goal_tolerance: float
    max_steps: int
    state_dim: int = 2

    turning_radius = None  # plans in R^n (straight edges)

    @classmethod
    def from_config(cls, config: LinearRobotConfig) -> LinearRobot:
        return cls(**config.model_dump(exclude={"kind"}))

    def lqr_gain(self) -> np.ndarray:
        """(D, D) K of u = -K x for A = B = I, cost sum x'Cx + u'Du (infinite horizon)."""
        a = b = np.eye(self.state_dim)
        c, d = self.state_weight * a, self.control_weight * a
        p = scipy.linalg.solve_discrete_are(a, b, c, d)
        return np.linalg.solve(d + b.T @ p @ b, b.T @ p @ a)

    def kalman_update(self, cov: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One predict + update of the covariance (data-independent, so shared by all robots).

        Args:
            cov: (D, D) posterior covariance at t.
        Returns:
            (gain (D, D), posterior covariance at t+1 (D, D)).
        """
        eye = torch.eye(self.state_dim, dtype=cov.dtype, device=cov.device)
        prior = cov + self.motion_noise * eye
        gain = prior @ torch.linalg.inv(prior + self.observation_noise * eye)
        return gain, (eye - gain) @ prior

    def track(
        self,
        waypoints: torch.Tensor,
        lengths: torch.Tensor,
        generator: torch.Generator,
        max_steps: int | None = None,
    ) -> Rollout:
        """Roll out R noisy robots, each tracking its own waypoint path from its first waypoint.

        Args:
            waypoints: (R, W, D) paths, padded past each path's end (padding is never used).
            lengths: (R,) number of real waypoints of each path (>= 1).
            generator: the source of all noise, for reproducibility.
            max_steps: overrides the robot's step limit.
        Returns:
            The recorded Rollout; robots stop once their estimate is within the goal tolerance
            of their last waypoint.
        """
        steps = max_steps or self.max_steps
        kw = options_of(waypoints)
        num, width, _ = waypoints.shape
        rows = torch.arange(num, device=waypoints.device)
        last = lengths - 1
        goal = waypoints[rows, last]
        gain_lqr = torch.as_tensor(self.lqr_gain(), **kw)
        cov = self.initial_covariance * torch.eye(self.state_dim, **kw)
        x = waypoints[:, 0] + self.initial_covariance**0.5 * self._noise(num, generator, kw)
        x_hat = waypoints[:, 0].clone()
        target = torch.zeros(num, dtype=torch.long, device=waypoints.device)
        ahead = torch.arange(width, device=waypoints.device)

        def advance(
            active: torch.Tensor,
        ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
            nonlocal x, x_hat, target, cov
            # Target: the waypoint after the nearest one at or ahead of the current target.
            dist = (waypoints - x_hat[:, None]).norm(dim=-1)  # (R, W)
            dist = dist.masked_fill((ahead < target[:, None]) | (ahead > last[:, None]), np.inf)
            nearest = dist.argmin(-1)
            target = torch.maximum(target, torch.minimum(nearest + 1, last))
            w = waypoints[rows, target]
            u = (-(x_hat - w) @ gain_lqr.T).clamp(-self.control_limit, self.control_limit)
            u = u * active[:, None]
            x = x + u + active[:, None] * self.motion_noise**0.5 * self._noise(num, generator, kw)
            z = x + self.observation_noise**0.5 * self._noise(num, generator, kw)
            gain_kf, cov = self.kalman_update(cov)
            prior = x_hat + u
            x_hat = torch.where(active[:, None], prior + (z - prior) @ gain_kf.T, x_hat)
            return x, x_hat, w, target

        def at_goal(estimate: torch.Tensor) -> torch.Tensor:
            return (estimate - goal).norm(dim=-1) < self.goal_tolerance

        return track_loop(steps, advance, last, at_goal)

    def _noise(self, num: int, generator: torch.Generator, kw: TensorOptions) -> torch.Tensor:
        return torch.randn(num, self.state_dim, generator=generator, **kw)

    def reference_path(self, states: np.ndarray, spacing: float) -> np.ndarray:
        """What the tracker follows along planned waypoints (K, D): the polyline, densified."""
        return densify(np.asarray(states, dtype=np.float64), spacing)

    def training_paths(
        self,
        world: World | Scene,
        count: int,
        margin: float,
        spacing: float,
        generator: torch.Generator,
        focus: torch.Tensor | None = None,
        focus_fraction: float = 0.0,
    ) -> tuple[torch.Tensor, torch.Tensor, int]:
        """Collection paths: random straight lines over the bounds grown by `margin`, with
        waypoints `spacing` apart (a share anchored at `focus` states: polylines.anchor_ends);
        a pair is recorded every step (stride 1)."""
        bounds = self.state_bounds(world)
        lines = random_lines(bounds, count, margin, spacing, generator, focus, focus_fraction)
        return (*lines, 1)
