"""The hand-written exact-GP loss against GPyTorch's ExactMarginalLogLikelihood."""

from __future__ import annotations

import gpytorch
import torch

from ccgp_torch.gp.fit import MAX_CHOLESKY, exact_negative_mll
from ccgp_torch.gp.models import build_exact_gp


def test_exact_loss_and_gradients_equal_gpytorch():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(300, 3, generator=g, dtype=torch.float64) * 4
    y = torch.sin(x).sum(-1) + 0.1 * torch.randn(300, generator=g, dtype=torch.float64)
    model, likelihood = build_exact_gp(x, y)
    model.covar_module.base_kernel.lengthscale = torch.tensor([0.7, 1.3, 2.0])
    model.covar_module.outputscale = 1.7
    likelihood.noise = 0.02
    model.mean_module.constant.data.fill_(0.3)
    model.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(likelihood, model)
    with gpytorch.settings.max_cholesky_size(MAX_CHOLESKY):
        want = -mll(model(x), y)
    want_grads = torch.autograd.grad(want, list(model.parameters()))
    got = exact_negative_mll(model, x, y)
    got_grads = torch.autograd.grad(got, list(model.parameters()))
    torch.testing.assert_close(got, want, atol=1e-10, rtol=0)
    for a, b in zip(got_grads, want_grads, strict=True):
        torch.testing.assert_close(a, b, atol=1e-9, rtol=1e-9)
