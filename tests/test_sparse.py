"""Sparse GPs (SGPR, SVGP): the frozen predictor against closed forms and GPyTorch, the
certified validator's soundness on them, and their checkpoints."""

from __future__ import annotations

import re

import gpytorch
import numpy as np
import pytest
import torch

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.errors import ConfigError
from ccgp_torch.gp import (
    GPPredictor,
    fit_sgpr,
    fit_svgp,
    freeze,
    load_checkpoint,
    save_checkpoint,
)
from ccgp_torch.gp.checkpoint import Calibration
from ccgp_torch.gp.linalg import rbf_kernel
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, brute_min_g, linear_robot, random_edges


@pytest.fixture(scope="module")
def data() -> tuple[torch.Tensor, torch.Tensor]:
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    return collect_pairs(linear_robot(), world, 600, 0, "estimate", 1.0, 0.5, 40)


@pytest.fixture(scope="module")
def sgpr(data):
    model, losses = fit_sgpr(
        *data, inducing_points=40, iterations=60, learning_rate=0.1, progress=False
    )
    assert losses[-1] < losses[0]
    return model


@pytest.fixture(scope="module")
def svgp(data):
    model, losses = fit_svgp(
        *data,
        inducing_points=40,
        iterations=300,
        learning_rate=0.05,
        batch_size=128,
        progress=False,
    )
    assert np.mean(losses[-20:]) < np.mean(losses[:20])
    return model


def _points(count: int = 60) -> torch.Tensor:
    return (
        torch.rand(count, 2, generator=torch.Generator().manual_seed(4), dtype=torch.float64) * 7
        - 0.5
    )


def test_sgpr_with_every_training_state_as_inducing_point_is_the_exact_gp():
    g = torch.Generator().manual_seed(2)
    x = torch.rand(40, 2, generator=g, dtype=torch.float64) * 6  # distinct: K_ZZ invertible
    y = torch.sin(x[:, 0]) + x[:, 1] / 3
    hyper = (torch.tensor([0.4, 0.5]), 1.3, 0.02, 0.4)
    exact = GPPredictor.exact(x, y, *hyper)
    sparse = GPPredictor.sgpr(x, y, x, *hyper)
    q = _points()
    for a, b in zip(exact.predict(q), sparse.predict(q), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-7)


def test_sgpr_predictor_is_gpytorch_mean_with_the_variational_variance(sgpr):
    q = _points()
    mean, var = freeze(sgpr, include_noise=False).predict(q)
    # GPyTorch's default eval-mode SGPR adds a FITC-like diagonal correction; without it, it
    # predicts with the Nystrom kernel (SoR), whose mean is Titsias' variational mean.
    with (
        torch.no_grad(),
        gpytorch.settings.max_cholesky_size(10_000),
        gpytorch.settings.sgpr_diagonal_correction(False),
    ):
        latent = sgpr(q)
        z = sgpr.inducing_points
        hp = sgpr.rbf
        inv_ls = 1 / hp.base_kernel.lengthscale.reshape(-1)
        k_qz = rbf_kernel(q, z, inv_ls, float(hp.outputscale))
        k_zz = rbf_kernel(z, z, inv_ls, float(hp.outputscale))
        nystrom = (k_qz @ torch.linalg.solve(k_zz, k_qz.T)).diagonal()
    torch.testing.assert_close(mean, latent.mean, rtol=0, atol=1e-6)
    # The variational posterior adds back the prior variance the inducing points do not
    # explain: k(x, x) - Q(x, x).
    torch.testing.assert_close(
        var, latent.variance + float(hp.outputscale.detach()) - nystrom, rtol=0, atol=1e-6
    )
    far = torch.tensor([[50.0, 50.0]], dtype=torch.float64)
    assert float(freeze(sgpr, False).predict(far)[1]) == pytest.approx(
        float(hp.outputscale.detach())
    )


@pytest.mark.parametrize("include_noise", [False, True])
def test_svgp_predictor_matches_gpytorch(svgp, include_noise):
    q = _points()
    mean, var = freeze(svgp, include_noise).predict(q)
    with torch.no_grad():
        dist = svgp(q)
        dist = svgp.likelihood(dist) if include_noise else dist
    torch.testing.assert_close(mean, dist.mean, rtol=0, atol=1e-5)
    torch.testing.assert_close(var, dist.variance, rtol=0, atol=1e-5)


def _inflated(svgp) -> GPPredictor:
    """The SVGP with its variational covariance scaled past the prior (lambda_max(S_w) > 1)."""
    p = freeze(svgp)
    q = svgp.variational_strategy._variational_distribution
    chol = 3.0 * torch.tril(q.chol_variational_covar.detach())
    hp = svgp.rbf
    return GPPredictor.svgp(
        svgp.inducing_points.detach(),
        q.variational_mean.detach(),
        chol,
        hp.base_kernel.lengthscale.detach(),
        float(hp.outputscale.detach()),
        p.noise,
        p.mean,
    )


@pytest.mark.slow
def test_certified_is_sound_on_sparse_models(sgpr, svgp):
    inflated = _inflated(svgp)
    assert inflated.std_lipschitz > 1.0
    for predictor in (freeze(sgpr), freeze(svgp), inflated):
        validator = CertifiedValidator(predictor, delta=0.05)
        a, b = random_edges(400, seed=7)
        verdict = validator.check_edges(a, b)
        truth = brute_min_g(predictor, a, b, count=4001)
        assert 0 < verdict.sum() < len(verdict)
        assert not np.any(verdict & (truth < validator.c)), predictor.kind
        assert np.mean(verdict == (truth >= validator.c)) > 0.97  # and rarely conservative


@pytest.mark.parametrize("kind", ["sgpr", "svgp"])
def test_sparse_checkpoints_round_trip(kind, sgpr, svgp, tmp_path):
    model = sgpr if kind == "sgpr" else svgp
    save_checkpoint(tmp_path / kind, model, num_train=600, robot="linear")
    loaded, meta = load_checkpoint(tmp_path / kind)
    assert meta.model == kind and meta.num_inducing == 40 and meta.num_train == 600
    q = _points()
    a, b = freeze(model).predict(q), freeze(loaded).predict(q)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])


def test_more_inducing_points_than_data_is_a_config_error(data):
    with pytest.raises(ConfigError, match="inducing_points"):
        fit_sgpr(data[0][:10], data[1][:10], inducing_points=20, iterations=1, progress=False)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["sgpr", "svgp"])
def test_cli_trains_plans_and_describes_a_sparse_model(model, tiny_run, tmp_path):
    from tests.helpers import run_main

    c, data = tiny_run["configs"], tiny_run["dirs"]["data"]
    extra = ["--set", "iterations=200", "--set", "batch_size=128"] if model == "svgp" else []
    proc = run_main(
        "train",
        str(c["train"]),
        "--data",
        str(data),
        "--out",
        str(tmp_path / "m"),
        "--set",
        f"model={model}",
        "--set",
        "inducing_points=50",
        *extra,
    )
    assert proc.returncode == 0, proc.stderr
    assert re.search(rf"train: {model} GP on 3\d\d pairs", proc.stdout)  # whole rollouts held out
    info = run_main("info", str(tmp_path / "m"))
    assert f"{model} GP" in info.stdout and "50 inducing points" in info.stdout
    proc = run_main(
        "plan",
        str(c["plan"]),
        "--checkpoint",
        str(tmp_path / "m"),
        "--out",
        str(tmp_path / "p"),
        "--set",
        "trials=0",
    )
    assert proc.returncode == 0, proc.stderr
    assert "certified validator" in proc.stdout


@pytest.mark.slow
def test_a_sparse_planning_model_frozen_from_the_exact_checkpoint(tiny_run, tiny_configs):
    """`inducing: m` plans with an SGPR of the exact GP's data and hyperparameters on m
    pivoted-Cholesky pivots: with every input it is the exact GP; with too few it is refused."""
    from ccgp_torch.config import PlanConfig, load_config
    from ccgp_torch.gp.loading import load_predictor
    from ccgp_torch.robots import make_robot
    from ccgp_torch.worlds import load_world

    config = load_config(PlanConfig, tiny_configs["plan"])
    world, robot, checkpoint = (
        load_world(config.world),
        make_robot(config.robot),
        tiny_run["dirs"]["model"],
    )

    def predictor(inducing):
        return load_predictor(
            checkpoint, config.model_copy(update={"inducing": inducing}), world, robot
        )

    exact = predictor(None)
    n = len(exact.train_scaled)
    x = _points(200)
    mean, var = exact.predict(x)
    every = predictor(n)
    assert every.kind == "sgpr"
    np.testing.assert_allclose(every.predict(x)[0], mean, atol=1e-6)
    np.testing.assert_allclose(every.predict(x)[1], var, rtol=1e-5)
    half = predictor(n // 2)
    assert len(torch.unique(half.train_scaled, dim=0)) == n // 2  # distinct pivots
    assert half.calibration is not None  # calibrated on the held-out pairs, as exact


def test_a_sparse_planning_model_that_loses_too_much_is_refused(data, tmp_path):
    """A constant-mean GP of the tiny world's distances (structure a few points cannot hold):
    two inducing points lose far more than the tolerance; 150 keep within it."""
    from ccgp_torch.gp import fit_exact_gp
    from ccgp_torch.gp.loading import SPARSE_NLL_TOLERANCE, frozen_predictor, heldout_nll

    x, d = data
    model, _ = fit_exact_gp(x[:450], d[:450], iterations=40, learning_rate=0.1, progress=False)
    # An older file: the pairs without the cached prediction (the exact NLL is computed).
    save_checkpoint(tmp_path, model, calibration=Calibration(x[450:], d[450:]), robot="linear")
    loaded, meta = load_checkpoint(tmp_path)
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    with pytest.raises(ConfigError, match=r"field 'inducing': 2 inducing points lose"):
        frozen_predictor(tmp_path, loaded, meta, world, linear_robot(), inducing=2)
    kept = frozen_predictor(tmp_path, loaded, meta, world, linear_robot(), inducing=150)
    exact = frozen_predictor(tmp_path, loaded, meta, world, linear_robot())
    loss = heldout_nll(kept, x[450:], d[450:]) - heldout_nll(exact, x[450:], d[450:])
    assert loss <= SPARSE_NLL_TOLERANCE
