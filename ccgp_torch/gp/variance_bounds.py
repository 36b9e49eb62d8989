"""Upper bounds of a GP's posterior variance that cost less than the exact one, for the
certified validator: the variance given a subset of the training pairs (exact GPs of many
pairs), or the first principal directions of the variance's factor (SGPR, smaller exact GPs).

Hand-written because no library offers these bounds; tests/test_predictor.py checks them
against the exact variance and the certified validator's soundness tests run through them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import torch

from ccgp_torch.gp.linalg import inverse_factor

# The variance bounds (VarianceBounds.predict_numpy). Exact GPs of more pairs than SUBSETS_ABOVE:
# subsets of RANK training pairs about each of ANCHORS anchors (chosen by measurement with
# benchmarks/edge_eval.py and dubins_curve.py: 128 x 64 took 0.5-0.6x the time of 256 x 32 at
# the median; twice the anchors keep the smaller subsets about as tight). Sparse and smaller
# exact models: this many directions.
VARIANCE_BOUND_SUBSETS_ABOVE = 512
VARIANCE_BOUND_RANK = 128
VARIANCE_BOUND_ANCHORS = 64
VARIANCE_BOUND_DIRECTIONS = 64


class Posterior(Protocol):
    """What the bounds read of a frozen predictor (GPPredictor): its kind, hyperparameters,
    buffers and numpy fast path."""

    kind: str
    outputscale: float
    noise: float
    train_noise: torch.Tensor | None
    alpha: torch.Tensor
    train_scaled: torch.Tensor
    train_sq: torch.Tensor

    def numpy_state(
        self,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]: ...

    def numpy_mean_and_kernel(
        self, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | np.ndarray]: ...

    def numpy_variance(
        self,
        k: np.ndarray,
        factor: np.ndarray,
        extra: np.ndarray | None = None,
        noise: float | np.ndarray | None = None,
    ) -> np.ndarray: ...


class VarianceBounds:
    """The variance bounds of one frozen predictor (GPPredictor.bounds), with their factors
    computed once (the checkpoint makes them constant)."""

    def __init__(self, predictor: Posterior) -> None:
        self.predictor = predictor
        self._subsets: tuple[np.ndarray, ...] | None = None
        self._directions: np.ndarray | None = None

    @property
    def kind(self) -> str | None:
        """Which upper bound of the variance `predict_numpy` computes, where it is
        cheaper than the exact variance: "subsets" for an exact GP with many more training
        pairs than a subset, "directions" for an SGPR or a smaller exact GP with many more
        centres than directions, else None (an SVGP's posterior can exceed the prior)."""
        n = len(self.predictor.alpha)
        if self.predictor.kind == "exact" and n > VARIANCE_BOUND_SUBSETS_ABOVE:
            return "subsets"
        if self.predictor.kind in ("exact", "sgpr") and n > 2 * VARIANCE_BOUND_DIRECTIONS:
            return "directions"
        return None

    def predict_numpy(
        self, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray]]:
        """The exact mean, an upper bound of the variance, and a function that gives the exact
        variance at chosen rows, for a (m, D) numpy batch (a model with a bound `kind`).

        "subsets": the posterior variance given only a subset S of the training pairs, with
        the same kernel and noise: for jointly Gaussian values, conditioning on more
        observations never raises a posterior variance, so V[d(x) | y_S] >= V[d(x) | y] for any
        S. Each point takes the subset of its nearest anchor (VARIANCE_BOUND_ANCHORS pivots of
        the kernel matrix's greedy pivoted Cholesky, spread over the data): the
        VARIANCE_BOUND_RANK training pairs nearest that anchor, which carry most of what the
        data says near the point. It costs O(|S|^2) a point against the exact O(n^2).

        "directions": V_lat = s^2 - ||k(x, C) W||^2 for a factor W of the PSD matrix that the
        variance subtracts (exact GP: K^-1; SGPR: K_ZZ^-1 - A^-1), so keeping only some of
        W's columns subtracts less: an upper bound for any choice of columns, and W's columns
        can be rotated freely. They are rotated to the principal directions of k(C, C) W, so
        the first VARIANCE_BOUND_DIRECTIONS carry most of ||k W||^2 near the data: O(r m) a
        point against O(m^2).

        The mean stays exact (O(n) a point). Hand-written because no library offers these
        bounds; tests/test_predictor.py checks them against the exact variance and the
        certified validator's soundness tests run through them.

        Returns:
            mean (m,), var_upper (m,) >= the exact variance (up to round-off), and
            exact(rows) -> the exact variance at x[rows] (rows a bool mask or indices).
        """
        p = self.predictor
        mean, k, xs, noise = p.numpy_mean_and_kernel(x)

        def at(rows: np.ndarray) -> float | np.ndarray:  # the noise of those rows
            return noise[rows] if isinstance(noise, np.ndarray) else noise

        if self.kind == "directions":
            factor = self.factor()
            assert factor is not None  # every model with the directions bound has one
            var = p.numpy_variance(k, factor[:, :VARIANCE_BOUND_DIRECTIONS], noise=noise)
            return mean, var, lambda rows: p.numpy_variance(k[rows], factor, noise=at(rows))
        if self.kind != "subsets":
            raise ValueError(f"GPPredictor: this {self.predictor.kind} model has no variance bound")
        anchors, anchors_sq, subsets, factors = self.subsets()
        nearest = np.argmin(anchors_sq - 2.0 * (xs @ anchors.T), axis=1)
        var = np.empty(len(xs))
        for anchor in np.unique(nearest):
            rows = nearest == anchor
            var[rows] = p.numpy_variance(
                k[rows][:, subsets[anchor]], factors[anchor], noise=at(rows)
            )
        chol_inv_t = p.numpy_state()[4]
        return mean, var, lambda rows: p.numpy_variance(k[rows], chol_inv_t, noise=at(rows))

    def factor(self) -> np.ndarray | None:
        """W (m, m) with V_lat = s^2 - ||k(x, C) W||^2: the factor F rotated so that its
        columns are ordered by how much of ||k W||^2 they carry at the centres
        (predict_numpy, "directions"), for an exact GP without the subsets bound or an
        SGPR; None for other models."""
        p = self.predictor
        if self.predictor.kind not in ("exact", "sgpr") or self.kind == "subsets":
            return None
        if self._directions is None:
            _, centres, centres_sq, _, factor, _ = p.numpy_state()
            sq = centres_sq[:, None] + centres_sq - 2.0 * (centres @ centres.T)
            kernel = p.outputscale * np.exp(-0.5 * np.maximum(sq, 0.0))
            _, _, rotation_t = np.linalg.svd(kernel @ factor, full_matrices=False)
            self._directions = np.ascontiguousarray(factor @ rotation_t.T)
        return self._directions

    def subsets(self) -> tuple[np.ndarray, ...]:
        """The variance bound's anchors (A, F) (scaled features) and their squared norms (A,),
        each anchor's subset S_a (A, r) of training-pair indices and
        F_a = chol(k(S_a, S_a) + noise)^-T (A, r, r) (noise: sigma^2 I, or a geometric
        noise's diagonal of those pairs)."""
        p = self.predictor
        if self._subsets is None:
            from linear_operator.functions import pivoted_cholesky

            with torch.no_grad():
                xs = p.train_scaled
                kernel = p.outputscale * torch.exp(-0.5 * torch.cdist(xs, xs).square())
                count = min(VARIANCE_BOUND_ANCHORS, len(xs))
                _, pivots = pivoted_cholesky(kernel, rank=count, return_pivots=True)
                anchors = pivots[:count]
                rank = min(VARIANCE_BOUND_RANK, len(xs))
                subsets = torch.topk(kernel[anchors], rank, dim=1).indices  # nearest pairs
                noises = p.train_noise
                if noises is None:
                    noises = torch.full((len(xs),), p.noise, dtype=xs.dtype, device=xs.device)
                factors = torch.stack(
                    [
                        inverse_factor(kernel[s][:, s] + torch.diag(noises[s]), p.outputscale)[1]
                        for s in subsets
                    ]
                )
            self._subsets = (
                xs[anchors].cpu().numpy(),
                p.train_sq[anchors].cpu().numpy(),
                subsets.cpu().numpy(),
                factors.cpu().numpy(),
            )
        return self._subsets
