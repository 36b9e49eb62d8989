"""The hand-written exact-GP loss against GPyTorch's ExactMarginalLogLikelihood."""

from __future__ import annotations

import gpytorch
import pytest
import torch

from ccgp_torch.gp import freeze
from ccgp_torch.gp.fit import MAX_CHOLESKY, exact_negative_mll, fit_exact_gp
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


def _distances_like(n: int = 200):
    """Positive distances around 1.5 m on [0, 4]^2, as free space looks to a GP."""
    g = torch.Generator().manual_seed(1)
    x = torch.rand(n, 2, generator=g, dtype=torch.float64) * 4
    return x, 1.5 + 0.5 * torch.sin(x).sum(-1)


def test_zero_prior_mean_refuses_states_far_from_the_data(tmp_path):
    """The learned constant mean makes a state 100 m from every datum look safe; a zero mean
    gives it P(d < 0) = 1/2, and the chance constraint refuses it. Saved and reloaded, the zero
    mean model predicts the same, and GPyTorch's own posterior agrees."""
    from ccgp_torch.chance import g_value, threshold
    from ccgp_torch.gp import fit_exact_gp, load_checkpoint, save_checkpoint

    x, y = _distances_like()
    far = torch.tensor([[100.0, 100.0]], dtype=torch.float64)
    c = threshold(0.05)
    g = {}
    for prior in ("constant", "zero"):
        model, _ = fit_exact_gp(x, y, iterations=30, progress=False, prior_mean=prior)
        predictor = freeze(model)
        g[prior] = float(g_value(*predictor.predict(far)))
        if prior == "zero":
            with torch.no_grad(), gpytorch.settings.fast_computations(False, False, False):
                posterior = model.likelihood(model(x[:20] + 0.05))
            mean, var = predictor.predict(x[:20] + 0.05)
            torch.testing.assert_close(mean, posterior.mean, atol=1e-8, rtol=0)
            torch.testing.assert_close(var, posterior.variance, atol=1e-6, rtol=0)
            save_checkpoint(tmp_path / "zero", model, robot="linear")
            loaded, meta = load_checkpoint(tmp_path / "zero")
            assert meta.prior_mean == "zero"
            again = freeze(loaded).predict(x[:20] + 0.05)
            torch.testing.assert_close(again[0], mean, atol=1e-12, rtol=0)
    assert g["constant"] >= c > g["zero"] == 0.0


@pytest.mark.slow
def test_a_low_noise_floor_fits_millimetre_noise_in_any_units():
    """Millimetre residuals (noise variance 1e-6) sit at GPyTorch's default floor of 1e-4; with
    `noise_floor` below it they get their own noise back, in metres and in millimetres alike,
    and a rebuilt model (as a checkpoint loads) keeps the floor."""
    g = torch.Generator().manual_seed(2)
    x = torch.rand(400, 2, generator=g, dtype=torch.float64) * 4
    y = 3e-3 * torch.sin(x).sum(-1) + 1e-3 * torch.randn(400, generator=g, dtype=torch.float64)
    model, _ = fit_exact_gp(x, y, iterations=100, progress=False, ard=False)
    assert float(model.likelihood.noise.detach()) < 1.1e-4  # held near it, 100x the truth
    noises = []
    for scale in (1.0, 1e3):  # metres, millimetres
        floor = 1e-10 * scale**2
        model, _ = fit_exact_gp(
            x, scale * y, iterations=500, progress=False, ard=False, noise_floor=floor
        )
        noise = float(model.likelihood.noise.detach())
        noises.append(noise / scale**2)
        rebuilt, _ = build_exact_gp(x, scale * y, ard=False)
        rebuilt.load_state_dict(model.state_dict())
        assert float(rebuilt.likelihood.noise.detach()) == noise
    for noise in noises:
        assert 0.7e-6 < noise < 1.4e-6
    assert abs(noises[0] / noises[1] - 1) < 0.05
