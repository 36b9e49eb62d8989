"""The paper's Dubins car: a velocity motion model with noisy controls, an EKF and an LQR tracker.

Motion (Probabilistic Robotics, ch. 5.3), with noisy controls v' = v + e_v, w' = w + e_w and a
final rotation gamma, (e_v, e_w, gamma) ~ N(0, M), time step dt, a = w' dt:
    x[t+1]     = x + v' dt cos(theta + a / 2) sinc(a / 2)
    y[t+1]     = y + v' dt sin(theta + a / 2) sinc(a / 2)
    theta[t+1] = theta + a + gamma dt
(the chord form of the book's circular-arc update; exact, and stable as w -> 0). Observations
z = (x, y, theta) + N(0, N). An EKF estimates the state. The tracker follows a dense reference
path at constant speed v: its target is the reference pose nearest to the estimate at or ahead
of the previous target; the path-frame error e = (cross-track, heading) evolves as
e[t+1] = A e + B (w - w_ref) with A = [[1, v dt], [0, 1]], B = [0, dt]^T, and
w = clip(w_ref - K e, +-v / turning_radius) with K from the discrete algebraic Riccati equation.
Rollouts are batched over R robots, each with its own padded reference path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import torch

from ccgp_torch.config import DubinsRobotConfig
from ccgp_torch.devices import options_of
from ccgp_torch.polylines import anchor_ends
from ccgp_torch.robots.dubins_path import ompl_curve
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.robots.rollout import Rollout, track_loop
from ccgp_torch.worlds import Scene, World


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angles to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def _sinc(u: torch.Tensor) -> torch.Tensor:
    return torch.sinc(u / math.pi)  # torch.sinc is the normalised sin(pi x) / (pi x)


def _dsinc(u: torch.Tensor) -> torch.Tensor:
    """d/du sin(u) / u, with its limit 0 at u = 0."""
    small = u.abs() < 1e-4
    safe = torch.where(small, torch.ones_like(u), u)
    return torch.where(small, -u / 3.0, (safe * torch.cos(safe) - torch.sin(safe)) / safe**2)


@dataclass(frozen=True)
class DubinsRobot(PlanarRobot):
    """Dynamics, noise, EKF and tracker of the Dubins car (see the module docstring). The
    fields are DubinsRobotConfig's (its defaults and units are the only ones): make one with
    `from_config`."""

    dt: float
    speed: float
    turning_radius: float
    control_noise: tuple[float, float, float]
    observation_noise: tuple[float, float, float]
    lateral_weight: float
    heading_weight: float
    control_weight: float
    goal_tolerance: float
    max_steps: int

    state_dim = 3
    state_words = "x, y, theta"
    search_window = 64  # poses ahead of the current target that the tracker searches

    @classmethod
    def from_config(cls, config: DubinsRobotConfig) -> DubinsRobot:
        return cls(**config.model_dump(exclude={"kind"}))

    def reference_path(self, states: np.ndarray, spacing: float) -> np.ndarray:
        """What the tracker follows along planned waypoints (K, 3): the Dubins curves between
        them, every v dt (`spacing` is the linear robot's; the car's is set by its speed)."""
        return dubins_reference(
            np.asarray(states, dtype=np.float64), self.turning_radius, self.step
        )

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
        """Collection paths: Dubins curves between random poses (positions uniform over the bounds
        grown by `margin`, headings uniform; a share anchored at `focus` poses:
        polylines.anchor_ends), v dt apart, padded with each curve's end.

        The car moves v dt (2.5 cm) a step, so the stride keeps one pair per `spacing` of path:
        a dataset then covers whole curves rather than their first metre.
        """
        b = torch.as_tensor(self.state_bounds(world), dtype=torch.float64)
        lo, hi = b[:, 0] - margin, b[:, 1] + margin
        u = torch.rand(count, 2, 3, generator=generator, dtype=torch.float64)
        ends = torch.cat([lo + (hi - lo) * u[..., :2], (2 * u[..., 2:] - 1) * math.pi], -1)
        ends = anchor_ends(ends, focus, focus_fraction, generator)
        curves = [
            dubins_curve(e[0].numpy(), e[1].numpy(), self.turning_radius, self.step) for e in ends
        ]
        lengths = torch.tensor([len(c) for c in curves])
        width = int(lengths.max())
        padded = np.stack(
            [np.concatenate([c, np.repeat(c[-1:], width - len(c), 0)]) for c in curves]
        )
        return torch.as_tensor(padded), lengths, max(1, round(spacing / self.step))

    @property
    def step(self) -> float:
        """Distance travelled per time step, v dt, metres."""
        return self.speed * self.dt

    @property
    def max_turn_rate(self) -> float:
        return self.speed / self.turning_radius

    def lqr_gain(self) -> np.ndarray:
        """(1, 2) K of the path-frame error dynamics (infinite horizon; constant at speed v)."""
        a = np.array([[1.0, self.speed * self.dt], [0.0, 1.0]])
        b = np.array([[0.0], [self.dt]])
        q = np.diag([self.lateral_weight, self.heading_weight])
        r = np.array([[self.control_weight]])
        p = scipy.linalg.solve_discrete_are(a, b, q, r)
        return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)

    def motion(
        self, x: torch.Tensor, v: torch.Tensor, w: torch.Tensor, gamma: torch.Tensor
    ) -> torch.Tensor:
        """(R, 3) states, (R,) controls and final rotations -> (R, 3) next states."""
        a = w * self.dt
        chord = v * self.dt * _sinc(a / 2)
        heading = x[:, 2] + a / 2
        return torch.stack(
            [
                x[:, 0] + chord * torch.cos(heading),
                x[:, 1] + chord * torch.sin(heading),
                wrap_angle(x[:, 2] + a + gamma * self.dt),
            ],
            -1,
        )

    def jacobians(
        self, x: torch.Tensor, v: torch.Tensor, w: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """d motion / d state (R, 3, 3) and d motion / d (v, w, gamma) (R, 3, 3) at zero noise."""
        u = w * self.dt / 2
        s, ds = _sinc(u), _dsinc(u)
        heading = x[:, 2] + u
        c, sn = torch.cos(heading), torch.sin(heading)
        length = v * self.dt
        num = len(x)
        g = torch.eye(3, dtype=x.dtype, device=x.device).repeat(num, 1, 1)
        g[:, 0, 2] = -length * sn * s
        g[:, 1, 2] = length * c * s
        jac = torch.zeros(num, 3, 3, dtype=x.dtype, device=x.device)
        half = self.dt / 2
        jac[:, 0, 0] = self.dt * c * s
        jac[:, 1, 0] = self.dt * sn * s
        jac[:, 0, 1] = length * (-sn * half * s + c * ds * half)
        jac[:, 1, 1] = length * (c * half * s + sn * ds * half)
        jac[:, 2, 1] = self.dt
        jac[:, 2, 2] = self.dt
        return g, jac

    def ekf_step(
        self,
        mean: torch.Tensor,
        cov: torch.Tensor,
        v: torch.Tensor,
        w: torch.Tensor,
        z: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One EKF predict (with the commanded controls) + update with z = state + noise.

        Args:
            mean: (R, 3); cov: (R, 3, 3); v, w: (R,) commanded controls; z: (R, 3).
        """
        kw = options_of(mean)
        g, jac = self.jacobians(mean, v, w)
        m = torch.diag(torch.tensor(self.control_noise, **kw))
        prior_mean = self.motion(mean, v, w, torch.zeros_like(v))
        prior = g @ cov @ g.transpose(1, 2) + jac @ m @ jac.transpose(1, 2)
        s = prior + torch.diag(torch.tensor(self.observation_noise, **kw))
        gain = prior @ torch.linalg.inv(s)
        innovation = z - prior_mean
        innovation[:, 2] = wrap_angle(innovation[:, 2])
        post = prior_mean + (gain @ innovation[..., None])[..., 0]
        post[:, 2] = wrap_angle(post[:, 2])
        eye = torch.eye(3, **kw)
        return post, (eye - gain) @ prior

    def step_limit(self, width: int, max_steps: int | None = None) -> int:
        """The steps a rollout along a reference of `width` poses may take: at speed v the car
        passes one pose a step, so past 1.5 W + 100 steps it is lost (e.g. circling a goal it
        overshot) and stops there too, if the step limit has not stopped it before."""
        return min(max_steps or self.max_steps, int(1.5 * width) + 100)

    def turn_rates(self, references: torch.Tensor) -> torch.Tensor:
        """(..., W, 3) reference poses -> (..., W) the reference turn rate at each: the
        heading change to the next pose over the arc length, times v (0 at the last)."""
        step = (references[..., 1:, :2] - references[..., :-1, :2]).norm(dim=-1).clamp_min(1e-12)
        turn = wrap_angle(references[..., 1:, 2] - references[..., :-1, 2]) / step * self.speed
        return torch.cat([turn, torch.zeros_like(turn[..., :1])], -1)

    def track(
        self,
        references: torch.Tensor,
        lengths: torch.Tensor,
        generator: torch.Generator,
        max_steps: int | None = None,
    ) -> Rollout:
        """Roll out R noisy cars, each tracking its own dense reference path from its first pose.

        Args:
            references: (R, W, 3) poses (x, y, theta) about v dt apart, padded past each end.
            lengths: (R,) number of real poses of each reference (>= 2).
            generator: the source of all noise.
            max_steps: overrides the robot's step limit.
        Returns:
            The Rollout (states (T, R, 3)); a car stops once its target is its last pose and its
            estimated position is within the goal tolerance of it, or after 1.5 W + 100 steps.
        """
        kw = options_of(references)
        num, width, _ = references.shape
        steps = self.step_limit(width, max_steps)
        rows = torch.arange(num, device=references.device)
        last = lengths - 1
        goal = references[rows, last, :2]
        turn = self.turn_rates(references)  # (R, W)
        gain = torch.as_tensor(self.lqr_gain()[0], **kw)  # (2,)
        obs_std = torch.tensor(self.observation_noise, **kw).sqrt()
        ctl_std = torch.tensor(self.control_noise, **kw).sqrt()
        x = references[:, 0].clone()
        mean, cov = x.clone(), torch.zeros(num, 3, 3, **kw)
        target = torch.zeros(num, dtype=torch.long, device=references.device)
        ahead = torch.arange(min(width, self.search_window), device=references.device)
        speed = torch.full((num,), self.speed, **kw)

        def advance(
            active: torch.Tensor,
        ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
            nonlocal x, mean, cov, target
            # Search a window of poses ahead of the target (a step covers about one pose).
            window = torch.minimum(target[:, None] + ahead, last[:, None])  # (R, K)
            dist = (references[rows[:, None], window, :2] - mean[:, None, :2]).norm(dim=-1)
            target = window[rows, dist.argmin(-1)]
            ref = references[rows, target]
            d = mean[:, :2] - ref[:, :2]
            lateral = -torch.sin(ref[:, 2]) * d[:, 0] + torch.cos(ref[:, 2]) * d[:, 1]
            heading = wrap_angle(mean[:, 2] - ref[:, 2])
            w = turn[rows, target] - gain[0] * lateral - gain[1] * heading
            w = w.clamp(-self.max_turn_rate, self.max_turn_rate)
            noise = torch.randn(num, 3, generator=generator, **kw) * ctl_std
            moved = self.motion(x, speed + noise[:, 0], w + noise[:, 1], noise[:, 2])
            x = torch.where(active[:, None], moved, x)
            z = x + torch.randn(num, 3, generator=generator, **kw) * obs_std
            new_mean, new_cov = self.ekf_step(mean, cov, speed, w, z)
            mean = torch.where(active[:, None], new_mean, mean)
            cov = torch.where(active[:, None, None], new_cov, cov)
            return x, mean, ref, target

        def at_goal(estimate: torch.Tensor) -> torch.Tensor:
            return (estimate[:, :2] - goal).norm(dim=-1) < self.goal_tolerance

        return track_loop(steps, advance, last, at_goal)


def dubins_curve(start: np.ndarray, goal: np.ndarray, turning_radius: float, spacing: float):
    """(n, 3) poses along the shortest Dubins curve (OMPL) from start to goal, `spacing` apart."""
    from ompl import base as ob

    space = ob.DubinsStateSpace(turning_radius)
    a, b = space.allocState(), space.allocState()
    for state, pose in ((a, start), (b, goal)):
        state.setX(float(pose[0]))
        state.setY(float(pose[1]))
        state.setYaw(float(pose[2]))
    curve, length = ompl_curve(space, a, b, turning_radius)
    return curve(np.linspace(0.0, 1.0, max(2, math.ceil(length / spacing) + 1)))


def dubins_reference(states: np.ndarray, turning_radius: float, spacing: float) -> np.ndarray:
    """(K, 3) waypoints -> (W, 3) poses along the Dubins curves between them, `spacing` apart."""
    pairs = zip(states[:-1], states[1:], strict=True)
    parts = [dubins_curve(a, b, turning_radius, spacing) for a, b in pairs]
    return np.concatenate([parts[0], *[p[1:] for p in parts[1:]]]) if parts else states
