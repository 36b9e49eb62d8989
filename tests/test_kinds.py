"""The GP kinds' registry and the predictor's checks at the door, over dtypes and devices."""

from __future__ import annotations

import typing

import numpy as np
import pytest
import torch

from ccgp_torch.config import TrainConfig
from ccgp_torch.gp import KINDS, GPPredictor, fit_exact_gp, freeze, kind_of
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.validators import DenseValidator
from tests.helpers import brute_min_g, random_edges

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def test_the_registry_names_every_kind_the_train_config_accepts():
    assert set(typing.get_args(TrainConfig.model_fields["model"].annotation)) == set(KINDS)


@pytest.fixture(scope="module")
def exact_gp():
    g = torch.Generator().manual_seed(0)
    x = 6 * torch.rand(200, 2, generator=g, dtype=torch.float64)
    y = (x - 3).norm(dim=-1) - 1.0 + 0.05 * torch.randn(200, generator=g, dtype=torch.float64)
    model, _ = fit_exact_gp(x, y, iterations=40, learning_rate=0.1, progress=False)
    assert kind_of(model) is KINDS["exact"]
    return model


def _predictor(model, dtype, device) -> GPPredictor:
    lengthscale, s2, noise, mean = (
        model.rbf.base_kernel.lengthscale.detach(),
        float(model.rbf.outputscale.detach()),
        float(model.likelihood.noise.detach()),
        float(model.mean_module.constant.detach()),
    )
    kw = {"dtype": dtype, "device": device}
    x, y = model.train_inputs[0].to(**kw), model.train_targets.to(**kw)
    return GPPredictor.exact(x, y, lengthscale.to(**kw), s2, noise, mean)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_predictor_and_validators_in_each_dtype(exact_gp, dtype, device):
    """float32 (and CUDA) predictions agree with float64 on the CPU within the dtype's
    precision, and the validators decide clear edges the same way."""
    reference = freeze(exact_gp)
    predictor = _predictor(exact_gp, dtype, device)
    q = 6 * torch.rand(500, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    mean, var = predictor.predict(q.to(dtype=dtype, device=device))
    want_mean, want_var = reference.predict(q)
    tol = 1e-9 if dtype == torch.float64 else 2e-3
    assert mean.dtype == dtype and mean.device.type == device
    np.testing.assert_allclose(mean.double().cpu(), want_mean, atol=tol, rtol=tol)
    np.testing.assert_allclose(var.double().cpu(), want_var, atol=tol, rtol=tol)
    a, b = random_edges(80, seed=2)
    truth = brute_min_g(reference, a, b, count=1001)
    for kind in (CertifiedValidator, DenseValidator):
        validator = kind(predictor, delta=0.05)
        verdict = validator.check_edges(a, b)
        clear = np.abs(truth - validator.c) > 0.05
        assert clear.sum() > 40
        np.testing.assert_array_equal(verdict[clear], (truth >= validator.c)[clear])


def test_predictor_refuses_bad_inputs_naming_the_argument(exact_gp):
    predictor = freeze(exact_gp)
    x = torch.zeros(3, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match="'x' holds NaN"):
        predictor.predict(torch.full((3, 2), float("nan"), dtype=torch.float64))
    with pytest.raises(ValueError, match="'x' is torch.float32"):
        predictor.predict(x.float())
    with pytest.raises(ValueError, match="'x' gives 3 inputs"):
        predictor.predict(torch.zeros(3, 3, dtype=torch.float64))
    with pytest.raises(TypeError, match="'x' must be a floating torch.Tensor"):
        predictor.predict(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="'x' must be a finite"):
        predictor.predict_numpy(np.array([[np.inf, 0.0]]))
    train_x = exact_gp.train_inputs[0]
    with pytest.raises(ValueError, match="'train_y' must have shape"):
        GPPredictor.exact(train_x, train_x[:, 0][:-1], torch.ones(2), 1.0, 0.1, 0.0)
    with pytest.raises(ValueError, match="'train_y' holds NaN"):
        GPPredictor.exact(
            train_x,
            torch.full((len(train_x),), float("nan"), dtype=torch.float64),
            torch.ones(2),
            1.0,
            0.1,
            0.0,
        )
