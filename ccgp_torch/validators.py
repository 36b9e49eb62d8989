"""State and edge validators for the chance constraint g(x) >= c(delta).

One interface for every validator: `check_state(x)`, `check_edge(a, b)` for straight edges,
`check_curve(interpolate, length)` for curved ones (Dubins curves give an interpolation
function), and `check_edges(a, b)` for a batch. Each counts the edges it decided and the
g-evaluations it spent; planners read the counters into metrics.json.

- `ShgoValidator`: the paper's method, min of g over t in [0, 1] by scipy's SHGO.
- `DenseValidator`: g at a fixed spacing along the edge in one batch; fast, but only as good
  as its spacing (a dip narrower than the spacing is missed).
- `CertifiedValidator`: accepts only with a proof that g >= c on the whole edge.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import shgo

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
    undecided: int = 0  # edges rejected because a cap on evaluations was reached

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


class ShgoValidator(EdgeValidator):
    """The paper's edge check: min over t in [0, 1] of g(x(t)) by scipy.optimize.shgo.

    Valid iff SHGO reports success and its minimum exceeds c. One g-evaluation per objective
    call, as in the paper's code (this is the baseline, so it is kept faithful, not fast).
    """

    def __init__(
        self,
        predictor: ExactPredictor,
        delta: float,
        n: int = 10,
        iters: int = 10,
        sampling_method: str = "sobol",
    ) -> None:
        super().__init__(predictor, delta)
        self.options = {"n": n, "iters": iters, "sampling_method": sampling_method}

    def _decide(self, interpolate: Interpolation, length: float) -> bool:
        def objective(t: np.ndarray) -> float:
            return float(self.g(interpolate(torch.as_tensor(t, **self.tkw).reshape(1)))[0])

        result = shgo(objective, [(0.0, 1.0)], **self.options)
        return bool(result.success and result.fun > self.c)


class CertifiedValidator(EdgeValidator):
    r"""Accepts an edge only with a proof that g >= c on all of it; decides every edge.

    Work with h(x) = E[d(x)] - sqrt(2) c sqrt(V[d(x)]): for V > 0, h >= 0 <=> g >= c.

    Lipschitz bound. Let H be the RKHS of the kernel k and d_k(x, x') = ||k(x,.) - k(x',.)||_H.
    (1) The mean is m + sum_i alpha_i k(x_i, .) = m + f with f in H, ||f||_H^2 = alpha^T K alpha,
        so by the reproducing property and Cauchy-Schwarz
        |E[d](x) - E[d](x')| = |<f, k(x,.) - k(x',.)>_H| <= ||f||_H d_k(x, x').
    (2) The latent posterior covariance k_p = k - k_X^T (K + s_n^2 I)^{-1} k_X is a kernel with
        k - k_p positive semi-definite, so its metric d_p <= d_k; and sqrt V_lat(x) = ||phi_p(x)||
        for a feature map of k_p, so |sqrt V_lat(x) - sqrt V_lat(x')| <= d_p(x, x') <= d_k(x, x').
        The predictive sqrt(V_lat + s_n^2) is a 1-Lipschitz function of sqrt V_lat: same bound.
    Hence |h(x) - h(x')| <= L d_k(x, x') with L = ||f||_H + sqrt(2) c, one constant per
    checkpoint. Along an edge x(t), t in [0, 1], with scaled length rho >= ||(x(t) - x(t')) / l||
    / |t - t'| (exact for a straight edge; length / l_min for a curve), a point t_i with
    h(t_i) = h_i certifies h >= -tol on |t - t_i| <= r(h_i) / rho, where r is the largest scaled
    distance with d_k(r) <= (h_i + tol) / L; for RBF d_k(r) = s sqrt(2 (1 - exp(-r^2/2))) exactly
    (tighter than the linear bound s r, and saturating: an h_i >= L s sqrt(2) certifies the
    whole edge).

    Search. Evaluate h at both ends; then, in rounds, put one point in the middle of every
    uncovered gap, all gaps of all edges in one batch (a Piyavskii-Shubert-style refinement:
    points go only where the bound cannot yet decide). An edge is rejected as soon as a point
    with h < 0 (g < c) is found, accepted when the certified intervals cover [0, 1], and
    rejected as undecided (counted in stats.undecided, never accepted) when it would exceed
    max_evaluations.
    """

    def __init__(
        self,
        predictor: ExactPredictor,
        delta: float,
        tol: float = 1e-6,
        max_evaluations: int = 10_000,
    ) -> None:
        super().__init__(predictor, delta)
        self.certificate = predictor.certificate()
        self.lipschitz = self.certificate.mean_rkhs_norm + math.sqrt(2.0) * self.c
        self.tol = tol
        self.max_evaluations = max_evaluations
        self.inv_lengthscale = self.certificate.inv_lengthscale.to(**self.tkw)

    def h(self, x: torch.Tensor) -> torch.Tensor:
        """(..., D) -> (...,) h = E[d] - sqrt(2) c sqrt(V[d]); counts the evaluations."""
        self.stats.evaluations += x[..., 0].numel()
        mean, var = self.predictor.predict(x)
        return mean - math.sqrt(2.0) * self.c * var.sqrt()

    def _decide(self, interpolate: Interpolation, length: float) -> bool:
        rho = length * float(self.inv_lengthscale.max())
        return bool(self._decide_batch(lambda e, t: interpolate(t), torch.tensor([rho]))[0])

    def check_edge(self, a: torch.Tensor, b: torch.Tensor) -> bool:
        return bool(self.check_edges(a[None], b[None])[0])

    def check_edges(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """(E, D), (E, D) straight edges -> (E,) bool, all edges refined together."""
        a, b = a.to(**self.tkw), b.to(**self.tkw)
        step = b - a
        rho = (step * self.inv_lengthscale).norm(dim=-1)  # exact scaled length, ARD-aware
        valid = self._decide_batch(lambda e, t: a[e] + t[:, None] * step[e], rho)
        self.stats.edges += len(valid)
        self.stats.valid_edges += int(valid.sum())
        return valid

    def _decide_batch(
        self, points: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], rho: torch.Tensor
    ) -> torch.Tensor:
        """Decide E edges; points(edge_ids (m,), t (m,)) -> (m, D), rho (E,) scaled lengths."""
        num = len(rho)
        rho = rho.to(**self.tkw)
        # One shrink factor keeps round-off in the inverse metric on the safe side.
        safe = 1.0 - 1e-9
        ids = torch.arange(num).repeat_interleave(2)
        t = torch.tensor([0.0, 1.0], **self.tkw).repeat(num)
        h = self.h(points(ids, t))
        rejected = torch.zeros(num, dtype=torch.bool)
        rejected.index_fill_(0, ids[h < 0], True)
        spent = torch.full((num,), 2)
        while True:
            keep = ~rejected[ids]
            ids, t, h = ids[keep], t[keep], h[keep]
            order = torch.argsort(ids.to(t.dtype) * 2.0 + t)  # by edge, then by t
            ids, t, h = ids[order], t[order], h[order]
            reach = safe * self.certificate.scaled_radius((h + self.tol) / self.lipschitz)
            reach = reach / rho[ids]
            same = ids[1:] == ids[:-1]
            left, right = t[:-1] + reach[:-1], t[1:] - reach[1:]
            gap = same & (left < right)
            if not gap.any():
                break
            gap_ids = ids[:-1][gap]
            count = torch.bincount(gap_ids, minlength=num)
            over = spent + count > self.max_evaluations
            if over.any():
                self.stats.undecided += int((over & (count > 0) & ~rejected).sum())
                rejected |= over & (count > 0)
                gap = gap & ~rejected[ids[:-1]]
                gap_ids = ids[:-1][gap]
                if not gap.any():
                    continue
            spent += torch.bincount(gap_ids, minlength=num)
            new_t = 0.5 * (left[gap] + right[gap])
            new_h = self.h(points(gap_ids, new_t))
            rejected.index_fill_(0, gap_ids[new_h < 0], True)
            ids, t, h = torch.cat([ids, gap_ids]), torch.cat([t, new_t]), torch.cat([h, new_h])
        return ~rejected


def densify(states: torch.Tensor, spacing: float) -> torch.Tensor:
    """(K, D) polyline -> (M, D) points no more than `spacing` apart, vertices included."""
    pieces = [states[:1]]
    for a, b in zip(states[:-1], states[1:], strict=True):
        count = max(2, math.ceil(float((b - a).norm()) / spacing) + 1)
        t = torch.linspace(0.0, 1.0, count, dtype=states.dtype, device=states.device)[1:, None]
        pieces.append(a + t * (b - a))
    return torch.cat(pieces)
