"""The dense validator against a brute-force minimum of g along each edge."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.errors import PlanningError
from ccgp_torch.gp import GPPredictor, fit_exact_gp, freeze
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.ompl import plan_path
from ccgp_torch.planning.validators import (
    DenseValidator,
    GeometricValidator,
    ShgoValidator,
    straight,
)
from ccgp_torch.worlds import World
from tests.helpers import (
    TINY_WORLD,
    assert_certified_sound,
    brute_min_g,
    linear_robot,
    random_edges,
)


@pytest.fixture(scope="module")
def predictor() -> GPPredictor:
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    x, d = collect_pairs(linear_robot(), world, 300, 0, "estimate", 1.0, 0.5, 40)
    model, _ = fit_exact_gp(x, d, iterations=40, learning_rate=0.1, progress=False)
    return freeze(model)


@pytest.mark.slow
def test_dense_agrees_with_brute_force(predictor):
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 6, (150, 2))
    b = a + rng.uniform(-0.75, 0.75, (150, 2))
    validator = DenseValidator(predictor, delta=0.05, spacing=0.01)
    verdict = validator.check_edges(a, b)
    truth = brute_min_g(predictor, a, b, count=2001)
    assert 0 < int(verdict.sum()) < len(verdict)  # the sample has both kinds of edge
    wrong = verdict != (truth >= validator.c)
    assert int(wrong.sum()) <= 3
    # Disagreements only where the true minimum sits within sampling error of c.
    assert np.all(np.abs(truth[wrong] - validator.c) < 0.02)
    assert validator.stats.edges == 150 and validator.stats.valid_edges == int(verdict.sum())


def test_curve_and_state_checks_share_the_edge_semantics(predictor):
    validator = DenseValidator(predictor, delta=0.05, spacing=0.02)
    a, b = np.array([0.5, 0.5]), np.array([5.5, 5.5])  # through the box at (3, 3)
    assert not validator.check_edge(a, b)
    assert not validator.check_curve(lambda t: a + t[:, None] * (b - a), np.hypot(5, 5))
    assert validator.check_state(a) and not validator.check_state(np.array([3.0, 3.0]))
    # A curve that detours around the box is a different edge with the same end points.
    detour = np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]])

    def along(t):
        return np.where(
            t[:, None] < 0.5,
            detour[0] + 2 * t[:, None] * (detour[1] - detour[0]),
            detour[1] + (2 * t[:, None] - 1) * (detour[2] - detour[1]),
        )

    assert validator.check_curve(along, 10.0)


@pytest.fixture(scope="module")
def models() -> list[GPPredictor]:
    """Several trained models: two worlds, two data sizes, both variance settings."""
    out = []
    for seed, rows, radius in ((0, 300, 0.1), (1, 600, 0.0)):
        world = World.from_config(
            WorldConfig.model_validate(
                {
                    "bounds": [[0, 6], [0, 6]],
                    "robot_radius": radius,
                    "random": {"boxes": 2, "circles": 2, "seed": seed, "center_high": 5.5},
                }
            )
        )
        x, d = collect_pairs(linear_robot(), world, rows, seed, "true", 1.0, 0.5, 40)
        model, _ = fit_exact_gp(x, d, iterations=40, learning_rate=0.1, progress=False)
        out += [freeze(model, include_noise=n) for n in (True, False)]
    return out


@pytest.fixture(scope="module")
def truths(models) -> list[np.ndarray]:
    """Each model's brute-force min g (1001 points an edge) on its 150 random edges."""
    return [brute_min_g(p, *random_edges(150, seed=i), count=1001) for i, p in enumerate(models)]


@pytest.mark.slow
def test_certified_never_accepts_an_edge_that_brute_force_rejects(models, truths):
    for i, predictor in enumerate(models):
        a, b = random_edges(150, seed=i)
        # Sound, and not trivially conservative: it accepts every clearly valid edge.
        validator = CertifiedValidator(predictor, delta=0.05)
        assert_certified_sound(validator, a, b, count=1001, truth=truths[i])


@pytest.mark.slow
def test_certified_through_the_variance_bound_is_sound_and_decides_alike(
    models, truths, monkeypatch
):
    """With a 40-pair subset as the exact GPs' variance bound (predict_bounded_numpy), the
    certified validator stays sound against brute force, accepts every clearly valid edge, and
    decides as the exact-variance walk does wherever that one is not near c; the exact variance
    is needed at some points only."""
    import ccgp_torch.gp.variance_bounds as bounds_module

    monkeypatch.setattr(bounds_module, "VARIANCE_BOUND_RANK", 40)
    monkeypatch.setattr(bounds_module, "VARIANCE_BOUND_SUBSETS_ABOVE", 80)
    for i, predictor in enumerate(models):
        predictor.bounds._subsets = None
        a, b = random_edges(150, seed=i)
        bounded = CertifiedValidator(predictor, delta=0.05)
        assert bounded.bounded
        verdict = assert_certified_sound(bounded, a, b, count=1001, truth=truths[i])
        exact = CertifiedValidator(predictor, delta=0.05, variance_bound=False)
        far = np.abs(truths[i] - bounded.c) > 1e-3
        np.testing.assert_array_equal(verdict[far], exact.check_edges(a, b)[far])
        assert 0 < bounded.stats.exact_variances < bounded.stats.evaluations
        predictor.bounds._subsets = None


def narrow_dip_predictor() -> GPPredictor:
    """A GP that is safe everywhere except a dip 0.05 m wide around (3.01, 3.0)."""
    grid = torch.stack(torch.meshgrid(*[torch.arange(0, 6.01, 0.5)] * 2, indexing="ij"), -1)
    x = torch.cat([grid.reshape(-1, 2), torch.tensor([[3.01, 3.0]])]).double()
    y = torch.full((len(x),), 2.0, dtype=torch.float64)
    y[-1] = -1.0
    return GPPredictor.exact(x, y, torch.tensor([0.05, 0.05]), 1.0, 1e-4, 2.0)


def test_certified_rejects_narrow_dips_that_sampling_misses():
    predictor = narrow_dip_predictor()
    offsets = np.linspace(-0.2, 0.2, 21)
    a = np.stack([np.full_like(offsets, 0.37), 3.0 + offsets], -1)
    b = np.stack([np.full_like(offsets, 5.63), 3.0 + offsets], -1)
    truth = brute_min_g(predictor, a, b, count=20_001)
    certified = CertifiedValidator(predictor, delta=0.05)
    dips = truth < certified.c
    assert 0 < int(dips.sum()) < len(dips)
    verdict = certified.check_edges(a, b)
    np.testing.assert_array_equal(
        verdict, ~dips
    )  # exact on these: every dip rejected, the rest accepted
    coarse = DenseValidator(predictor, delta=0.05, spacing=0.2).check_edges(a, b)
    assert coarse[dips].any()  # sampling every 20 cm misses some of them


def test_certified_single_batch_and_curve_agree(models):
    predictor = models[1]
    a, b = random_edges(60, seed=3)
    validator = CertifiedValidator(predictor, delta=0.1)
    batch = validator.check_edges(a, b)
    single = np.array([validator.check_edge(x, y) for x, y in zip(a, b, strict=True)])
    np.testing.assert_array_equal(batch, single)
    # As a curve (bounded by length / l_min, looser than the ARD-exact straight bound): never
    # accepts what the straight check rejects, and agrees on clear-cut edges.
    curve = np.array(
        [
            validator.check_curve(straight(x, y), float(np.linalg.norm(y - x)))
            for x, y in zip(a, b, strict=True)
        ]
    )
    assert not np.any(curve & ~batch)
    np.testing.assert_array_equal(curve, batch)


def test_certified_cap_rejects_and_counts_undecided(models):
    validator = CertifiedValidator(models[0], delta=0.05, max_evaluations=3)
    a, b = random_edges(50, seed=4)
    verdict = validator.check_edges(a, b)
    exact = CertifiedValidator(models[0], delta=0.05).check_edges(a, b)
    assert not np.any(verdict & ~exact)
    assert validator.stats.undecided > 0


def test_shgo_finds_the_minimum_on_smooth_edges(models):
    predictor = models[0]
    a, b = random_edges(15, seed=5)
    validator = ShgoValidator(predictor, delta=0.05)
    verdict = validator.check_edges(a, b)
    truth = brute_min_g(predictor, a, b, count=2001)
    clear = np.abs(truth - validator.c) > 0.05
    np.testing.assert_array_equal(verdict[clear], (truth >= validator.c)[clear])


def test_geometric_validator_matches_brute_force_collision():
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    a, b = random_edges(300, seed=6)
    validator = GeometricValidator(world, linear_robot())
    verdict = validator.check_edges(a, b)
    t = torch.linspace(0, 1, 5001, dtype=torch.float64)[:, None, None]
    a_t, b_t = torch.as_tensor(a), torch.as_tensor(b)
    brute = world.signed_distance(a_t + t * (b_t - a_t)).min(0).values.numpy()
    clear = np.abs(brute) > 1e-3
    np.testing.assert_array_equal(verdict[clear], (brute >= 0)[clear])
    assert 0 < verdict.sum() < len(verdict)
    # Curves are sampled with a 1-Lipschitz margin: never accepted where brute force collides.
    curve = np.array(
        [
            validator.check_curve(straight(x, y), float(np.linalg.norm(y - x)))
            for x, y in zip(a, b, strict=True)
        ]
    )
    assert not np.any(curve & (brute < 0))
    assert validator.check_state(np.array([0.5, 0.5]))
    assert not validator.check_state(np.array([3.0, 3.0]))


def test_a_refused_start_says_what_the_model_predicts_there(predictor):
    validator = CertifiedValidator(predictor, delta=0.05)
    start = np.array([3.0, 3.0])  # inside the box
    with pytest.raises(PlanningError, match="field 'start'") as info:
        plan_path(validator, np.array([[0.0, 6.0], [0.0, 6.0]]), start, np.array([5.5, 5.5]))
    mean, var = predictor.predict_numpy(start[None])
    q = np.sqrt(2.0) * validator.c
    needs = f"E[d] = {mean[0]:.3g}, sd {np.sqrt(var[0]):.3g}; it needs E[d] >= {q:.3g} sd"
    assert needs in str(info.value)
    geometric = GeometricValidator(
        World.from_config(WorldConfig.model_validate(TINY_WORLD)), linear_robot()
    )
    assert geometric.describe(start).startswith("d = -")
