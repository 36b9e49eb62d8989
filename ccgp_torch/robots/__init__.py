"""Noisy robots with their estimators and tracking controllers."""

from ccgp_torch.robots.dubins import DubinsRobot
from ccgp_torch.robots.linear import LinearRobot, Rollout

__all__ = ["DubinsRobot", "LinearRobot", "Rollout"]
