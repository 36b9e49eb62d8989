"""The chance constraint P(d(x) < 0) <= delta, batched.

With d(x) ~ N(mu, V):  P(d < 0) = Phi(-mu / sqrt(V)) = (1 - erf(g)) / 2,  g = mu / sqrt(2 V),
so P(d < 0) <= delta  <=>  g(x) >= c(delta) = erfinv(1 - 2 delta).
"""

from __future__ import annotations

import torch
from scipy.special import erfinv


def threshold(delta: float) -> float:
    """c(delta) = erfinv(1 - 2 delta), for 0 < delta < 0.5 (so c > 0)."""
    if not 0.0 < delta < 0.5:
        raise ValueError(f"delta must lie in (0, 0.5), got {delta}")
    return float(erfinv(1.0 - 2.0 * delta))


def g_value(mean: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """g = E[d] / sqrt(2 V[d]), elementwise."""
    return mean / torch.sqrt(2.0 * var)


def collision_probability(mean: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """P(d < 0) = (1 - erf(g)) / 2, elementwise."""
    return 0.5 * torch.erfc(g_value(mean, var))
