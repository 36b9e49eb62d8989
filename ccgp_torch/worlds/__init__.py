"""Worlds of obstacles and the signed distance of the robot to them."""

from ccgp_torch.worlds.scene import Scene
from ccgp_torch.worlds.world import World, load_world, world_mismatch

__all__ = ["Scene", "World", "load_world", "world_mismatch"]
