"""The dense validator against a brute-force minimum of g along each edge."""

from __future__ import annotations

import pytest
import torch

from ccgp_torch.chance import g_value
from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.gp import ExactPredictor, fit_exact_gp
from ccgp_torch.robots import LinearRobot
from ccgp_torch.validators import DenseValidator
from ccgp_torch.worlds import World
from tests.conftest import TINY_WORLD


@pytest.fixture(scope="module")
def predictor() -> ExactPredictor:
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    x, d = collect_pairs(LinearRobot(), world, 300, 0, "estimate", 1.0, 0.5, 40)
    model, _ = fit_exact_gp(x, d, iterations=40, learning_rate=0.1, progress=False)
    return ExactPredictor.from_model(model)


def brute_min_g(predictor: ExactPredictor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    t = torch.linspace(0, 1, 10_001, dtype=torch.float64)[:, None, None]
    points = a + t * (b - a)  # (T, E, 2)
    return g_value(*predictor.predict(points)).min(0).values


def test_dense_agrees_with_brute_force(predictor):
    g = torch.Generator().manual_seed(1)
    a = torch.rand(300, 2, generator=g, dtype=torch.float64) * 6
    b = a + 1.5 * (torch.rand(300, 2, generator=g, dtype=torch.float64) - 0.5)
    validator = DenseValidator(predictor, delta=0.05, spacing=0.01)
    verdict = validator.check_edges(a, b)
    truth = brute_min_g(predictor, a, b)
    assert 0 < int(verdict.sum()) < len(verdict)  # the sample has both kinds of edge
    wrong = verdict != (truth >= validator.c)
    assert int(wrong.sum()) <= 3
    # Disagreements only where the true minimum sits within sampling error of c.
    assert torch.all((truth[wrong] - validator.c).abs() < 0.02)
    assert validator.stats.edges == 300 and validator.stats.valid_edges == int(verdict.sum())


def test_curve_and_state_checks_share_the_edge_semantics(predictor):
    validator = DenseValidator(predictor, delta=0.05, spacing=0.02)
    a = torch.tensor([0.5, 0.5], dtype=torch.float64)
    b = torch.tensor([5.5, 5.5], dtype=torch.float64)  # through the box at (3, 3)
    assert not validator.check_edge(a, b)
    assert not validator.check_curve(lambda t: a + t[:, None] * (b - a), float((b - a).norm()))
    assert validator.check_state(a) and not validator.check_state(torch.tensor([3.0, 3.0]))
    # A curve that detours around the box is a different edge with the same end points.
    detour = torch.tensor([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]], dtype=torch.float64)

    def along(t):
        return torch.where(
            t[:, None] < 0.5,
            detour[0] + 2 * t[:, None] * (detour[1] - detour[0]),
            detour[1] + (2 * t[:, None] - 1) * (detour[2] - detour[1]),
        )

    assert validator.check_curve(along, 10.0)
