"""The frozen posterior used at plan time: mean and variance of d(x) with all solves cached.

Written by hand rather than calling GPyTorch's prediction path because it runs inside every
OMPL callback: GPyTorch rebuilds lazy tensors and caches per call (~1 ms), while this is two
small matmuls. tests/test_predictor.py checks it against GPyTorch's own predictions.

For the exact GP with K = k(X, X) + sigma^2 I = L L^T and alpha = K^-1 (y - c):
    E[d(x)]        = c + k(x, X) alpha
    V_latent[d(x)] = s^2 - ||L^-1 k(X, x)||^2
    V_pred[d(x)]   = V_latent + sigma^2          (the paper's GPy code used this one)
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from ccgp_torch.errors import DataError
from ccgp_torch.gp.models import ExactGPModel

VARIANCE_FLOOR = 1e-12


@dataclass(frozen=True)
class LipschitzCertificate:
    """What a model supplies so that a validator can bound h(x) = E[d] - b sqrt(V[d]) on an edge.

    The argument (see CertifiedValidator): in the RKHS H of the kernel k,
        |E[d](x) - E[d](x')|  <= ||mu - m||_H d_k(x, x'),
        |sqrt V(x) - sqrt V(x')| <= d_k(x, x'),
    with the kernel metric d_k(x, x') = ||k(x, .) - k(x', .)||_H. A model supplies its mean's
    RKHS norm and an upper bound of d_k as a function of the lengthscale-scaled input distance
    r = ||(x - x') / l||, with its inverse. For ScaleKernel(RBF) with outputscale s^2 the metric
    is exact: d_k = s sqrt(2 (1 - exp(-r^2 / 2))) (<= s r, the linear bound, never used).

    Attributes:
        mean_rkhs_norm: ||mu - m||_H = sqrt(alpha^T K alpha) (K without the noise term).
        outputscale: s^2 = k(x, x).
        inv_lengthscale: (D,) 1 / l, to turn input displacements into r.
    """

    mean_rkhs_norm: float
    outputscale: float
    inv_lengthscale: np.ndarray

    def kernel_distance(self, r: np.ndarray) -> np.ndarray:
        """d_k as a function of the scaled distance r (elementwise)."""
        return math.sqrt(self.outputscale) * np.sqrt(2.0 * -np.expm1(-0.5 * np.square(r)))

    def scaled_radius(self, d: np.ndarray) -> np.ndarray:
        """The largest r with kernel_distance(r) <= d (inf where d >= s sqrt(2)), elementwise."""
        u = np.square(d) / (2.0 * self.outputscale)
        with np.errstate(divide="ignore"):
            r = np.sqrt(-2.0 * np.log1p(-np.minimum(u, 1.0)))
        return np.where(u >= 1.0, np.inf, r)


def stable_cholesky(matrix: torch.Tensor, scale: float, tries: int = 4) -> torch.Tensor:
    """Cholesky factor of a kernel matrix, adding jitter (1e-10 .. 1e-7 times `scale`) on failure.

    Raises:
        DataError: when even the largest jitter leaves the matrix indefinite.
    """
    chol, info = torch.linalg.cholesky_ex(matrix)
    jitter = 1e-10 * scale
    eye = torch.eye(len(matrix), dtype=matrix.dtype, device=matrix.device)
    for _ in range(tries):
        if int(info) == 0:
            return chol
        warnings.warn(f"Cholesky failed; retrying with jitter {jitter:.1e}", stacklevel=3)
        chol, info = torch.linalg.cholesky_ex(matrix + jitter * eye)
        jitter *= 10
    if int(info) == 0:
        return chol
    raise DataError(
        f"the {len(matrix)} x {len(matrix)} kernel matrix is not positive definite even with "
        f"jitter {jitter / 10:.1e}: the training states are (near) duplicates or the noise is "
        "too small; collect more varied data or retrain with a larger noise"
    )


class ExactPredictor(nn.Module):
    """Mean and variance of d for batches of states, from a fitted exact RBF GP.

    Args:
        train_x: (n, D); train_y: (n,).
        lengthscale: (D,); outputscale, noise, mean: scalars (natural units).
        include_noise: whether `predict` adds the noise variance sigma^2 (default True).
    """

    def __init__(
        self,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        lengthscale: torch.Tensor,
        outputscale: float,
        noise: float,
        mean: float,
        include_noise: bool = True,
    ) -> None:
        super().__init__()
        dtype, device = train_x.dtype, train_x.device
        inv_ls = 1.0 / lengthscale.to(dtype=dtype, device=device).reshape(-1)
        xs = train_x * inv_ls  # (n, D)
        kernel = outputscale * torch.exp(-0.5 * torch.cdist(xs, xs).square())
        eye = torch.eye(len(train_x), dtype=dtype, device=device)
        chol = stable_cholesky(kernel + noise * eye, scale=outputscale)
        alpha = torch.cholesky_solve((train_y - mean)[:, None], chol)[:, 0]
        self.register_buffer("inv_lengthscale", inv_ls)
        self.register_buffer("train_scaled", xs)
        self.register_buffer("train_sq", xs.square().sum(-1))
        self.register_buffer("alpha", alpha)
        self.register_buffer("chol_inv_t", torch.linalg.solve_triangular(chol, eye, upper=False).T)
        self.mean_rkhs_norm = float(torch.sqrt((alpha @ kernel @ alpha).clamp_min(0.0)))
        self.outputscale = float(outputscale)
        self.noise = float(noise)
        self.mean = float(mean)
        self.include_noise = include_noise
        self.negative_variances = 0  # count of clamped variances, reported by the stages
        self._numpy: tuple[np.ndarray, ...] | None = None

    @classmethod
    def from_model(cls, model: ExactGPModel, include_noise: bool = True) -> ExactPredictor:
        """Freeze a fitted ExactGPModel (its training data and hyperparameters)."""
        hp = model.covar_module
        return cls(
            model.train_inputs[0].detach(),
            model.train_targets.detach(),
            hp.base_kernel.lengthscale.detach(),
            float(hp.outputscale.detach()),
            float(model.likelihood.noise.detach().reshape(-1)[0]),
            float(model.mean_module.constant.detach()),
            include_noise,
        )

    def certificate(self) -> LipschitzCertificate:
        """The constants the certified validator needs (fixed by the checkpoint)."""
        inv_ls = self.inv_lengthscale.detach().cpu().numpy()
        return LipschitzCertificate(self.mean_rkhs_norm, self.outputscale, inv_ls)

    def cross_kernel(self, x: torch.Tensor) -> torch.Tensor:
        """(..., D) -> (..., n) k(x, X)."""
        xs = x * self.inv_lengthscale
        sq = xs.square().sum(-1, keepdim=True) + self.train_sq - 2.0 * xs @ self.train_scaled.T
        return self.outputscale * torch.exp(-0.5 * sq.clamp_min(0.0))

    def predict_numpy(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`predict` for a small (m, D) float64 numpy batch on the CPU.

        The same formulas in numpy: an OMPL callback evaluates a handful of points, where
        torch's per-op dispatch (~5 us an op) costs more than the arithmetic and numpy's (~1 us)
        does not. tests/test_predictor.py checks it equals `predict`.
        """
        if self._numpy is None:
            self._numpy = tuple(
                t.detach().cpu().numpy()
                for t in (
                    self.inv_lengthscale,
                    self.train_scaled,
                    self.train_sq,
                    self.alpha,
                    self.chol_inv_t,
                )
            )
        inv_ls, train, train_sq, alpha, chol_inv_t = self._numpy
        xs = x * inv_ls
        sq = np.einsum("md,md->m", xs, xs)[:, None] + train_sq - 2.0 * (xs @ train.T)
        k = self.outputscale * np.exp(-0.5 * np.maximum(sq, 0.0))
        mean = self.mean + k @ alpha
        v = k @ chol_inv_t
        var = self.outputscale - np.einsum("mn,mn->m", v, v)
        if self.include_noise:
            var = var + self.noise
        if var.min() < VARIANCE_FLOOR:
            self.negative_variances += int((var < VARIANCE_FLOOR).sum())
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=2)
            var = np.maximum(var, VARIANCE_FLOOR)
        return mean, var

    @torch.no_grad()
    def predict(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior mean and variance of d at states x.

        Args:
            x: (..., D) states in the predictor's dtype and device.
        Returns:
            mean (...), variance (...) in metres and metres^2; variance is latent + noise when
            include_noise, else latent; clamped at 1e-12 (with a warning) if round-off makes it
            negative.
        """
        k = self.cross_kernel(x)  # (..., n)
        mean = self.mean + k @ self.alpha
        var = self.outputscale - (k @ self.chol_inv_t).square().sum(-1)
        if self.include_noise:
            var = var + self.noise
        low = var < VARIANCE_FLOOR
        if low.any():
            self.negative_variances += int(low.sum())
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=2)
            var = var.clamp_min(VARIANCE_FLOOR)
        return mean, var
