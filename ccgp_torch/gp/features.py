"""Feature maps: what the GP sees of a state. Part of the model: the checkpoint names its map.

    identity: x -> x
    se2:      (x, y, theta) -> (x, y, cos theta, sin theta)    (the paper's Dubins-car inputs)
    fk:       q -> the stacked world positions of an arm's link frames (the forward-kinematics
              kernel of Das & Yip is an RBF on these; gp/fk_kernel.py is the same as a kernel)

The certified validator needs, for each map, per-state-coordinate scales s and a norm p with
||(f(x) - f(x')) / l|| <= ||(x - x') * s||_p along straight motions (`state_scales`,
`state_norm`):
    identity: s = 1 / l, p = 2.
    se2:      |d cos|^2 + |d sin|^2 = (2 sin(d theta / 2))^2 <= d theta^2, so s_theta is the
              larger of the two angle features' 1 / l; p = 2.
    fk:       rotating joint j by dq_j moves a frame origin p by at most R_jp |dq_j|, R_jp the
              summed link offsets from joint j to p (independent of the configuration); by
              Minkowski ||dP|| <= sum_j R_j |dq_j| with R_j = sqrt(sum_p R_jp^2), so
              s = R / max(l) and p = 1 (revolute joints only). The 2-norm would need
              Cauchy-Schwarz's sqrt(J) on top, up to 2.6x longer edges for 7 joints.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ccgp_torch.errors import CheckpointError
from ccgp_torch.robots.arm import Kinematics

FEATURE_MAPS = ("identity", "se2", "fk")


class FeatureMap:
    """x (..., D) -> (..., F), torch or numpy; `name` and `kinematics` go into the checkpoint."""

    name = "identity"

    @property
    def kinematics(self) -> Kinematics | None:
        """The arm the fk map is of (None for the others)."""
        return None

    def __call__(self, x: Any) -> Any:
        return x

    state_norm = 2  # the p of the module docstring

    def state_scales(self, inv_lengthscale: np.ndarray) -> np.ndarray:
        """(F,) or (1,) feature 1 / l -> (D,) scales s (see the module docstring)."""
        return inv_lengthscale


class SE2Features(FeatureMap):
    name = "se2"

    def __call__(self, x: Any) -> Any:
        xp = torch if isinstance(x, torch.Tensor) else np
        theta = x[..., 2:3]
        return xp.concatenate([x[..., :2], xp.cos(theta), xp.sin(theta)], -1)

    def state_scales(self, inv_lengthscale: np.ndarray) -> np.ndarray:
        inv = np.broadcast_to(inv_lengthscale, (4,))
        return np.array([inv[0], inv[1], inv[2:4].max()])


class ForwardKinematicsFeatures(FeatureMap):
    """An arm's link-frame origins, base to tip, from its URDF (its compiled FK, float64)."""

    name = "fk"

    def __init__(self, kinematics: Kinematics) -> None:
        from ccgp_torch.robots.arm import ArmRobot

        self.arm = ArmRobot.from_kinematics(kinematics)

    def __call__(self, x: Any) -> Any:
        if isinstance(x, torch.Tensor):  # the chain lives on the CPU; so does its FK
            return torch.from_numpy(self(x.detach().cpu().numpy())).to(x)
        x = np.asarray(x, dtype=np.float64)
        origins = self.arm.transforms(x.reshape(-1, x.shape[-1]))[:, :, :3, 3]  # (N, F, 3)
        return origins.reshape(*x.shape[:-1], 3 * origins.shape[1])

    def reach(self) -> np.ndarray:
        """(J,) R_j = sqrt(sum_p R_jp^2) of the module docstring."""
        _, along, moved = self.arm.chain_reach()
        reach = np.clip(along[None, :] - along[moved][:, None], 0.0, None)  # (J, F)
        return np.sqrt(np.square(reach).sum(1))

    state_norm = 1

    def state_scales(self, inv_lengthscale: np.ndarray) -> np.ndarray:
        return self.reach() * float(np.max(inv_lengthscale))

    @property
    def kinematics(self) -> Kinematics:
        return self.arm.kinematics


def feature_map(name: str, kinematics: Kinematics | None = None) -> FeatureMap:
    """The map `name`; fk rebuilds its arm from `kinematics` (a dataset or checkpoint's).

    Raises:
        CheckpointError: fk without kinematics in `meta`.
    """
    if name == "identity":
        return FeatureMap()
    if name == "se2":
        return SE2Features()
    if name != "fk":
        raise ValueError(f"unknown feature map {name!r}; known: {', '.join(FEATURE_MAPS)}")
    if kinematics is None:
        raise CheckpointError("feature map 'fk' needs the arm's 'kinematics' in meta.json")
    return ForwardKinematicsFeatures(kinematics)


def resolve_feature_map(name: str, kernel: str, robot: str | None) -> str:
    """'auto' -> se2 for the Dubins car, identity otherwise; the fk kernel always uses fk."""
    if kernel == "fk":
        return "fk"
    if name != "auto":
        return name
    return "se2" if robot == "dubins" else "identity"
