"""Noisy robots with their estimators and tracking controllers.

Every robot answers the same questions, so that collection, planning and execution never ask
which robot it is: its traits `state_words`, `length_unit`, `world_type` (the World or Scene
it moves in), `world_words`, `bounds_name`; `state_dim`, `turning_radius` (None: straight
edges in R^n), `state_bounds(world)`, `off_map(world, states, margin)`,
`clearance(world, states)`, `swept_clearance(world, a, b)`, `reference_path(states, spacing)`,
`training_paths(...)`, `track(...)` and `kinematics`. `make_robot` builds one from its config
(an isinstance chain, so that each `from_config` is type-checked with its own config); `ROBOTS`
maps a config's kind to the class, for its traits.
"""

from ccgp_torch.config import ArmRobotConfig, DubinsRobotConfig, LinearRobotConfig
from ccgp_torch.robots.arm import ArmRobot
from ccgp_torch.robots.dubins import DubinsRobot
from ccgp_torch.robots.linear import LinearRobot
from ccgp_torch.robots.rollout import Rollout

Robot = LinearRobot | DubinsRobot | ArmRobot
ROBOTS: dict[str, type[LinearRobot] | type[DubinsRobot] | type[ArmRobot]] = {
    "linear": LinearRobot,
    "dubins": DubinsRobot,
    "arm": ArmRobot,
}


def make_robot(config: LinearRobotConfig | DubinsRobotConfig | ArmRobotConfig) -> Robot:
    """The robot a config describes."""
    if isinstance(config, LinearRobotConfig):
        return LinearRobot.from_config(config)
    if isinstance(config, DubinsRobotConfig):
        return DubinsRobot.from_config(config)
    return ArmRobot.from_config(config)


__all__ = ["ArmRobot", "DubinsRobot", "LinearRobot", "Robot", "Rollout", "make_robot"]
