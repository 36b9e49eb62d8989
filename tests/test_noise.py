"""The geometric noise (gp/noise.py): its interpolation and Lipschitz bound against brute force,
its likelihood and posterior against GPyTorch's FixedNoiseGaussianLikelihood, the variance
bounds, the checkpoint round trip, the fit recovering a known noise, and the certified
validator on a model whose noise changes steeply near obstacles."""

from __future__ import annotations

import copy

import gpytorch
import numpy as np
import pytest
import torch

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, WorldConfig, load_config
from ccgp_torch.errors import ConfigError
from ccgp_torch.gp import fit_exact_gp, freeze, load_checkpoint, save_checkpoint
from ccgp_torch.gp.checkpoint import read_calibration
from ccgp_torch.gp.fit import exact_negative_mll
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.loading import load_predictor
from ccgp_torch.gp.noise import GeometricNoise, hat_basis
from ccgp_torch.info import describe
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.stages import run_collect, run_train
from ccgp_torch.worlds import World
from tests.helpers import (
    REPO,
    assert_certified_sound,
    brute_min_g,
    linear_robot,
    random_edges,
    write_yaml,
)
from tests.test_geometric import BOXES

KNOTS = (0.0, 0.25, 0.5, 1.0, 2.0)


def steep_noise() -> GeometricNoise:
    noise = GeometricNoise(KNOTS, 1e-4)
    noise.log_variance.data = torch.tensor([0.36, 0.16, 0.04, 0.02, 0.01]).double().log()
    return noise


def test_hat_basis_interpolates_linearly_and_clamps():
    knots = torch.tensor(KNOTS, dtype=torch.float64)
    g = torch.linspace(-1, 3, 401, dtype=torch.float64)
    basis = hat_basis(g, knots)
    torch.testing.assert_close(basis.sum(-1), torch.ones_like(g))
    values = torch.tensor([3.0, -1.0, 2.0, 0.5, 4.0], dtype=torch.float64)
    expected = np.interp(g.numpy(), knots.numpy(), values.numpy())  # clamps at the ends too
    np.testing.assert_allclose((basis @ values).numpy(), expected, atol=1e-12)
    np.testing.assert_allclose(hat_basis(g.numpy(), knots.numpy()), basis.numpy(), atol=1e-15)


def test_noise_lipschitz_bounds_sigma_and_is_attained():
    noise = steep_noise()
    g = np.linspace(-0.5, 2.5, 30_001)
    sigma = np.sqrt(noise.numpy(g))
    np.testing.assert_allclose(sigma**2, noise(torch.as_tensor(g)).detach().numpy(), rtol=1e-12)
    slope = np.abs(np.diff(sigma)) / np.diff(g)
    assert slope.max() <= noise.lipschitz * (1 + 1e-9)
    assert slope.max() >= 0.95 * noise.lipschitz
    assert noise.smallest == pytest.approx(sigma.min() ** 2, rel=1e-9)


@pytest.fixture(scope="module")
def hetero():
    """A disc model in BOXES fitted with a geometric noise, then given a steep one."""
    world = World.from_config(WorldConfig.model_validate(BOXES))
    geometric = GeometricMean(PlanarRobot(), world)
    x, d = collect_pairs(linear_robot(), world, 300, 0, "true", 1.0, 0.5, 40)
    g = geometric(x)
    model, _ = fit_exact_gp(
        x, d - g, 30, 0.1, progress=False, prior_mean="geometric", geometry=g, noise_knots=KNOTS
    )
    return model, world, geometric, x, d


def test_likelihood_and_posterior_match_gpytorch_fixed_noise(hetero):
    model, _, geometric, x, d = hetero
    y = d - geometric(x)
    fixed = gpytorch.likelihoods.FixedNoiseGaussianLikelihood(model.train_noise().detach())
    twin = gpytorch.models.ExactGP(x, y, fixed)
    twin.mean_module, twin.covar_module = model.mean_module, model.covar_module
    twin.forward = lambda z: gpytorch.distributions.MultivariateNormal(
        twin.mean_module(z), twin.covar_module(z)
    )
    twin.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(fixed, twin)
    with torch.no_grad():
        torch.testing.assert_close(exact_negative_mll(model, x, y), -mll(twin(x), y))
    twin.eval()
    predictor = freeze(model, geometric=geometric)
    z = torch.rand(50, 2, dtype=torch.float64) * 6
    with torch.no_grad(), gpytorch.settings.fast_pred_var(False):
        latent = twin(z)
    mean, var = predictor.predict(z)
    g = geometric(z)
    torch.testing.assert_close(mean, latent.mean + g)
    torch.testing.assert_close(var, latent.variance + model.noise_model(g).detach())
    np.testing.assert_allclose(predictor.predict_numpy(z.numpy())[1], var.numpy(), rtol=1e-10)


def test_variance_bounds_hold_with_each_pairs_noise(hetero, monkeypatch):
    model, _, geometric, *_ = hetero
    monkeypatch.setattr("ccgp_torch.gp.variance_bounds.VARIANCE_BOUND_SUBSETS_ABOVE", 100)
    monkeypatch.setattr("ccgp_torch.gp.variance_bounds.VARIANCE_BOUND_RANK", 40)
    predictor = freeze(model, geometric=geometric)
    assert predictor.bounds.kind == "subsets"
    z = np.random.default_rng(0).uniform(0, 6, (400, 2))
    _, exact = predictor.predict_numpy(z)
    _, upper, exact_at = predictor.bounds.predict_numpy(z)
    assert bool(np.all(upper >= exact - 1e-12)) and bool(np.any(upper > exact + 1e-6))
    np.testing.assert_allclose(exact_at(np.arange(10)), exact[:10], rtol=1e-10)


def test_checkpoint_keeps_the_noise(hetero, tmp_path):
    model, _, geometric, *_ = hetero
    save_checkpoint(tmp_path, model, robot="linear", prior_mean="geometric")
    loaded, meta = load_checkpoint(tmp_path)
    assert meta.hyperparameters.noise_knots == list(KNOTS)
    z = torch.rand(20, 2, dtype=torch.float64) * 6
    before = freeze(model, geometric=geometric).predict(z)
    after = freeze(loaded, geometric=geometric).predict(z)
    torch.testing.assert_close(before, after)
    with pytest.raises(ConfigError, match="geometric noise plans exact"):
        freeze(loaded, geometric=geometric, inducing=20)


def test_fit_recovers_a_noise_that_follows_the_clearance():
    """Residuals of sd 0.3 m at contact falling to 0.05 m at 1 m and beyond: the fitted sigma at
    the knots is within 20 % of the truth."""
    rng = np.random.default_rng(3)
    g = torch.as_tensor(rng.uniform(0, 2, 1500))
    sd = torch.as_tensor(np.interp(g.numpy(), [0, 1], [0.3, 0.05]))
    y = sd * torch.as_tensor(rng.standard_normal(1500))
    x = torch.as_tensor(rng.uniform(0, 10, (1500, 2)))  # the kernel finds nothing to explain
    model, _ = fit_exact_gp(
        x, y, 60, 0.1, progress=False, prior_mean="geometric", geometry=g, noise_knots=KNOTS
    )
    fitted = np.sqrt(model.noise_model.at_knots())
    truth = np.interp(KNOTS, [0, 1], [0.3, 0.05])
    np.testing.assert_allclose(fitted, truth, rtol=0.2)


def test_geometric_noise_needs_the_exact_gp_of_residuals():
    with pytest.raises(ValueError, match="needs model 'exact' and prior_mean 'geometric'"):
        TrainConfig(world="w.yaml", noise="geometric", model="sgpr")
    with pytest.raises(ValueError, match="increasing"):
        TrainConfig(world="w.yaml", noise="geometric", noise_knots=[0.0, 0.5, 0.5])


def test_h_moves_within_the_certified_bound_and_needs_the_noise_term(hetero):
    """|h(a) - h(b)| <= L d_k(r) + gain |a - b| (the disc's d_geom moves at most |a - b|) on
    random short motions of a model whose kernel is nearly flat, so that the steep noise is
    most of h's change: the bound holds, and without the noise's gain it fails."""
    model, geometric = copy.deepcopy(hetero[0]), hetero[2]
    model.noise_model.load_state_dict(steep_noise().state_dict())
    model.rbf.outputscale, model.rbf.base_kernel.lengthscale = 1e-4, 3.0
    predictor = freeze(model, geometric=geometric)
    validator = CertifiedValidator(predictor, delta=0.02)
    cert = validator.certificate
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 6, (20_000, 2))
    b = a + rng.normal(0, 0.05, a.shape)

    def h(x: np.ndarray) -> np.ndarray:  # exact (the validator's own h may use a bound)
        mean, var = predictor.predict_numpy(x)
        return mean - np.sqrt(2.0) * validator.c * np.sqrt(var)

    change = np.abs(h(a) - h(b))
    kernel_part = validator.lipschitz * cert.kernel_distance(cert.scaled_length(b - a))
    step = np.linalg.norm(b - a, axis=-1)
    assert bool(np.all(change <= kernel_part + validator.geometric_gain * step + 1e-12))
    assert bool(np.any(change > kernel_part + step))


@pytest.fixture(scope="module")
def steep(hetero):
    """The hetero model with the steep noise, random edges, and g's minimum along each (brute
    force: the exact posterior's, whichever variance bound a validator uses)."""
    model, geometric = copy.deepcopy(hetero[0]), hetero[2]
    model.noise_model.load_state_dict(steep_noise().state_dict())
    a, b = random_edges(300, seed=4)
    return model, geometric, a, b, brute_min_g(freeze(model, geometric=geometric), a, b, 4001)


@pytest.mark.parametrize("bound", ["directions", "subsets"])
def test_certified_with_a_steep_noise_never_accepts_a_bad_edge(steep, bound, monkeypatch):
    """Compiled and numpy walks alike, through either variance bound: no false accept against
    brute force, and the same verdicts, points and exact variances."""
    if bound == "subsets":  # 40-pair subsets of the 300
        monkeypatch.setattr("ccgp_torch.gp.variance_bounds.VARIANCE_BOUND_SUBSETS_ABOVE", 100)
        monkeypatch.setattr("ccgp_torch.gp.variance_bounds.VARIANCE_BOUND_RANK", 40)
    model, geometric, a, b, truth = steep
    predictor = freeze(model, geometric=geometric)
    assert predictor.bounds.kind == bound
    for delta in (0.02, 0.2):
        compiled = CertifiedValidator(predictor, delta=delta)
        reference = CertifiedValidator(predictor, delta=delta, compiled=False)
        assert compiled.walk is not None and compiled.geometric_gain > 1.2
        verdict = assert_certified_sound(compiled, a, b, count=4001, truth=truth)
        np.testing.assert_array_equal(
            verdict, assert_certified_sound(reference, a, b, count=4001, truth=truth)
        )
        assert compiled.stats.evaluations == reference.stats.evaluations
        assert 0 < compiled.stats.exact_variances == reference.stats.exact_variances
        states = np.random.default_rng(1).uniform(0, 6, (500, 2))
        h, truth_h = compiled.h(states), reference.h(states)
        np.testing.assert_array_equal(h >= 0, truth_h >= 0)  # below 0 only the sign is h's
        np.testing.assert_allclose(h[h >= 0], truth_h[h >= 0], atol=1e-10)


def test_train_with_a_geometric_noise_calibrates_with_it(tmp_path):
    """collect -> train (noise geometric) -> load: the checkpoint's cached calibration noise is
    the noise at the held-out pairs, the loaded predictor is the fitted one, info shows it."""
    world = write_yaml(tmp_path / "world.yaml", {"format_version": 1, **BOXES})
    collect = load_config(
        CollectConfig,
        REPO / "configs" / "collect" / "linear.yaml",
        [f"world={world}", "samples=400"],
    )
    run_collect(collect, tmp_path / "data")
    train = load_config(
        TrainConfig,
        REPO / "configs" / "train" / "exact_rbf.yaml",
        [f"world={world}", "noise=geometric", "iterations=10", "train_rows=200"],
    )
    run_train(train, tmp_path / "data", tmp_path / "model")
    model, meta = load_checkpoint(tmp_path / "model")
    calibration = read_calibration(tmp_path / "model")
    loaded = World.from_config(WorldConfig.model_validate(BOXES))
    geometric = GeometricMean(PlanarRobot(), loaded)
    expected = model.noise_model(geometric(calibration.inputs)).detach()
    torch.testing.assert_close(calibration.noise, expected)
    plan = load_config(PlanConfig, REPO / "configs" / "plan" / "ccgp_rrt.yaml", [f"world={world}"])
    predictor = load_predictor(tmp_path / "model", plan, loaded, linear_robot())
    direct = freeze(model, geometric=geometric)
    direct.calibrate(calibration.inputs, calibration.targets)  # the noise recomputed here
    assert predictor.threshold(0.05) == pytest.approx(direct.threshold(0.05), rel=1e-12)
    assert "geometric noise sd" in describe(tmp_path / "model")
