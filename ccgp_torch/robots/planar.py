"""What the two planar robots share: their states start with a position (x, y) in a 2D World."""

from __future__ import annotations

import numpy as np
import torch

from ccgp_torch.worlds import Scene, World
from ccgp_torch.worlds.world import Points


def plane(world: World | Scene) -> World:
    """The 2D world a planar robot moves in (stages.load_world_for checks it first)."""
    if not isinstance(world, World):
        raise TypeError("a planar robot moves in a 2D World, not a 3D Scene")
    return world


class PlanarRobot:
    """Bounds and distances of a robot disc whose state starts with its position (x, y).

    Every robot answers these (and `reference_path`, `training_paths`, `track`, `state_dim`,
    `turning_radius`; see robots/__init__.py).
    """

    kinematics = None  # an arm's URDF and end link, recorded in datasets (see ArmRobot)
    bounds_name = "the world bounds"  # what state_bounds are, in words
    state_words = "x, y"  # what a state's values are, in words
    length_unit = "m"  # of a path's length (in the plane)
    world_type = World  # the kind of world it moves in
    world_words = "a 2D world"

    def state_bounds(self, world: World | Scene) -> np.ndarray:
        """(2, 2) the world's bounds: the states are positions."""
        return plane(world).bounds

    # How far past the region its collection paths cover a robot may stray before it counts as
    # having lost its path (a tracked robot stays within centimetres to a few decimetres).
    stray = 1.0

    def off_map(self, world: World | Scene, states: torch.Tensor, margin: float) -> torch.Tensor:
        """(..., D) states -> (...) bool: the position is more than `stray` outside the world's
        bounds grown by `margin` (the collection paths' reach), where a robot has lost its path
        (a Dubins car that missed a waypoint drove 11 m away); collection ends its rollout."""
        bounds = torch.as_tensor(plane(world).bounds, dtype=states.dtype)
        reach = margin + self.stray
        xy = states[..., :2]
        return ((xy < bounds[:, 0] - reach) | (xy > bounds[:, 1] + reach)).any(-1)

    def clearance(self, world: World | Scene, states: Points) -> Points:
        """(..., D) states -> (...) signed distance of the robot disc at their positions
        (torch, or numpy: World.signed_distance's fast path)."""
        return plane(world).signed_distance(states[..., :2])

    def swept_clearance(
        self, world: World | Scene, start: torch.Tensor, end: torch.Tensor
    ) -> torch.Tensor:
        """(..., D) twice -> (...) minimum signed distance along each straight motion (exact)."""
        return plane(world).segment_distance(start[..., :2], end[..., :2])

    def clearance_rate(self, step: np.ndarray) -> np.ndarray:
        """(..., D) motions -> (...) bound of the clearance's change per unit of the straight
        motion: the disc's signed distance (a minimum of 1-Lipschitz distances) is 1-Lipschitz
        in its position, so the rate is the position's step length."""
        return np.linalg.norm(step[..., :2], axis=-1)

    clearance_lipschitz = 1.0  # |clearance(x) - clearance(x')| <= ||x - x'||
