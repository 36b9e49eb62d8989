"""Noisy robots with their estimators and tracking controllers."""

from ccgp_torch.config import DubinsRobotConfig, LinearRobotConfig
from ccgp_torch.robots.dubins import DubinsRobot
from ccgp_torch.robots.linear import LinearRobot, Rollout

Robot = LinearRobot | DubinsRobot


def make_robot(config: LinearRobotConfig | DubinsRobotConfig) -> Robot:
    """The robot a config describes."""
    return (DubinsRobot if config.kind == "dubins" else LinearRobot).from_config(config)


__all__ = ["DubinsRobot", "LinearRobot", "Robot", "Rollout", "make_robot"]
