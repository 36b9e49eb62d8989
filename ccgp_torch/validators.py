"""State and edge validators for the chance constraint g(x) >= c(delta).

One interface for every validator: `check_state(x)`, `check_edge(a, b)` for straight edges,
`check_curve(interpolate, length)` for curved ones (Dubins curves give an interpolation
function), and `check_edges(a, b)` for a batch. Each counts the edges it decided and the
g-evaluations it spent; planners read the counters into metrics.json.

`DenseValidator` samples g at a fixed spacing along the edge in one batch: fast, but only as
good as its spacing (a narrow dip between two samples is missed). The paper's SHGO validator
and a certified one plug in as further subclasses of `EdgeValidator`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import torch

from ccgp_torch.chance import g_value, threshold
from ccgp_torch.gp.predictor import ExactPredictor

Interpolation = Callable[[torch.Tensor], torch.Tensor]  # (m,) t in [0, 1] -> (m, D) states


@dataclass
class ValidatorStats:
    """Counters of one validator's work."""

    states: int = 0
    edges: int = 0
    valid_edges: int = 0
    evaluations: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


class EdgeValidator(ABC):
    """Decides states and edges against g(x) = E[d] / sqrt(2 V[d]) >= c(delta).

    Args:
        predictor: the frozen GP posterior of d.
        delta: the allowed collision probability per state, 0 < delta < 0.5.
    """

    def __init__(self, predictor: ExactPredictor, delta: float) -> None:
        self.predictor = predictor
        self.delta = delta
        self.c = threshold(delta)
        self.stats = ValidatorStats()
        p = next(iter(predictor.buffers()))
        self.tkw = {"dtype": p.dtype, "device": p.device}

    def g(self, x: torch.Tensor) -> torch.Tensor:
        """(..., D) states -> (...,) g; counts the evaluations."""
        self.stats.evaluations += x[..., 0].numel()
        mean, var = self.predictor.predict(x.to(**self.tkw))
        return g_value(mean, var)

    def check_state(self, x: torch.Tensor) -> bool:
        """(D,) state -> whether g(x) >= c."""
        self.stats.states += 1
        return bool(self.g(x) >= self.c)

    def check_edge(self, a: torch.Tensor, b: torch.Tensor) -> bool:
        """Whether g >= c on the whole straight edge from a (D,) to b (D,)."""
        a, b = a.to(**self.tkw), b.to(**self.tkw)
        return self.check_curve(lambda t: a + t[:, None] * (b - a), float((b - a).norm()))

    def check_curve(self, interpolate: Interpolation, length: float) -> bool:
        """Whether g >= c on the whole curve t -> interpolate(t), t in [0, 1], of `length`."""
        self.stats.edges += 1
        valid = self._decide(interpolate, length)
        self.stats.valid_edges += int(valid)
        return valid

    def check_edges(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """(E, D), (E, D) -> (E,) bool: each straight edge checked (a loop unless overridden)."""
        return torch.tensor([self.check_edge(ai, bi) for ai, bi in zip(a, b, strict=True)])

    @abstractmethod
    def _decide(self, interpolate: Interpolation, length: float) -> bool:
        """The validator's own decision for one curve."""


class DenseValidator(EdgeValidator):
    """g at points no more than `spacing` apart along the edge (both ends included)."""

    def __init__(self, predictor: ExactPredictor, delta: float, spacing: float = 0.02) -> None:
        super().__init__(predictor, delta)
        self.spacing = spacing

    def _decide(self, interpolate: Interpolation, length: float) -> bool:
        count = max(2, math.ceil(length / self.spacing) + 1)
        t = torch.linspace(0.0, 1.0, count, **self.tkw)
        return bool(self.g(interpolate(t)).min() >= self.c)


def densify(states: torch.Tensor, spacing: float) -> torch.Tensor:
    """(K, D) polyline -> (M, D) points no more than `spacing` apart, vertices included."""
    pieces = [states[:1]]
    for a, b in zip(states[:-1], states[1:], strict=True):
        count = max(2, math.ceil(float((b - a).norm()) / spacing) + 1)
        t = torch.linspace(0.0, 1.0, count, dtype=states.dtype, device=states.device)[1:, None]
        pieces.append(a + t * (b - a))
    return torch.cat(pieces)
