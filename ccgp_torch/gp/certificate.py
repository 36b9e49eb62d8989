"""The constants a model supplies to the certified validator: a Lipschitz certificate of
h(x) = E[d] - b sqrt(V[d]) in the kernel metric (GPPredictor.certificate builds one)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ccgp_torch.gp.geometric import GeometricMean


@dataclass(frozen=True)
class LipschitzCertificate:
    """What a model supplies so that a validator can bound h(x) = E[d] - b sqrt(V[d]) on an edge.

    The argument (see CertifiedValidator): in the RKHS H of the kernel k,
        |E[d(x)] - E[d(x')]|  <= ||mu - m||_H d_k(x, x'),
        |sqrt V(x) - sqrt V(x')| <= d_k(x, x'),
    with the kernel metric d_k(x, x') = ||k(x, .) - k(x', .)||_H. A model supplies its mean's
    RKHS norm and an upper bound of d_k as a function of the lengthscale-scaled input distance
    r = ||(x - x') / l||, with its inverse. (Sparse models: the same with the inducing points
    as centres; the sqrt V bound holds with constant std_lipschitz.) For ScaleKernel(RBF) with
    outputscale s^2 the metric is exact: d_k = s sqrt(2 (1 - exp(-r^2 / 2))) (<= s r, the
    linear bound, never used).

    Attributes:
        mean_rkhs_norm: ||mu - m||_H = sqrt(alpha^T K alpha) (K without the noise term).
        outputscale: s^2 = k(x, x).
        inv_lengthscale: (D,) per state coordinate, so that r <= ||dx * inv_lengthscale||_p (1 / l
            for the identity feature map; see gp/features.py).
        std_lipschitz: L_V with |sqrt V(x) - sqrt V(x')| <= L_V d_k(x, x') (1 unless an SVGP's
            variational covariance exceeds the prior somewhere).
        geometric: the geometric prior mean d_geom, whose own variation along a motion adds
            to the bound (its `rate` and `lipschitz`), or None (a constant prior mean).
        state_norm: the p of that norm (the feature map's: 1 for the fk map, else 2).
        noise_lipschitz: L_sigma with |sigma(x) - sigma(x')| <= L_sigma |d_geom(x) -
            d_geom(x')| for a geometric noise in the predictive variance (gp/noise.py), else 0:
            sqrt(V_lat + sigma^2) moves by at most the sum of sqrt(V_lat)'s and sigma's moves
            (the triangle inequality in the plane), so h's bound gains sqrt(2) c L_sigma times
            d_geom's own rate.
    """

    mean_rkhs_norm: float
    outputscale: float
    inv_lengthscale: np.ndarray
    std_lipschitz: float = 1.0
    geometric: GeometricMean | None = None
    state_norm: int = 2
    noise_lipschitz: float = 0.0

    def scaled_length(self, step: np.ndarray) -> np.ndarray:
        """(E, D) straight motions -> (E,) their bound of r: ||step * inv_lengthscale||_p."""
        return np.linalg.norm(step * self.inv_lengthscale, ord=self.state_norm, axis=-1)

    @property
    def speed(self) -> float:
        """The bound of r per unit of a curve's arc length in state space: the largest
        ||v * inv_lengthscale||_p over unit vectors v (its largest entry for p = 2, its
        2-norm for p = 1, by Cauchy-Schwarz)."""
        s = self.inv_lengthscale
        return float(s.max() if self.state_norm == 2 else np.linalg.norm(s))

    def kernel_distance(self, r: np.ndarray) -> np.ndarray:
        """d_k as a function of the scaled distance r (elementwise)."""
        return math.sqrt(self.outputscale) * np.sqrt(2.0 * -np.expm1(-0.5 * np.square(r)))

    def scaled_radius(self, d: np.ndarray) -> np.ndarray:
        """The largest r with kernel_distance(r) <= d (inf where d >= s sqrt(2)), elementwise."""
        u = np.square(d) / (2.0 * self.outputscale)
        with np.errstate(divide="ignore"):
            r = np.sqrt(-2.0 * np.log1p(-np.minimum(u, 1.0)))
        return np.where(u >= 1.0, np.inf, r)
