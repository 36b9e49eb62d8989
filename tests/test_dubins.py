"""The Dubins car: motion Jacobians against autograd, the EKF against a Kalman filter in a
linear-Gaussian case, and the tracker on a noise-free path."""

from __future__ import annotations

import math

import numpy as np
import torch

from ccgp_torch.robots.dubins import DubinsRobot, wrap_angle
from tests.helpers import dubins_robot


def _reference(robot: DubinsRobot) -> torch.Tensor:
    """A straight 2 m, then a left quarter circle of radius 1 m, sampled v dt apart."""
    ds = robot.speed * robot.dt
    straight = torch.arange(0, 2, ds, dtype=torch.float64)
    line = torch.stack([straight, torch.zeros_like(straight), torch.zeros_like(straight)], -1)
    phi = torch.arange(0, math.pi / 2, ds / 1.0, dtype=torch.float64)
    arc = torch.stack([2 + torch.sin(phi), 1 - torch.cos(phi), phi], -1)
    return torch.cat([line, arc])


def test_jacobians_match_autograd():
    robot = dubins_robot()
    g = torch.Generator().manual_seed(0)
    x = torch.rand(5, 3, generator=g, dtype=torch.float64) * 4 - 2
    v = torch.rand(5, generator=g, dtype=torch.float64)
    w = torch.tensor([0.0, 1e-6, 0.7, -1.0, 2.0], dtype=torch.float64)
    state_jac, control_jac = robot.jacobians(x, v, w)
    for i in range(5):

        def f(xi, ui, i=i):
            return robot.motion(xi[None], ui[0:1], ui[1:2], ui[2:3])[0]

        u = torch.stack([v[i], w[i], torch.zeros((), dtype=torch.float64)])
        js, ju = torch.autograd.functional.jacobian(f, (x[i], u))
        torch.testing.assert_close(state_jac[i], js, rtol=0, atol=1e-10)
        torch.testing.assert_close(control_jac[i], ju, rtol=0, atol=1e-10)


def test_ekf_is_the_kalman_filter_when_the_model_is_linear():
    # Heading known and constant (no turn-rate or rotation noise, w = 0): the position moves
    # linearly, x' = x + (v + e_v) dt (cos theta, sin theta), a linear-Gaussian system.
    robot = dubins_robot(control_noise=(0.1, 0.0, 0.0), observation_noise=(0.1, 0.05, 1e-6))
    theta, v, dt = 0.6, robot.speed, robot.dt
    g = torch.Generator().manual_seed(1)
    mean = torch.tensor([[0.0, 0.0, theta]], dtype=torch.float64)
    cov = torch.zeros(1, 3, 3, dtype=torch.float64)
    u = np.array([math.cos(theta), math.sin(theta)])
    q = 0.1 * dt**2 * np.outer(u, u)
    r = np.diag([0.1, 0.05])
    kf_mean, kf_cov = np.zeros(2), np.zeros((2, 2))
    for _ in range(30):
        z = torch.cat([torch.randn(1, 2, generator=g, dtype=torch.float64), mean[:, 2:]], 1)
        zero = torch.zeros(1, dtype=torch.float64)
        mean, cov = robot.ekf_step(mean, cov, torch.full((1,), v, dtype=torch.float64), zero, z)
        prior_mean, prior = kf_mean + v * dt * u, kf_cov + q
        k = prior @ np.linalg.inv(prior + r)
        kf_mean = prior_mean + k @ (z[0, :2].numpy() - prior_mean)
        kf_cov = (np.eye(2) - k) @ prior
        np.testing.assert_allclose(mean[0, :2].numpy(), kf_mean, atol=1e-9)
        np.testing.assert_allclose(cov[0, :2, :2].numpy(), kf_cov, atol=1e-9)


def test_tracker_follows_a_noise_free_path_and_stops_at_the_goal():
    robot = dubins_robot(control_noise=(0.0, 0.0, 0.0), observation_noise=(1e-8, 1e-8, 1e-8))
    ref = _reference(robot)
    rollout = robot.track(ref[None], torch.tensor([len(ref)]), torch.Generator().manual_seed(0))
    assert bool(rollout.reached[0])
    x = rollout.true_states[:, 0]
    # Distance of every true position to the reference polyline's points (v dt apart).
    gap = torch.cdist(x[:-1, :2], ref[:, :2]).min(1).values  # the last step may overshoot
    assert float(gap.max()) < 1e-3
    heading = wrap_angle(x[-1, 2] - ref[-1, 2]).abs()
    assert float(heading) < 0.1 and float((x[-1, :2] - ref[-1, :2]).norm()) < robot.goal_tolerance
    # Turn rates stay within the car's limit (v / turning radius).
    turns = wrap_angle(x[1:, 2] - x[:-1, 2]) / robot.dt
    assert float(turns.abs().max()) <= robot.max_turn_rate + 1e-9


def test_noisy_estimation_error_is_consistent_with_the_ekf_covariance():
    robot = dubins_robot()
    ref = _reference(robot)
    refs = ref.expand(400, *ref.shape).contiguous()
    rollout = robot.track(
        refs, torch.full((400,), len(ref)), torch.Generator().manual_seed(2), max_steps=40
    )
    err = (rollout.estimates[-1] - rollout.true_states[-1])[:, :2]
    # The steady filter's position standard deviation is well below the raw observation noise.
    assert float(err.std(0).max()) < 0.5 * math.sqrt(0.1)
    assert float(err.mean(0).abs().max()) < 0.05
