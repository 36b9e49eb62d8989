"""The geometric prior mean: what the map says before any noise, d_geom(x).

With `prior_mean: geometric` the GP models only what the noise adds to the known map: its
targets are the residuals r = d - d_geom(x), where d_geom(x) is the exact signed distance of
the robot at the nominal state x (the disc robot and the car: the world's distance at x's
position; an arm: fcl's distance at the configuration), and its own prior mean is 0. The
frozen predictor adds d_geom back: E[d(x)] = d_geom(x) + E[r(x)], V[d(x)] = V[r(x)], so far
from the data it returns the true clearance with the prior variance.

The certified validator needs d_geom's own variation along a motion: the robots bound it
(`clearance_rate`: 1-Lipschitz in the position for the planar disc; sum_j R_j |dq_j| for an
arm, R_j the reach of its geometry beyond joint j).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ccgp_torch.errors import CheckpointError
from ccgp_torch.robots.arm import ArmRobot, Kinematics
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.worlds import Scene, World


class GeometricMean:
    """x (..., D) -> (...) d_geom(x), torch or numpy (the robot's clearance in the world)."""

    def __init__(self, robot: PlanarRobot | ArmRobot, world: World | Scene) -> None:
        self.robot, self.world = robot, world

    def __call__(self, x: Any) -> Any:
        if isinstance(x, torch.Tensor):  # arms' fcl distances are computed on the CPU
            return self.robot.clearance(self.world, x.cpu()).to(x)
        if isinstance(self.robot, PlanarRobot):  # a planar disc: the world's numpy closed forms
            return self.robot.clearance(self.world, np.asarray(x))
        return self.robot.clearance(self.world, torch.as_tensor(x)).numpy()

    def rate(self, step: np.ndarray) -> np.ndarray:
        """(E, D) straight motions -> (E,) bound of |d_geom(a + t step) - d_geom(a + t' step)|
        / |t - t'| (the robot's clearance_rate)."""
        return self.robot.clearance_rate(step)

    @property
    def lipschitz(self) -> float:
        """L with |d_geom(x) - d_geom(x')| <= L ||x - x'|| (for curves)."""
        return float(self.robot.clearance_lipschitz)


def geometry_of(robot_kind: str | None, kinematics: Kinematics | None) -> PlanarRobot | ArmRobot:
    """The robot's geometry as a dataset's or checkpoint's metadata records it: a planar disc
    (its radius is the world's), or the arm of `kinematics`."""
    if robot_kind != "arm":
        return PlanarRobot()
    if kinematics is None:
        raise CheckpointError("an arm's geometric mean needs its 'kinematics' in meta.json")
    return ArmRobot.from_kinematics(kinematics)
