"""The frozen predictor against GPyTorch's own predictions, and the checkpoint round trip."""

from __future__ import annotations

import gpytorch
import numpy as np
import pytest
import torch

from ccgp_torch.errors import DataError
from ccgp_torch.gp import GPPredictor, fit_exact_gp, freeze, load_checkpoint, save_checkpoint
from ccgp_torch.gp.variance_bounds import VarianceBounds


@pytest.fixture(scope="module")
def model():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(300, 2, generator=g, dtype=torch.float64) * 6
    y = (
        torch.sin(x[:, 0])
        + 0.5 * x[:, 1]
        + 0.05 * torch.randn(300, generator=g, dtype=torch.float64)
    )
    fitted, losses = fit_exact_gp(x, y, iterations=30, learning_rate=0.1, progress=False)
    assert losses[-1] < losses[0]
    return fitted


@pytest.mark.parametrize("include_noise", [True, False])
def test_predictor_matches_gpytorch(model, include_noise):
    x = torch.rand(7, 11, 2, dtype=torch.float64) * 7 - 0.5  # batched, some points outside data
    mean, var = freeze(model, include_noise).predict(x)
    flat = x.reshape(-1, 2)
    with torch.no_grad(), gpytorch.settings.max_cholesky_size(10_000):
        latent = model(flat)
        dist = model.likelihood(latent) if include_noise else latent
    assert mean.shape == var.shape == (7, 11)
    torch.testing.assert_close(mean.reshape(-1), dist.mean, rtol=0, atol=1e-8)
    torch.testing.assert_close(var.reshape(-1), dist.variance, rtol=0, atol=1e-8)


def test_numpy_path_equals_torch_path(model):
    predictor = freeze(model)
    x = torch.rand(9, 2, dtype=torch.float64) * 6
    mean, var = predictor.predict(x)
    mean_np, var_np = predictor.predict_numpy(x.numpy())
    torch.testing.assert_close(torch.as_tensor(mean_np), mean, rtol=0, atol=1e-12)
    torch.testing.assert_close(torch.as_tensor(var_np), var, rtol=0, atol=1e-12)


@pytest.mark.parametrize("include_noise", [True, False])
@pytest.mark.parametrize("bound", ["subsets", "directions", "directions of an SGPR"])
def test_the_variance_bounds_bound_the_exact_variance(model, include_noise, bound, monkeypatch):
    """Each variance bound is >= the exact variance everywhere (in the data, between, far
    from it) and equals it when it keeps everything (every pair, every direction); the mean
    is the exact mean."""
    import ccgp_torch.gp.variance_bounds as bounds_module

    kind = bound.split()[0]
    monkeypatch.setattr(VarianceBounds, "kind", property(lambda self: kind))
    setting = "VARIANCE_BOUND_RANK" if kind == "subsets" else "VARIANCE_BOUND_DIRECTIONS"
    x = np.random.default_rng(3).uniform(-2, 8, (400, 2))
    for size, equal in ((16, False), (300, True)):
        monkeypatch.setattr(bounds_module, setting, size)
        predictor = freeze(model, include_noise, inducing=100 if "SGPR" in bound else None)
        mean, var = predictor.predict_numpy(x)
        bound_mean, bound, exact = predictor.bounds.predict_numpy(x)
        np.testing.assert_allclose(bound_mean, mean, rtol=0, atol=1e-12)
        np.testing.assert_allclose(exact(np.arange(len(x))), var, rtol=0, atol=1e-9)
        assert np.all(bound >= var - 1e-9)
        if equal:
            np.testing.assert_allclose(bound, var, rtol=0, atol=1e-9)
        else:
            assert np.median(bound - var) > 1e-4  # a bound, not the variance itself


def test_checkpoint_round_trip_predicts_identically(model, tmp_path):
    save_checkpoint(tmp_path / "ckpt", model, robot="linear", world_hash="w")
    loaded, meta = load_checkpoint(tmp_path / "ckpt")
    assert meta.model == "exact" and meta.input_dim == 2 and meta.world_hash == "w"
    x = torch.rand(50, 2, dtype=torch.float64) * 6
    a = freeze(model).predict(x)
    b = freeze(loaded).predict(x)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not any(p.suffix in {".pt", ".pkl", ".pth"} for p in (tmp_path / "ckpt").iterdir())


def test_indefinite_kernel_gets_jitter_then_a_clear_error():
    x = torch.zeros(5, 2, dtype=torch.float64)  # five identical states
    y = torch.ones(5, dtype=torch.float64)
    with pytest.warns(UserWarning, match="jitter"):
        p = GPPredictor.exact(x, y, torch.ones(2), 1.0, 0.0, 0.0)  # singular: rescued by jitter
    assert torch.isfinite(p.predict(torch.zeros(1, 2, dtype=torch.float64))[0]).all()
    with pytest.raises(DataError, match="not positive definite"), pytest.warns(UserWarning):
        GPPredictor.exact(x, y, torch.ones(2), 1.0, -0.5, 0.0)  # negative noise: hopeless


def test_certificate_metric_is_the_kernel_metric(model):
    predictor = freeze(model)
    cert = predictor.certificate()
    x, y = torch.rand(50, 2, dtype=torch.float64) * 6, torch.rand(50, 2, dtype=torch.float64) * 6
    k = model.covar_module
    with torch.no_grad():
        kxy = k(x, y, diag=True)
        d_k = torch.sqrt(k(x, x, diag=True) + k(y, y, diag=True) - 2 * kxy)  # from GPyTorch
    r = ((x - y) * torch.as_tensor(cert.inv_lengthscale)).norm(dim=-1).numpy()
    np.testing.assert_allclose(cert.kernel_distance(r), d_k.numpy(), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cert.scaled_radius(cert.kernel_distance(r)), r, rtol=1e-6)
    assert np.isinf(cert.scaled_radius(np.array([2.0 * np.sqrt(cert.outputscale)])))[0]
