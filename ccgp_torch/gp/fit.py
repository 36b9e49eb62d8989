"""Fit GP hyperparameters: the exact marginal likelihood (exact GP), Titsias' collapsed bound
(SGPR) or the minibatch ELBO (SVGP), each in one plain optimiser loop (Adam, or L-BFGS for the
full-batch objectives)."""

from __future__ import annotations

import math
from collections.abc import Callable

import gpytorch
import torch
from linear_operator.utils.errors import NotPSDError
from tqdm.auto import tqdm

from ccgp_torch.config import TrainConfig, default
from ccgp_torch.errors import ConfigError, DataError
from ccgp_torch.gp.linalg import stable_cholesky
from ccgp_torch.gp.models import (
    ExactGPModel,
    GPModel,
    SGPRModel,
    SVGPModel,
    build_exact_gp,
    build_sgpr,
    build_svgp,
    prior_mean_of,
)

# Exact GPs here are small enough for a Cholesky; above GPyTorch's default of 800 points it
# would switch to CG/Lanczos approximations, which neither the fit nor the predictor wants.
MAX_CHOLESKY = 100_000
# The fits' defaults are TrainConfig's (the noise floor: GPyTorch's, in the targets' units).
ITERATIONS = default(TrainConfig, "iterations")
LEARNING_RATE = default(TrainConfig, "learning_rate")
NOISE_FLOOR = default(TrainConfig, "noise_floor")


def _initialize(model: GPModel, train_y: torch.Tensor, noise_floor: float) -> None:
    """Start from the data's scale (lengthscale 1, outputscale var(y), noise var(y) / 100,
    mean mean(y); with a zero mean, outputscale mean(y^2)), so that the fit does not depend on
    units, with the noise bounded below by `noise_floor` (in y's units squared; GPyTorch's
    default 1e-4 holds an arm's millimetre residuals at a 1 cm sd: train's `noise_floor`).
    Residuals of the geometric mean are mostly the noise itself: they start with half their
    second moment in the noise and half in the kernel (from var / 100, Adam ends in a
    short-lengthscale optimum that interpolates the noise: held-out NLL 0.87 against 0.32)."""
    var = float(train_y.var()) if len(train_y) > 1 else 1.0
    kind = prior_mean_of(model)
    if kind == "constant":
        model.mean_module.constant.data.fill_(float(train_y.mean()))
    else:  # a zero mean: the kernel must carry the data's offset too
        var += float(train_y.mean()) ** 2
    noise = var / 2 if kind == "geometric" else var / 100
    model.rbf.outputscale = max(var - noise, 1e-6)
    model.rbf.base_kernel.lengthscale = 1.0
    # The bound is a buffer of the constraint: it goes into the checkpoint's state_dict.
    bound = gpytorch.constraints.GreaterThan(noise_floor)
    model.likelihood.noise_covar.register_constraint("raw_noise", bound)
    model.likelihood.noise = max(noise, 2 * noise_floor)
    if isinstance(model, ExactGPModel) and model.noise_model is not None:  # the same start
        model.noise_model.log_variance.data.fill_(math.log(max(noise - noise_floor, noise_floor)))


def _optimise(
    parameters: list[torch.nn.Parameter],
    loss_fn: Callable[[int], torch.Tensor],
    iterations: int,
    learning_rate: float,
    optimizer: str,
    desc: str,
    progress: bool,
) -> list[float]:
    """Minimise loss_fn(step) with Adam (`iterations` steps) or L-BFGS (`iterations` at most)."""
    losses: list[float] = []
    bar = tqdm(total=iterations, desc=desc, leave=False, disable=None if progress else True)
    opt: torch.optim.Optimizer

    def closure() -> torch.Tensor:
        opt.zero_grad()
        try:
            loss = loss_fn(len(losses))
        except NotPSDError as exc:
            raise DataError(
                f"the kernel matrix is not positive definite even with jitter ({exc}); remove "
                "duplicate states, collect more data, or raise the noise floor"
            ) from None
        loss.backward()
        losses.append(loss.item())
        bar.update()
        bar.set_postfix(loss=f"{losses[-1]:.4f}")
        return loss

    with gpytorch.settings.max_cholesky_size(MAX_CHOLESKY):
        if optimizer == "lbfgs":
            opt = torch.optim.LBFGS(
                parameters, lr=learning_rate, max_iter=iterations, line_search_fn="strong_wolfe"
            )
            opt.step(closure)
        else:
            opt = torch.optim.Adam(parameters, lr=learning_rate)
            for _ in range(iterations):
                opt.step(closure)
    bar.close()
    return losses


def fit_exact_gp(
    train_x: torch.Tensor,
    train_y: torch.Tensor,
    iterations: int = ITERATIONS,
    learning_rate: float = LEARNING_RATE,
    progress: bool = True,
    optimizer: str = "adam",
    ard: bool = True,
    prior_mean: str = "constant",
    noise_floor: float = NOISE_FLOOR,
    geometry: torch.Tensor | None = None,
    noise_knots: tuple[float, ...] | None = None,
) -> tuple[ExactGPModel, list[float]]:
    """Fit ScaleKernel(RBF) + Gaussian noise to (train_x (n, D), train_y (n,)); `ard`: one
    lengthscale per input; `prior_mean`: "constant" (learned) or "zero"; `noise_floor`: the
    noise variance's lower bound. With `noise_knots` and `geometry` ((n,) the states' d_geom)
    the noise follows d_geom (gp/noise.py), its log-variances fitted with the rest.

    Returns:
        The model in eval mode and the negative marginal log likelihood per iteration.
    """
    model, _ = build_exact_gp(train_x, train_y, ard, prior_mean)
    if noise_knots is not None:
        if geometry is None:
            raise ValueError("a geometric noise needs the training states' d_geom (geometry)")
        model.attach_geometric_noise(noise_knots, noise_floor, geometry)

    def loss(_: int) -> torch.Tensor:
        return exact_negative_mll(model, train_x, train_y)

    _initialize(model, train_y, noise_floor)
    losses = _fit_full_batch(
        model, loss, iterations, learning_rate, optimizer, "train exact GP", progress
    )
    return model, losses


class _GaussianNLL(torch.autograd.Function):
    """-log N(r | 0, K) / n, with the gradient dL/dK = (K^-1 - a a^T) / (2 n), a = K^-1 r.

    Written by hand because the exact fit is a speed target (n = 2000 under 10 s on 2 cores):
    GPyTorch's Cholesky path spends 0.33 s on the backward pass at n = 2000, this one 0.14 s
    (one cholesky_inverse). tests/test_fit.py checks value and gradients against GPyTorch's
    ExactMarginalLogLikelihood.
    """

    @staticmethod
    def forward(ctx, kernel: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
        chol = stable_cholesky(kernel, float(kernel.diagonal().mean()))
        alpha = torch.cholesky_solve(residual[:, None], chol)[:, 0]
        ctx.save_for_backward(chol, alpha)
        n = len(residual)
        log_det = 2.0 * torch.log(torch.diagonal(chol)).sum()
        return 0.5 * (residual @ alpha + log_det + n * math.log(2 * math.pi)) / n

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        chol, alpha = ctx.saved_tensors
        n = len(alpha)
        grad_kernel = 0.5 * (torch.cholesky_inverse(chol) - torch.outer(alpha, alpha)) / n
        return grad * grad_kernel, grad * alpha / n


def exact_negative_mll(model: ExactGPModel, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """The exact GP's negative log marginal likelihood per pair (GPyTorch's loss, faster), of
    K + diag(each training pair's noise variance: sigma^2, or sigma^2(d_geom))."""
    kernel = model.covar_module(x).to_dense() + torch.diag(model.train_noise())
    return _GaussianNLL.apply(kernel, y - model.mean_module(x))


def _fit_full_batch(
    model: ExactGPModel | SGPRModel,
    loss: Callable[[int], torch.Tensor],
    iterations: int,
    learning_rate: float,
    optimizer: str,
    desc: str,
    progress: bool,
) -> list[float]:
    """Minimise a full-batch `loss` of an ExactGP-style model (from _initialize's start);
    leaves the model in eval."""
    model.train()
    losses = _optimise(
        list(model.parameters()), loss, iterations, learning_rate, optimizer, desc, progress
    )
    model.eval()
    return losses


def initial_inducing_points(train_x: torch.Tensor, count: int, seed: int) -> torch.Tensor:
    """`count` distinct training states drawn without replacement (the inducing points' start)."""
    if count > len(train_x):
        raise ConfigError(
            f"field 'inducing_points': {count} inducing points but only {len(train_x)} training "
            "pairs; lower inducing_points or collect more"
        )
    perm = torch.randperm(len(train_x), generator=torch.Generator().manual_seed(seed))
    return train_x[perm[:count].to(train_x.device)].clone()


def fit_sgpr(
    train_x: torch.Tensor,
    train_y: torch.Tensor,
    inducing_points: int = 100,
    iterations: int = ITERATIONS,
    learning_rate: float = LEARNING_RATE,
    seed: int = 0,
    progress: bool = True,
    optimizer: str = "adam",
    ard: bool = True,
    prior_mean: str = "constant",
    noise_floor: float = NOISE_FLOOR,
) -> tuple[SGPRModel, list[float]]:
    """Fit SGPR hyperparameters and inducing points on Titsias' collapsed bound (full batch)."""
    start = initial_inducing_points(train_x, inducing_points, seed)
    model = build_sgpr(train_x, train_y, start, ard, prior_mean)
    # The collapsed bound: GPyTorch adds it to the exact MLL as the inducing kernel's loss term.
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(model.likelihood, model)

    def loss(_: int) -> torch.Tensor:
        return -mll(model(train_x), train_y)

    _initialize(model, train_y, noise_floor)
    losses = _fit_full_batch(
        model, loss, iterations, learning_rate, optimizer, "train SGPR", progress
    )
    return model, losses


def _start_variational(model: SVGPModel, generator: torch.Generator) -> None:
    """Start q(u) as GPyTorch does on the model's first call (the whitened prior's mean plus
    N(0, 1e-3^2) noise, its Cholesky factor I), drawing from `generator` instead of torch's
    default generator, so that the fit depends on its seed alone."""
    strategy = model.variational_strategy
    q = strategy._variational_distribution
    mean = q.variational_mean
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype).to(mean.device)
    mean.data.copy_(q.mean_init_std * noise)
    q.chol_variational_covar.data.copy_(torch.eye(len(mean), dtype=mean.dtype, device=mean.device))
    strategy.variational_params_initialized.fill_(1)


def fit_svgp(
    train_x: torch.Tensor,
    train_y: torch.Tensor,
    inducing_points: int = 256,
    iterations: int = 2000,
    learning_rate: float = 0.01,
    batch_size: int = 1024,
    seed: int = 0,
    progress: bool = True,
    ard: bool = True,
    prior_mean: str = "constant",
    noise_floor: float = NOISE_FLOOR,
) -> tuple[SVGPModel, list[float]]:
    """Fit an SVGP on the ELBO with minibatches of `batch_size` pairs (Adam, `iterations` steps).

    Minibatches and the start of q(u) are drawn from generators seeded by `seed`, so the fit
    is reproducible.
    """
    model = build_svgp(initial_inducing_points(train_x, inducing_points, seed), ard, prior_mean)
    _initialize(model, train_y, noise_floor)
    _start_variational(model, torch.Generator().manual_seed(seed))
    model.train()
    elbo = gpytorch.mlls.VariationalELBO(model.likelihood, model, num_data=len(train_y))
    generator = torch.Generator().manual_seed(seed)
    size = min(batch_size, len(train_y))

    def loss(_: int) -> torch.Tensor:
        batch = torch.randint(len(train_y), (size,), generator=generator).to(train_x.device)
        return -elbo(model(train_x[batch]), train_y[batch])

    losses = _optimise(
        list(model.parameters()), loss, iterations, learning_rate, "adam", "train SVGP", progress
    )
    model.eval()
    return model, losses
