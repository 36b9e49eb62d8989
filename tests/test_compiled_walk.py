"""The compiled certified walk against its numpy reference and against brute force."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.gp import GPPredictor, fit_exact_gp, freeze
from ccgp_torch.gp.features import SE2Features
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots.dubins_path import DubinsSegments
from ccgp_torch.worlds import World
from tests.helpers import assert_certified_sound, linear_robot, random_edges


@pytest.fixture(scope="module")
def models() -> dict[str, GPPredictor]:
    """Exact GPs below and above the directions bound's size (both variance settings) and an
    SGPR frozen from one of them."""
    world = World.from_config(
        WorldConfig.model_validate(
            {
                "bounds": [[0, 6], [0, 6]],
                "robot_radius": 0.1,
                "random": {"boxes": 2, "circles": 2, "seed": 3, "center_high": 5.5},
            }
        )
    )
    x, d = collect_pairs(linear_robot(), world, 400, 3, "true", 1.0, 0.5, 40)
    small, _ = fit_exact_gp(x[:100], d[:100], iterations=40, learning_rate=0.1, progress=False)
    large, _ = fit_exact_gp(x, d, iterations=40, learning_rate=0.1, progress=False)
    return {
        "exact 100": freeze(small),
        "exact 400": freeze(large),
        "exact 400, latent variance": freeze(large, include_noise=False),
        "sgpr 150": freeze(large, inducing=150),
    }


@pytest.mark.parametrize(
    "name",
    [
        "exact 100",
        pytest.param("exact 400", marks=pytest.mark.slow),
        pytest.param("exact 400, latent variance", marks=pytest.mark.slow),
        "sgpr 150",
    ],
)
def test_compiled_walk_decides_as_the_numpy_walk_and_is_sound(models, name):
    """The same verdicts and the same work (evaluations, exact variances) as the numpy
    reference, no false accept against brute force, every clearly valid edge accepted."""
    predictor = models[name]
    a, b = random_edges(200, seed=7)
    compiled = CertifiedValidator(predictor, delta=0.05)
    reference = CertifiedValidator(predictor, delta=0.05, compiled=False)
    assert compiled.walk is not None and reference.walk is None
    assert compiled.bounded == (name != "exact 100")  # the bound pays above 128 centres
    verdict = assert_certified_sound(compiled, a, b, count=1001)
    np.testing.assert_array_equal(verdict, assert_certified_sound(reference, a, b, count=1001))
    assert compiled.stats.evaluations == reference.stats.evaluations
    assert compiled.stats.exact_variances == reference.stats.exact_variances
    single = [compiled.check_edge(x, y) for x, y in zip(a[:40], b[:40], strict=True)]
    np.testing.assert_array_equal(single, verdict[:40])


def test_compiled_walk_counts_undecided_edges_as_the_reference(models):
    a, b = random_edges(60, seed=8)
    compiled = CertifiedValidator(models["sgpr 150"], delta=0.05, max_evaluations=4)
    reference = CertifiedValidator(
        models["sgpr 150"], delta=0.05, max_evaluations=4, compiled=False
    )
    np.testing.assert_array_equal(compiled.check_edges(a, b), reference.check_edges(a, b))
    assert compiled.stats.undecided == reference.stats.undecided > 0


def test_models_the_walk_does_not_cover_walk_in_numpy(models):
    """An SVGP (its variance adds a term) walks in numpy; a zero-length edge is decided by
    its state."""
    predictor = models["exact 100"]
    assert CertifiedValidator(predictor, delta=0.05, compiled=False).walk is None
    svgp = GPPredictor.svgp(
        predictor.train_scaled[:20] / predictor.inv_lengthscale,
        predictor.alpha[:20] * 0.0,
        torch.eye(20, dtype=torch.float64),
        1.0 / predictor.inv_lengthscale,
        predictor.outputscale,
        predictor.noise,
        predictor.mean,
    )
    assert CertifiedValidator(svgp, delta=0.05).walk is None
    validator = CertifiedValidator(predictor, delta=0.05)
    x = np.array([0.05, 0.05])
    assert validator.check_edge(x, x) == validator.check_state(x)


@pytest.mark.slow
def test_compiled_walk_through_the_subsets_bound(models, monkeypatch):
    """An exact GP above the subsets bound's size (here 40-pair subsets of 400): the same
    verdicts and work as the numpy walk, sound against brute force."""
    import ccgp_torch.gp.variance_bounds as bounds_module

    monkeypatch.setattr(bounds_module, "VARIANCE_BOUND_RANK", 40)
    monkeypatch.setattr(bounds_module, "VARIANCE_BOUND_SUBSETS_ABOVE", 80)
    predictor = models["exact 400"]
    predictor.bounds._subsets = None
    try:
        assert predictor.bounds.kind == "subsets"
        a, b = random_edges(150, seed=9)
        compiled = CertifiedValidator(predictor, delta=0.05)
        reference = CertifiedValidator(predictor, delta=0.05, compiled=False)
        assert compiled.walk is not None and compiled.bounded
        verdict = assert_certified_sound(compiled, a, b, count=1001)
        np.testing.assert_array_equal(verdict, reference.check_edges(a, b))
        assert compiled.stats.evaluations == reference.stats.evaluations
        assert 0 < compiled.stats.exact_variances == reference.stats.exact_variances
    finally:
        predictor.bounds._subsets = None


def test_compiled_dubins_curves_decide_as_the_numpy_walk_and_are_sound():
    """An exact GP on (x, y, cos theta, sin theta): along closed-form Dubins curves the compiled
    walk decides as the numpy walk, and never accepts a curve whose poses dip below c."""
    rng = np.random.default_rng(5)
    x = np.c_[rng.uniform(0, 6, (250, 2)), rng.uniform(-np.pi, np.pi, 250)]
    d = np.minimum(np.hypot(*(x[:, :2] - 3.0).T) - 1.0, 2.0) + 0.1 * np.cos(x[:, 2])
    features = SE2Features()
    predictor = GPPredictor.exact(
        torch.as_tensor(features(x)),
        torch.as_tensor(d),
        torch.tensor([1.0, 1.0, 2.0, 2.0], dtype=torch.float64),
        1.0,
        1e-3,
        1.0,
    )
    predictor.feature_map = features
    compiled = CertifiedValidator(predictor, delta=0.05)
    reference = CertifiedValidator(predictor, delta=0.05, compiled=False)
    assert compiled.walk is not None and compiled.bounded
    verdicts = []
    for _ in range(80):
        a = np.r_[rng.uniform(0, 6, 2), rng.uniform(-np.pi, np.pi)]
        b = np.r_[np.clip(a[:2] + rng.uniform(-2, 2, 2), 0, 6), rng.uniform(-np.pi, np.pi)]
        curve = DubinsSegments.shortest(a, b, 0.5)
        verdict = compiled.check_curve(curve, curve.length, turn_rate=2.0)
        assert verdict == reference.check_curve(curve, curve.length, turn_rate=2.0)
        mean, var = predictor.predict_numpy(curve(np.linspace(0, 1, 4001)))
        assert not (verdict and (mean / np.sqrt(2 * var)).min() < compiled.c - 1e-6)
        verdicts.append(verdict)
    assert 10 < sum(verdicts) < 70
    assert compiled.stats.evaluations == reference.stats.evaluations


def test_the_compiled_exponential_is_within_an_ulp_of_numpy():
    """The kernel row's exponential (scaled_exp, written out to vectorise) against np.exp,
    across the range a kernel row spans and its ends."""
    from ccgp_torch.planning.compiled_h import scaled_exp

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(0, 1500, 100_000), rng.uniform(0, 2, 100_000), [0, 1416]])
    out = x.copy()
    scaled_exp(out, -0.5, 0.7, np.empty(len(x), dtype=np.int64))
    truth = 0.7 * np.exp(np.maximum(-0.5 * x, -708.0))
    assert np.max(np.abs(out - truth) / truth) <= 2.5 * np.finfo(float).eps
