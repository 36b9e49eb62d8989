"""Dense linear algebra of the GP solves: a Cholesky factor that says clearly when it fails."""

from __future__ import annotations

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
