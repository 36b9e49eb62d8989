"""The frozen posterior used at plan time: mean and variance of d(x) with all solves cached.

Written by hand rather than calling GPyTorch's prediction path because it runs inside every
OMPL callback: GPyTorch rebuilds lazy tensors and caches per call (~1 ms), while this is two
small matmuls. tests/test_predictor.py checks it against GPyTorch's own predictions (and SGPR
against the exact GP when its inducing points are the training states).

For the exact GP with K = k(X, X) + sigma^2 I = L L^T and alpha = K^-1 (y - c):
    E[d(x)]        = c + k(x, X) alpha              (+ d_geom(x) with a geometric prior mean)
    V_latent[d(x)] = s^2 - ||L^-1 k(X, x)||^2
    V_pred[d(x)]   = V_latent + sigma^2          (the paper's GPy code used this one)
With a geometric noise (gp/noise.py) sigma^2 I becomes diag(sigma^2(d_geom(x_i))) in K and
V_pred adds sigma^2(d_geom(x)).
Sparse models have the same form over m inducing points (SGPR with another factor F; an SVGP
adds one more m x m term), O(m^2) per state; see GPPredictor.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import torch
from torch import nn

from ccgp_torch.chance import collision_probability, threshold
from ccgp_torch.config import RobotConfig
from ccgp_torch.gp.certificate import LipschitzCertificate
from ccgp_torch.gp.conformal import ConformalCalibration
from ccgp_torch.gp.features import FeatureMap
from ccgp_torch.gp.features import feature_map as named_feature_map
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.linalg import check_tensor, inverse_factor, rbf_kernel
from ccgp_torch.gp.noise import GeometricNoise
from ccgp_torch.gp.variance_bounds import VarianceBounds

VARIANCE_FLOOR = 1e-12


# GPPredictor.numpy_state: 1 / lengthscale, scaled centres and their squared norms, alpha,
# the variance's factor F and the SVGP's extra factor G (None for the others).
NumpyState = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]


class GPPredictor(nn.Module):
    """Mean and variance of d for batches of states, from a fitted RBF GP (exact or sparse).

    Every model here has a posterior of one form, over centres C (training states for the
    exact GP, inducing points for SGPR and SVGP):
        E[d(x)]        = c + k(x, C) alpha
        V_latent[d(x)] = s^2 - ||k(x, C) F||^2 + ||k(x, C) G||^2     (G only for SVGP)
    Build one with `exact`, `sgpr` or `svgp`, or from a fitted model with gp.kinds.freeze.

    Args:
        centers: (m, D); alpha: (m,); var_factor F: (m, m); var_extra G: (m, m) or None.
        lengthscale: (D,); outputscale, noise, mean: scalars (natural units).
        mean_rkhs_norm: ||k(., C) alpha||_H = sqrt(alpha^T k(C, C) alpha).
        std_lipschitz: a bound of sqrt(V) 's Lipschitz constant in the kernel metric (1 when
            the posterior covariance is dominated by the prior; see `svgp`).
        include_noise: whether `predict` adds the noise variance sigma^2 (default True).
        kind: "exact", "sgpr" or "svgp", for messages.
        feature_map: applied to states before the kernel (gp/features.py; a name or a map).
        geometric: d_geom added to the mean (the model's targets were d - d_geom; see
            gp/geometric.py), or None.

    A model with a geometric noise (set by gp.kinds.freeze) has `noise_model`, its training
    pairs' variances `train_noise` (n,), and `noise` the smallest variance it gives anywhere.
    """

    # The posterior's buffers (registered in __init__, so that .to() moves them).
    inv_lengthscale: torch.Tensor
    train_scaled: torch.Tensor
    train_sq: torch.Tensor
    alpha: torch.Tensor
    chol_inv_t: torch.Tensor
    var_extra: torch.Tensor | None
    train_noise: torch.Tensor | None

    def __init__(
        self,
        centers: torch.Tensor,
        alpha: torch.Tensor,
        var_factor: torch.Tensor,
        var_extra: torch.Tensor | None,
        lengthscale: torch.Tensor,
        outputscale: float,
        noise: float,
        mean: float,
        mean_rkhs_norm: float,
        std_lipschitz: float = 1.0,
        include_noise: bool = True,
        kind: str = "exact",
        feature_map: str | FeatureMap = "identity",
        geometric: GeometricMean | None = None,
    ) -> None:
        super().__init__()
        m = len(check_tensor("centers", centers, (None, None)))
        check_tensor("alpha", alpha, (m,), centers)
        check_tensor("var_factor", var_factor, (m, None), centers)
        if var_extra is not None:
            check_tensor("var_extra", var_extra, (m, None), centers)
        dtype, device = centers.dtype, centers.device
        inv_ls = 1.0 / lengthscale.to(dtype=dtype, device=device).reshape(-1)
        xs = centers * inv_ls
        self.register_buffer("inv_lengthscale", inv_ls)
        self.register_buffer("train_scaled", xs)
        self.register_buffer("train_sq", xs.square().sum(-1))
        self.register_buffer("alpha", alpha)
        self.register_buffer("chol_inv_t", var_factor)
        self.register_buffer("var_extra", var_extra)
        self.register_buffer("train_noise", None)
        self.noise_model: GeometricNoise | None = None
        self.mean_rkhs_norm = float(mean_rkhs_norm)
        self.std_lipschitz = float(std_lipschitz)
        self.outputscale = float(outputscale)
        self.noise = float(noise)
        self.mean = float(mean)
        self.include_noise = include_noise
        self.kind = kind
        self.feature_map = _as_feature_map(feature_map)
        self.geometric = geometric
        self.calibration: ConformalCalibration | None = None  # see calibrate
        self.label: str | None = None  # the event its data labels (collect's `label`)
        self.trained_robot: RobotConfig | None = None  # the robot its data came from
        self.negative_variances = 0  # count of clamped variances, reported by the stages
        self._numpy: NumpyState | None = None
        self.bounds = VarianceBounds(self)  # cheaper upper bounds of the variance

    @staticmethod
    def _rkhs_norm(alpha: torch.Tensor, kernel: torch.Tensor) -> float:
        return float(torch.sqrt((alpha @ kernel @ alpha).clamp_min(0.0)))

    @classmethod
    def exact(
        cls,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        lengthscale: torch.Tensor,
        outputscale: float,
        noise: float | torch.Tensor,
        mean: float,
        include_noise: bool = True,
    ) -> GPPredictor:
        """The exact GP: K = k(X, X) + sigma^2 I = L L^T, alpha = K^-1 (y - c), F = L^-T
        (`noise` (n,): each pair's own sigma^2, kept as `train_noise`)."""
        n = len(check_tensor("train_x", train_x, (None, None)))
        check_tensor("train_y", train_y, (n,), train_x)
        inv_ls = 1.0 / lengthscale.to(train_x).reshape(-1)
        kernel = rbf_kernel(train_x, train_x, inv_ls, outputscale)
        if isinstance(noise, torch.Tensor):
            noises = check_tensor("noise", noise, (n,), train_x)
        else:
            noises = torch.full((n,), float(noise), dtype=train_x.dtype, device=train_x.device)
        chol, factor = inverse_factor(kernel + torch.diag(noises), outputscale)
        alpha = torch.cholesky_solve((train_y - mean)[:, None], chol)[:, 0]
        norm = cls._rkhs_norm(alpha, kernel)
        predictor = cls(
            train_x,
            alpha,
            factor,
            None,
            lengthscale,
            outputscale,
            float(noises.min()),
            mean,
            norm,
            include_noise=include_noise,
        )
        if isinstance(noise, torch.Tensor):
            predictor.train_noise = noises
        return predictor

    @classmethod
    def sgpr(
        cls,
        train_x: torch.Tensor,
        train_y: torch.Tensor,
        inducing: torch.Tensor,
        lengthscale: torch.Tensor,
        outputscale: float,
        noise: float,
        mean: float,
        include_noise: bool = True,
    ) -> GPPredictor:
        """Titsias' variational posterior q(f) (the DTC predictive), with Z the inducing points:
            A = K_ZZ + K_ZX K_XZ / sigma^2,  alpha = A^-1 K_ZX (y - c) / sigma^2,
            V = s^2 - k_xZ (K_ZZ^-1 - A^-1) k_Zx.
        With K_ZZ = L L^T and the whitened data term P = L^-1 K_ZX K_XZ L^-T / sigma^2 = U diag(l)
        U^T, K_ZZ^-1 - A^-1 = L^-T U diag(l / (1 + l)) U^T L^-1, so V = s^2 - ||k_xZ F||^2 with
        F = L^-T U diag(sqrt(l / (1 + l))): one factor, as for the exact GP, and no difference
        of two large terms (||k_xZ F||^2 <= ||L^-1 k_Zx||^2 <= s^2). With Z = X it is the
        exact GP.
        """
        n, dim = check_tensor("train_x", train_x, (None, None)).shape
        check_tensor("train_y", train_y, (n,), train_x)
        check_tensor("inducing", inducing, (None, dim), train_x)
        inv_ls = 1.0 / lengthscale.to(train_x).reshape(-1)
        k_zz = rbf_kernel(inducing, inducing, inv_ls, outputscale)
        k_zx = rbf_kernel(inducing, train_x, inv_ls, outputscale)
        _, chol_inv_t = inverse_factor(k_zz, outputscale)
        whitened = chol_inv_t.T @ k_zx  # L^-1 K_ZX
        eigval, eigvec = torch.linalg.eigh(whitened @ whitened.T / noise)
        eigval = eigval.clamp_min(0.0)  # P >= 0; below 0 is round-off
        factor = chol_inv_t @ eigvec * torch.sqrt(eigval / (1.0 + eigval))
        projected = eigvec.T @ (whitened @ (train_y - mean)) / (1.0 + eigval)
        alpha = chol_inv_t @ (eigvec @ projected) / noise  # A^-1 K_ZX (y - c) / sigma^2
        norm = cls._rkhs_norm(alpha, k_zz)
        return cls(
            inducing,
            alpha,
            factor,
            None,
            lengthscale,
            outputscale,
            noise,
            mean,
            norm,
            include_noise=include_noise,
            kind="sgpr",
        )

    @classmethod
    def svgp(
        cls,
        inducing: torch.Tensor,
        whitened_mean: torch.Tensor,
        whitened_chol: torch.Tensor,
        lengthscale: torch.Tensor,
        outputscale: float,
        noise: float,
        mean: float,
        include_noise: bool = True,
        jitter: float = 0.0,
    ) -> GPPredictor:
        """The whitened SVGP posterior, K_ZZ + jitter I = L L^T (GPyTorch's jitter, so that this
        is the trained model's posterior), q(v) = N(m_w, S_w = R R^T), u = L v:
            alpha = L^-T m_w,  V = s^2 - ||k_xZ L^-T||^2 + ||k_xZ L^-T R||^2,
        so F = L^-T and G = L^-T R. Its posterior covariance exceeds the prior where S_w has
        eigenvalues above 1, so sqrt(V) is sqrt(max(1, lambda_max(S_w)))-Lipschitz in the
        kernel metric (1 for the exact GP and SGPR); jitter only shrinks the L^-T k_Zx term.
        """
        m = len(check_tensor("inducing", inducing, (None, None)))
        check_tensor("whitened_mean", whitened_mean, (m,), inducing)
        check_tensor("whitened_chol", whitened_chol, (m, m), inducing)
        inv_ls = 1.0 / lengthscale.to(inducing).reshape(-1)
        k_zz = rbf_kernel(inducing, inducing, inv_ls, outputscale)
        eye = torch.eye(len(inducing), dtype=inducing.dtype, device=inducing.device)
        _, f = inverse_factor(k_zz + jitter * eye, outputscale)
        alpha = f @ whitened_mean
        cov = whitened_chol @ whitened_chol.T
        top = float(torch.linalg.eigvalsh(cov).max())
        norm = cls._rkhs_norm(alpha, k_zz)
        return cls(
            inducing,
            alpha,
            f,
            f @ whitened_chol,
            lengthscale,
            outputscale,
            noise,
            mean,
            norm,
            std_lipschitz=math.sqrt(max(1.0, top)),
            include_noise=include_noise,
            kind="svgp",
        )

    def calibrate(
        self,
        x: torch.Tensor,
        d: torch.Tensor,
        prediction: tuple[torch.Tensor, torch.Tensor] | None = None,
        bins: int = 1,
        noise: torch.Tensor | None = None,
    ) -> None:
        """Split-conformal calibration on held-out pairs (x (n, D) states, d (n,) distances):
        keep the sorted standardised residuals s_i = (d_i - E[d(x_i)]) / sqrt(V[d(x_i)]),
        with this predictor's variance setting, for `threshold`. `prediction`: this model's
        (mean, latent variance) at x, as the checkpoint caches them (an exact GP's prediction
        of thousands of pairs costs a second); else predicted here. `noise`: a geometric
        noise's variances at x with a cached prediction (else computed from d_geom at x).

        With `bins` > 1 the scores are also split into bins of the predicted E[d] with equal
        numbers of pairs (Mondrian conformal): a state's bin is that of its own E[d], so the
        guarantee holds within each bin, near contact as far from it, rather than only over
        the data's mix of states. (The edges are quantiles of the held-out pairs' E[d], a
        function of their inputs only.)"""
        if prediction is None:
            mean, var = self.predict(x)
        else:
            if noise is None and self.noise_model is not None:
                noise = self.noise_at(self._geometry(x))
            mean, var = prediction[0], self.variance_from_latent(prediction[1], noise)
        scores = ((d - mean) / var.sqrt()).cpu().numpy()
        self.calibration = ConformalCalibration.from_scores(scores, mean.cpu().numpy(), bins)

    def variance_from_latent(
        self, latent: torch.Tensor, noise: torch.Tensor | None = None
    ) -> torch.Tensor:
        """This predictor's variance setting applied to latent variances: + noise when
        include_noise (`noise`: a geometric noise's at those states), clamped at
        VARIANCE_FLOOR (as `predict` does)."""
        if not self.include_noise:
            return latent.clamp_min(VARIANCE_FLOOR)
        return (latent + (self.noise if noise is None else noise)).clamp_min(VARIANCE_FLOOR)

    def noise_at(self, geometry: Any) -> Any:
        """The noise variance at states of d_geom `geometry` (torch or numpy): the one
        sigma^2, or the geometric noise's sigma^2(d_geom)."""
        if self.noise_model is None:
            return self.noise
        if geometry is None:
            raise ValueError("GPPredictor: a geometric noise needs the geometric mean's d_geom")
        if isinstance(geometry, torch.Tensor):
            with torch.no_grad():
                return self.noise_model(geometry)
        return self.noise_model.numpy(geometry)

    def _geometry(self, x: Any) -> Any:
        """d_geom at states x (None without the geometric mean)."""
        return None if self.geometric is None else self.geometric(x)

    @property
    def min_delta(self) -> float:
        """The smallest delta `threshold` accepts: 1 / (n + 1) when calibrated on n pairs (in
        the smallest bin)."""
        return 0.0 if self.calibration is None else self.calibration.min_delta

    def threshold(self, delta: float) -> float:
        """The c in g(x) = E[d] / sqrt(2 V[d]) >= c that makes P(d(x) < 0) <= delta.

        Gaussian: c = erfinv(1 - 2 delta). Conformal (after `calibrate` on n pairs): with
        k = floor(delta (n + 1)) and s_(k) the k-th smallest score, c = -s_(k) / sqrt(2), so
        g >= c <=> E[d] - q sqrt(V) >= 0 with q = -s_(k); for a new pair exchangeable with the
        calibration pairs, P(d < E[d] - q sqrt(V)) = P(s < s_(k)) <= k / (n + 1) <= delta
        (the rank of s among n + 1 is uniform), a finite-sample guarantee that needs no
        Gaussian assumption. It holds marginally, over the data's distribution of states.
        Calibrated in bins of E[d], c is the largest of the bins' own c: one threshold for
        every state (the certified validator's proof needs one), which holds in every bin.

        Raises:
            ValueError: delta outside (0, 0.5).
            ConfigError: delta below 1 / (n + 1) (no calibration score is that low).
        """
        c = threshold(delta)
        return c if self.calibration is None else self.calibration.threshold(delta)

    def collision_probability(
        self, mean: np.ndarray, var: np.ndarray, calibrated: bool = True
    ) -> np.ndarray:
        """P(d < 0) from predicted mean and variance (elementwise): the Gaussian
        Phi(-E[d] / sqrt(V)) (uncalibrated, or with `calibrated=False`), or the fraction of
        calibration scores below t = -E[d] / sqrt(V) (the empirical distribution `threshold`
        takes its quantiles from). Below the smallest score s_(1) the empirical fraction is 0,
        which would call every state far from obstacles certain: there the Gaussian tail takes
        over, scaled to 1/n at s_(1) (continuous, and it decays as the Gaussian model's does)."""
        mean, var = np.asarray(mean), np.asarray(var)
        if self.calibration is None or not calibrated:
            return collision_probability(torch.as_tensor(mean), torch.as_tensor(var)).numpy()
        return self.calibration.probability(mean, var)

    def certificate(self) -> LipschitzCertificate:
        """The constants the certified validator needs (fixed by the checkpoint)."""
        inv_ls = self.feature_map.state_scales(self.inv_lengthscale.detach().cpu().numpy())
        return LipschitzCertificate(
            self.mean_rkhs_norm,
            self.outputscale,
            inv_ls,
            self.std_lipschitz,
            self.geometric,
            self.feature_map.state_norm,
            self.noise_model.lipschitz if self.noise_model and self.include_noise else 0.0,
        )

    def cross_kernel(self, x: torch.Tensor) -> torch.Tensor:
        """(..., D) features -> (..., n) k(x, X)."""
        if x.shape[-1] != self.train_scaled.shape[-1]:
            raise ValueError(
                f"GPPredictor: 'x' gives {x.shape[-1]} inputs after the {self.feature_map.name} "
                f"feature map; the model has {self.train_scaled.shape[-1]}"
            )
        xs = x * self.inv_lengthscale
        sq = xs.square().sum(-1, keepdim=True) + self.train_sq - 2.0 * xs @ self.train_scaled.T
        return self.outputscale * torch.exp(-0.5 * sq.clamp_min(0.0))

    def numpy_state(self) -> NumpyState:
        """The buffers as numpy arrays (cached: the checkpoint makes them constant)."""
        if self._numpy is None:
            inv_ls, train, train_sq, alpha, factor = (
                t.detach().cpu().numpy()
                for t in (
                    self.inv_lengthscale,
                    self.train_scaled,
                    self.train_sq,
                    self.alpha,
                    self.chol_inv_t,
                )
            )
            extra = None if self.var_extra is None else self.var_extra.detach().cpu().numpy()
            self._numpy = (inv_ls, train, train_sq, alpha, factor, extra)
        return self._numpy

    def numpy_mean_and_kernel(
        self, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | np.ndarray]:
        """(m, D) states -> E[d] (m,), k(x, C) (m, n), the scaled features (m, F) and the
        noise variance (one, or (m,) of a geometric noise), in numpy."""
        inv_ls, train, train_sq, alpha, _, _ = self.numpy_state()
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or not np.isfinite(x).all():
            raise ValueError(f"GPPredictor: 'x' must be a finite (m, D) array, got shape {x.shape}")
        xs = self.feature_map(x) * inv_ls
        sq = np.einsum("md,md->m", xs, xs)[:, None] + train_sq - 2.0 * (xs @ train.T)
        k = self.outputscale * np.exp(-0.5 * np.maximum(sq, 0.0))
        mean = self.mean + k @ alpha
        geometry = self._geometry(x)
        if geometry is not None:
            mean = mean + geometry
        return mean, k, xs, self.noise_at(geometry)

    def numpy_variance(
        self,
        k: np.ndarray,
        factor: np.ndarray,
        extra: np.ndarray | None = None,
        noise: float | np.ndarray | None = None,
    ) -> np.ndarray:
        """V = s^2 - ||k F||^2 (+ ||k G||^2) (+ noise: `noise`, else the one sigma^2), clamped
        at VARIANCE_FLOOR."""
        v = k @ factor
        var = self.outputscale - np.einsum("mn,mn->m", v, v)
        if extra is not None:
            w = k @ extra
            var = var + np.einsum("mn,mn->m", w, w)
        if self.include_noise:
            var = var + (self.noise if noise is None else noise)
        if var.min() < VARIANCE_FLOOR:
            self.negative_variances += int((var < VARIANCE_FLOOR).sum())
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=3)
            var = np.maximum(var, VARIANCE_FLOOR)
        return var

    def predict_numpy(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`predict` for a small (m, D) float64 numpy batch on the CPU.

        The same formulas in numpy: an OMPL callback evaluates a handful of points, where
        torch's per-op dispatch (~5 us an op) costs more than the arithmetic and numpy's (~1 us)
        does not. tests/test_predictor.py checks it equals `predict`.
        """
        mean, k, _, noise = self.numpy_mean_and_kernel(x)
        *_, chol_inv_t, extra = self.numpy_state()
        return mean, self.numpy_variance(k, chol_inv_t, extra, noise)

    @torch.no_grad()
    def predict(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior mean and variance of d at states x.

        Args:
            x: (..., D) finite states in the predictor's dtype and device.
        Returns:
            mean (...), variance (...) in metres and metres^2; variance is latent + noise when
            include_noise, else latent; clamped at 1e-12 (with a warning) if round-off makes it
            negative.
        Raises:
            TypeError, ValueError: naming the argument, for a wrong type, shape, dtype or
                device, or NaN / infinite values (as the constructors do for theirs).
        """
        check_tensor("x", x, (None,) * max(x.ndim, 1), self.alpha)
        k = self.cross_kernel(self.feature_map(x))  # (..., n)
        mean = self.mean + k @ self.alpha
        geometry = self._geometry(x)
        if geometry is not None:
            mean = mean + geometry
        var = self.outputscale - (k @ self.chol_inv_t).square().sum(-1)
        if self.var_extra is not None:
            var = var + (k @ self.var_extra).square().sum(-1)
        if self.include_noise:
            var = var + self.noise_at(geometry)
        low = var < VARIANCE_FLOOR
        if low.any():
            self.negative_variances += int(low.sum())
            warnings.warn("GP variance below 1e-12 clamped (round-off)", stacklevel=2)
            var = var.clamp_min(VARIANCE_FLOOR)
        return mean, var


def _as_feature_map(value: str | FeatureMap) -> FeatureMap:
    return value if isinstance(value, FeatureMap) else named_feature_map(value)
