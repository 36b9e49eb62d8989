"""A noise that follows the geometry: the GP's noise variance as a function of d_geom.

With `noise: geometric` (train config; exact GP with the geometric prior mean) the noise
variance at a state x is

    sigma^2(x) = floor + exp(f(d_geom(x))),

f piecewise linear in d_geom between `knots` (one learned log-variance per knot; constant below
the first knot and beyond the last). What the noise adds to the map depends on how near the
nearest surface is: an arm's tracking error matters most at a grasp, where a homoscedastic fit
takes the level of the far majority and is too sure (docs/results.md 12.4). The likelihood is
GPyTorch's Gaussian one with this diagonal instead of sigma^2 I; fitted with the other
hyperparameters by the exact marginal likelihood (gp/fit.py).

The certified validator needs the noise's variation along a motion: on a piece, f has slope
f' and sigma = sqrt(floor + e^f) has d sigma / d g = e^f f' / (2 sigma), at most
sigma |f'| / 2, and sigma is monotone there, so

    |sigma(x) - sigma(x')| <= L_sigma |d_geom(x) - d_geom(x')|,
    L_sigma = max over pieces of max(sigma at its ends) |f'| / 2      (`lipschitz`),

and d_geom's own rate along the motion is the robot's clearance_rate (gp/geometric.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

# d_geom knots, metres (train's noise_knots default): a disc's noise changes over decimetres,
# an arm's within centimetres of a surface.
DEFAULT_KNOTS = {
    "planar": (0.0, 0.25, 0.5, 1.0, 2.0, 4.0),
    "arm": (0.0, 0.005, 0.01, 0.025, 0.05, 0.1, 0.2),
}


def default_knots(robot: str | None) -> tuple[float, ...]:
    """The knots of `robot`'s noise (an arm's or a planar robot's)."""
    return DEFAULT_KNOTS["arm" if robot == "arm" else "planar"]


def hat_basis(g: Any, knots: Any) -> Any:
    """(...,) values -> (..., K) hat functions of `knots` (K,) at them (torch or numpy): the
    weights of linear interpolation between knots, clamped at the ends; they sum to 1."""
    xp = torch if isinstance(g, torch.Tensor) else np
    c = xp.clip(g, knots[0], knots[-1])[..., None]
    left = xp.clip((c - knots[:-1]) / (knots[1:] - knots[:-1]), 0.0, 1.0)  # (..., K - 1)
    return xp.concatenate([1 - left[..., :1], left[..., :-1] - left[..., 1:], left[..., -1:]], -1)


class GeometricNoise(nn.Module):
    """sigma^2(g) = floor + exp(f(g)), f the linear interpolation of `log_variance` (K,) at
    `knots` (K,) (module docstring); called with d_geom (torch or numpy)."""

    knots: torch.Tensor
    floor: torch.Tensor

    def __init__(self, knots: Sequence[float] | torch.Tensor, floor: float) -> None:
        super().__init__()
        knots = torch.as_tensor(knots, dtype=torch.float64)
        if knots.ndim != 1 or len(knots) < 2 or bool((knots[1:] <= knots[:-1]).any()):
            raise ValueError(f"noise knots must be 2 or more increasing values, got {knots}")
        self.register_buffer("knots", knots)
        self.register_buffer("floor", torch.tensor(float(floor), dtype=torch.float64))
        self.log_variance = nn.Parameter(torch.zeros(len(knots), dtype=torch.float64))

    def forward(self, g: torch.Tensor) -> torch.Tensor:
        """(...,) d_geom -> (...,) the noise variance there."""
        knots = self.knots.to(g)
        return self.floor.to(g) + torch.exp(hat_basis(g, knots) @ self.log_variance.to(g))

    def numpy(self, g: np.ndarray) -> np.ndarray:
        """`forward` in numpy (the planner's callbacks)."""
        knots, log_variance = self.numpy_knots()
        basis = hat_basis(np.asarray(g, dtype=np.float64), knots)
        return float(self.floor) + np.exp(basis @ log_variance)

    def numpy_knots(self) -> tuple[np.ndarray, np.ndarray]:
        """(K,) knots and (K,) log variances, numpy (the compiled walk's copy)."""
        return self.knots.cpu().numpy(), self.log_variance.detach().cpu().numpy()

    def at_knots(self) -> np.ndarray:
        """(K,) the variance at each knot (f is linear between them: its extremes are there)."""
        return float(self.floor) + np.exp(self.numpy_knots()[1])

    @property
    def smallest(self) -> float:
        """The smallest variance it gives anywhere (the certified validator's lower bound)."""
        return float(self.at_knots().min())

    @property
    def lipschitz(self) -> float:
        """L_sigma of the module docstring: |sigma(g) - sigma(g')| <= L_sigma |g - g'|."""
        knots, log_variance = self.numpy_knots()
        sigma = np.sqrt(self.at_knots())
        slopes = np.abs(np.diff(log_variance)) / np.diff(knots)
        return float((np.maximum(sigma[:-1], sigma[1:]) * slopes / 2.0).max())
