"""Split-conformal calibration of a GP's standardised residuals, optionally in bins of E[d]
(Mondrian conformal): the quantile the chance constraint uses instead of the Gaussian one,
and the calibrated P(d < 0).

A predictor holds one `ConformalCalibration` once calibrated (GPPredictor.calibrate, from the
checkpoint's held-out pairs) and asks it for `threshold`, `min_delta` and `probability`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.special

from ccgp_torch.errors import ConfigError


def calibrated_probability(scores: np.ndarray, t: np.ndarray) -> np.ndarray:
    """P(s < t) from sorted calibration `scores` of standardised residuals: the fraction of
    scores below t, and below the smallest score s_(1) the Gaussian tail scaled to 1/n there
    (GPPredictor.collision_probability)."""
    n, low = len(scores), scores[0]
    tail = np.exp(scipy.special.log_ndtr(np.minimum(t, low)) - scipy.special.log_ndtr(low)) / n
    return np.where(t <= low, tail, np.searchsorted(scores, t, side="left") / n)


@dataclass(frozen=True)
class ConformalCalibration:
    """The sorted scores s_i = (d_i - E[d(x_i)]) / sqrt(V[d(x_i)]) of n held-out pairs.

    Attributes:
        scores: (n,) all of them, sorted.
        edges: (B - 1,) edges of the bins of E[d] (empty: one bin).
        groups: B arrays, each bin's sorted scores.
    """

    scores: np.ndarray
    edges: np.ndarray
    groups: tuple[np.ndarray, ...]

    @classmethod
    def from_scores(
        cls, scores: np.ndarray, mean: np.ndarray, bins: int = 1
    ) -> ConformalCalibration:
        """The calibration of `scores` (n,) of pairs whose predicted E[d] is `mean` (n,): with
        `bins` > 1 split into bins of E[d] with equal numbers of pairs, so that the guarantee
        holds within each bin, near contact as far from it, rather than only over the data's
        mix of states. (The edges are quantiles of the held-out pairs' E[d], a function of
        their inputs only.)"""
        ordered = np.sort(scores)
        if bins <= 1:
            return cls(ordered, np.empty(0), (ordered,))
        edges = list(np.unique(np.quantile(mean, np.arange(1, bins) / bins)))
        while True:  # merge a bin that ties in E[d] left empty into its neighbour
            counts = np.bincount(np.digitize(mean, edges), minlength=len(edges) + 1)
            if counts.all():
                break
            del edges[min(int(np.argmin(counts)), len(edges) - 1)]
        which = np.digitize(mean, edges)
        groups = tuple(np.sort(scores[which == b]) for b in range(len(edges) + 1))
        return cls(ordered, np.array(edges), groups)

    @property
    def min_delta(self) -> float:
        """The smallest delta `threshold` accepts: 1 / (n + 1) for n pairs in the smallest bin."""
        return max(1.0 / (len(group) + 1) for group in self.groups)

    def threshold(self, delta: float) -> float:
        """c = -s_(k) / sqrt(2) with k = floor(delta (n + 1)), the largest of the bins' own
        (GPPredictor.threshold gives the argument).

        Raises:
            ConfigError: delta below 1 / (n + 1) (no calibration score is that low).
        """
        if delta < self.min_delta:
            n = min(len(group) for group in self.groups)
            raise ConfigError(
                f"field 'delta': {delta} is below 1 / (n + 1) = {self.min_delta:.3g} for the "
                f"{n} calibration pairs of this conformal model"
                + (" (its smallest bin)" if len(self.groups) > 1 else "")
                + "; raise delta, or train with a larger holdout_fraction or more data"
            )
        lowest = min(float(g[math.floor(delta * (len(g) + 1)) - 1]) for g in self.groups)
        return -lowest / math.sqrt(2)

    def probability(self, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """P(d < 0) elementwise: in each state's own bin of E[d], the fraction of scores below
        t = -E[d] / sqrt(V) (calibrated_probability)."""
        t = -mean / np.sqrt(var)
        which = np.digitize(mean, self.edges)  # each state's own bin (one: 0)
        p = np.empty_like(t)
        for b, group in enumerate(self.groups):
            p[which == b] = calibrated_probability(group, t[which == b])
        return p
