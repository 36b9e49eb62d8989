"""Feature maps: what the GP sees of a state. Part of the model: the checkpoint names its map.

    identity: x -> x
    se2:      (x, y, theta) -> (x, y, cos theta, sin theta)    (the paper's Dubins-car inputs)

Both are 1-Lipschitz per coordinate group, which the certified validator relies on: with
feature lengthscales l, the scaled feature distance is at most ||dx * state_scales(1 / l)||
(for se2: |d cos|^2 + |d sin|^2 = (2 sin(d theta / 2))^2 <= d theta^2).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

FEATURE_MAPS = ("identity", "se2")


def apply_features(name: str, x: Any) -> Any:
    """(..., D) states (torch or numpy) -> (..., F) GP inputs."""
    if name == "identity":
        return x
    xp = torch if isinstance(x, torch.Tensor) else np
    theta = x[..., 2:3]
    return xp.concatenate([x[..., :2], xp.cos(theta), xp.sin(theta)], -1)


def state_scales(name: str, inv_lengthscale: np.ndarray) -> np.ndarray:
    """Per-state-coordinate bound of the scaled feature distance (see the module docstring)."""
    if name == "identity":
        return inv_lengthscale
    return np.array([inv_lengthscale[0], inv_lengthscale[1], inv_lengthscale[2:4].max()])


def resolve_feature_map(name: str, robot: str | None) -> str:
    """'auto' -> se2 for the Dubins car, identity otherwise."""
    if name != "auto":
        return name
    return "se2" if robot == "dubins" else "identity"
