"""Fit GP hyperparameters by maximising the exact marginal likelihood (one plain Adam loop)."""

from __future__ import annotations

import gpytorch
import torch
from linear_operator.utils.errors import NotPSDError
from tqdm.auto import tqdm

from ccgp_torch.errors import DataError
from ccgp_torch.gp.models import ExactGPModel, build_exact_gp

# Exact GPs here are small enough for a Cholesky; above GPyTorch's default of 800 points it
# would switch to CG/Lanczos approximations, which neither the fit nor the predictor wants.
MAX_CHOLESKY = 100_000


def fit_exact_gp(
    train_x: torch.Tensor,
    train_y: torch.Tensor,
    iterations: int = 150,
    learning_rate: float = 0.05,
    progress: bool = True,
) -> tuple[ExactGPModel, list[float]]:
    """Fit ScaleKernel(RBF) + Gaussian noise to (train_x, train_y).

    Hyperparameters start from the data's scale (lengthscale 1, outputscale var(y),
    noise var(y) / 100, mean mean(y)) so that the fit does not depend on units.

    Args:
        train_x: (n, D); train_y: (n,), both in the dtype and on the device to train in.
    Returns:
        The model in eval mode and the negative marginal log likelihood per iteration.
    """
    model, likelihood = build_exact_gp(train_x, train_y)
    var = float(train_y.var()) if len(train_y) > 1 else 1.0
    model.initialize(
        **{
            "mean_module.constant": float(train_y.mean()),
            "covar_module.outputscale": max(var, 1e-6),
            "covar_module.base_kernel.lengthscale": 1.0,
            "likelihood.noise": max(var / 100, 2e-4),
        }
    )
    model.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, model)
    optimizer = torch.optim.Adam(model.parameters(), lr=learning_rate)
    losses: list[float] = []
    bar = tqdm(range(iterations), desc="train GP", leave=False, disable=None if progress else True)
    with gpytorch.settings.max_cholesky_size(MAX_CHOLESKY):
        for _ in bar:
            optimizer.zero_grad()
            try:
                loss = -mll(model(train_x), train_y)
            except NotPSDError as exc:
                raise DataError(
                    f"the kernel matrix of {len(train_y)} training points is not positive "
                    f"definite even with jitter ({exc}); remove duplicate states, collect more "
                    "data, or raise the noise floor"
                ) from None
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
            bar.set_postfix(loss=f"{losses[-1]:.4f}")
    model.eval()
    return model, losses
