"""Feature maps: what the GP sees of a state. Part of the model: the checkpoint names its map.

    identity: x -> x
    se2:      (x, y, theta) -> (x, y, cos theta, sin theta)    (the paper's Dubins-car inputs)
    fk:       q -> the stacked world positions of an arm's link frames (the forward-kinematics
              kernel of Das & Yip is an RBF on these; gp/fk_kernel.py is the same as a kernel)
    clearances: (x, y) -> the linear robot's signed distances to its nearest and its
              second-nearest obstacle in the world it plans in, each capped at FAR. The only
              map that does not see where the state is: a model of it is scene-independent
              and plans in any world of its robot (the world is bound at load time).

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
    clearances: each obstacle's signed distance is 1-Lipschitz in the position, and so is the
              k-th smallest of 1-Lipschitz functions (at any two points, k of them lie below
              the k-th smallest at the first point plus the distance) and its cap, so
              ||df / l||_2 <= ||dp||_2 sqrt(1/l_1^2 + 1/l_2^2): s = that root for x and y; p = 2.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ccgp_torch.errors import CheckpointError, ConfigError
from ccgp_torch.robots.arm import Kinematics
from ccgp_torch.worlds import Scene, World

FEATURE_MAPS = ("identity", "se2", "fk", "clearances")
FAR = 10.0  # m: the clearances' cap (far from every obstacle the noise's residual is flat)


class FeatureMap:
    """x (..., D) -> (..., F), torch or numpy; `name` and `kinematics` go into the checkpoint."""

    name = "identity"
    scene_independent = False  # whether its features are the same function of any world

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


class ClearanceFeatures(FeatureMap):
    """The disc's signed distances to its two nearest obstacles in `world`, ascending, capped
    at FAR (module docstring): what a scene-independent planar model sees of a state."""

    name = "clearances"
    scene_independent = True

    def __init__(self, world: World) -> None:
        self.world = world

    def __call__(self, x: Any) -> Any:
        if not isinstance(x, torch.Tensor):
            return self(torch.as_tensor(np.asarray(x, dtype=np.float64))).numpy()
        per_obstacle = self.world.obstacle_distances(x)  # (..., K)
        missing = 2 - per_obstacle.shape[-1]  # a world of fewer than two obstacles
        if missing > 0:
            per_obstacle = torch.nn.functional.pad(per_obstacle, (0, missing), value=FAR)
        nearest = per_obstacle.topk(2, dim=-1, largest=False, sorted=True).values
        return nearest.clamp_max(FAR)

    def state_scales(self, inv_lengthscale: np.ndarray) -> np.ndarray:
        rate = float(np.sqrt(np.square(np.broadcast_to(inv_lengthscale, (2,))).sum()))
        return np.array([rate, rate])


def feature_map(
    name: str, kinematics: Kinematics | None = None, world: World | Scene | None = None
) -> FeatureMap:
    """The map `name`; fk rebuilds its arm from `kinematics` (a dataset or checkpoint's);
    clearances reads `world` (the one a model plans in, or a training scene).

    Raises:
        CheckpointError: fk without kinematics in `meta`.
        ConfigError: clearances without a planar world.
    """
    if name == "identity":
        return FeatureMap()
    if name == "se2":
        return SE2Features()
    if name == "clearances":
        if not isinstance(world, World):
            raise ConfigError(
                "feature map 'clearances' reads a planar world's obstacles; this model is "
                "given " + ("none" if world is None else "a 3D scene"),
                "feature_map",
            )
        return ClearanceFeatures(world)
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
