"""Worlds of obstacles and the signed distance of the robot to them."""

from ccgp_torch.worlds.world import World, load_world

__all__ = ["World", "load_world"]
