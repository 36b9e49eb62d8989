"""Dense linear algebra of the GP solves (a Cholesky factor that says clearly when it fails, the
RBF kernel) and the checks and likelihood the predictor and the stages share."""

from __future__ import annotations

import math
import warnings

import torch

from ccgp_torch.errors import DataError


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


def inverse_factor(matrix: torch.Tensor, scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(L, F = L^-T) for matrix = L L^T, so that k^T matrix^-1 k = ||k F||^2 (k a row)."""
    chol = stable_cholesky(matrix, scale)
    eye = torch.eye(len(matrix), dtype=matrix.dtype, device=matrix.device)
    return chol, torch.linalg.solve_triangular(chol, eye, upper=False).T


def check_tensor(
    name: str,
    value: object,
    shape: tuple[int | None, ...],
    like: torch.Tensor | None = None,
) -> torch.Tensor:
    """`value` as checked at the predictor's door: a floating tensor of `shape` (None: any
    size), with `like`'s dtype and device, and finite values; else an error naming `name`."""
    if not isinstance(value, torch.Tensor) or not value.is_floating_point():
        raise TypeError(f"GPPredictor: '{name}' must be a floating torch.Tensor, got {value!r:.80}")
    if value.ndim != len(shape) or any(
        n is not None and n != size for n, size in zip(shape, value.shape, strict=True)
    ):
        want = "(" + ", ".join("*" if n is None else str(n) for n in shape) + ")"
        raise ValueError(f"GPPredictor: '{name}' must have shape {want}, got {tuple(value.shape)}")
    if like is not None and (value.dtype != like.dtype or value.device != like.device):
        raise ValueError(
            f"GPPredictor: '{name}' is {value.dtype} on {value.device}, but the model is "
            f"{like.dtype} on {like.device}; convert it with .to(dtype=..., device=...)"
        )
    if not bool(torch.isfinite(value).all()):
        raise ValueError(f"GPPredictor: '{name}' holds NaN or infinite values")
    return value


def rbf_kernel(a: torch.Tensor, b: torch.Tensor, inv_ls: torch.Tensor, s2: float) -> torch.Tensor:
    """(n, D), (m, D) -> (n, m) s^2 exp(-||(a - b) / l||^2 / 2)."""
    return s2 * torch.exp(-0.5 * torch.cdist(a * inv_ls, b * inv_ls).square())


def gaussian_nll(mean: torch.Tensor, var: torch.Tensor, d: torch.Tensor) -> float:
    """The mean negative log likelihood of distances d under N(mean, var), elementwise."""
    return float((0.5 * torch.log(2 * math.pi * var) + (d - mean).square() / (2 * var)).mean())
