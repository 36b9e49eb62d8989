"""The geometric prior mean: predictions, the certified validator's bound with it, and the
robots' clearance rates, each against an independent truth."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.gp import fit_exact_gp, fit_sgpr, freeze
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.worlds import World
from tests.helpers import assert_certified_sound, brute_min_g, linear_robot, random_edges

BOXES = {
    "bounds": [[0, 6], [0, 6]],
    "robot_radius": 0.1,
    "obstacles": [
        {"type": "box", "center": [2.0, 2.0], "size": [1.0, 1.0]},
        {"type": "box", "center": [4.0, 4.0], "size": [1.0, 1.0]},
        {"type": "circle", "center": [4.0, 1.5], "radius": 0.5},
    ],
}


@pytest.fixture(scope="module")
def world() -> World:
    return World.from_config(WorldConfig.model_validate(BOXES))


@pytest.fixture(scope="module")
def fitted(world):
    """An exact GP of the residual d - d_geom on 300 noisy pairs, and its geometric mean."""
    x, d = collect_pairs(linear_robot(), world, 300, 0, "true", 1.0, 0.5, 40)
    geometric = GeometricMean(PlanarRobot(), world)
    model, _ = fit_exact_gp(
        x,
        d - geometric(x),
        iterations=40,
        learning_rate=0.1,
        progress=False,
        prior_mean="geometric",
    )
    return model, geometric, x


def test_prediction_is_the_map_plus_the_residual_gp(fitted, world):
    model, geometric, x = fitted
    predictor = freeze(model, geometric=geometric)
    q = torch.rand(200, 2, dtype=torch.float64) * 6
    mean, var = predictor.predict(q)
    with torch.no_grad():
        out = model.likelihood(model(q))  # GPyTorch's own prediction of the residual
    d_geom = world.signed_distance(q)
    torch.testing.assert_close(mean, d_geom + out.mean)
    torch.testing.assert_close(var, out.variance)
    np.testing.assert_allclose(predictor.predict_numpy(q.numpy())[0], mean.numpy(), atol=1e-10)
    # Far from every training state: the exact clearance, with the prior variance.
    far = torch.tensor([[40.0, 40.0]], dtype=torch.float64)
    m, v = predictor.predict(far)
    assert float(m) == pytest.approx(float(world.signed_distance(far)), abs=1e-9)
    assert float(v) == pytest.approx(predictor.outputscale + predictor.noise)


def corner_edges(world: World) -> tuple[np.ndarray, np.ndarray]:
    """Edges grazing the boxes' corners at offsets of a few centimetres, and between the
    obstacles where the distance has a kink (two boxes equally near)."""
    rng = np.random.default_rng(5)
    corners = np.array([[1.5, 1.5], [2.5, 2.5], [1.5, 2.5], [3.5, 3.5], [4.5, 3.5], [3.5, 4.5]])
    a, b = [], []
    for corner in corners:
        for offset in np.linspace(0.05, 0.4, 8):
            direction = rng.normal(size=2)
            direction /= np.linalg.norm(direction)
            normal = np.array([-direction[1], direction[0]])
            mid = corner + offset * normal
            a.append(mid - 1.2 * direction)
            b.append(mid + 1.2 * direction)
    a.append([3.0, 1.0]), b.append([1.0, 3.0])  # along the kink between the boxes' regions
    return np.array(a), np.array(b)


@pytest.mark.slow
@pytest.mark.parametrize("variance", ["predictive", "latent"])
def test_certified_with_a_geometric_mean_never_accepts_a_bad_edge(fitted, world, variance):
    model, geometric, _ = fitted
    predictor = freeze(model, include_noise=variance == "predictive", geometric=geometric)
    a1, b1 = random_edges(150, seed=2)
    a2, b2 = corner_edges(world)
    a, b = np.concatenate([a1, a2]), np.concatenate([b1, b2])
    truth = brute_min_g(predictor, a, b, count=2001)  # g does not depend on delta
    for delta in (0.01, 0.2):
        validator = CertifiedValidator(predictor, delta=delta)
        assert validator.walk is not None  # compiled, d_geom and the Newton radius included
        verdict = assert_certified_sound(validator, a, b, count=2001, truth=truth)
        reference = CertifiedValidator(predictor, delta=delta, compiled=False)
        np.testing.assert_array_equal(reference.check_edges(a, b), verdict)
        assert reference.stats.evaluations == validator.stats.evaluations
        # The same edges as curves (the looser Lipschitz bound) agree.
        curves = [
            validator.check_curve(lambda t, p=p, q=q: p + t[:, None] * (q - p), np.hypot(*(q - p)))
            for p, q in zip(a[:40], b[:40], strict=True)
        ]
        np.testing.assert_array_equal(curves, verdict[:40])


def test_a_sparse_model_takes_the_geometric_mean_too(fitted, world):
    _, geometric, x = fitted
    d = world.signed_distance(x) + 0.1 * torch.randn(len(x), dtype=torch.float64)
    model, _ = fit_sgpr(
        x, d - geometric(x), 30, iterations=30, progress=False, prior_mean="geometric"
    )
    predictor = freeze(model, geometric=geometric)
    a, b = random_edges(100, seed=7)
    validator = CertifiedValidator(predictor, delta=0.05)
    verdict = validator.check_edges(a, b)
    truth = brute_min_g(predictor, a, b, count=4001)
    assert not np.any(verdict & (truth < validator.c - 1e-6))
    assert verdict.any() and not verdict.all()


def test_the_planar_clearance_rate_bounds_the_change(world):
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 6, (500, 2))
    step = rng.normal(scale=0.5, size=(500, 2))
    t = np.linspace(0, 1, 201)
    d = world.signed_distance(torch.as_tensor(a[:, None] + t[:, None] * step[:, None])).numpy()
    slope = np.abs(np.diff(d, axis=1)).max(1) / (t[1] - t[0])
    rate = PlanarRobot().clearance_rate(step)
    assert np.all(slope <= rate * (1 + 1e-9))
    assert np.max(slope / rate) > 0.999  # and tight (moving straight away from an obstacle)
