"""Path risk: the executions' failure bound against closed forms and the binomial distribution;
the model's bound against its definition and the executions' own step counts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom, norm

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import WorldConfig
from ccgp_torch.gp import fit_exact_gp, freeze
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.planning.execution import execute_path
from ccgp_torch.planning.risk import (
    clopper_pearson_upper,
    exceeds_budget,
    expected_visits,
    path_risk_bound,
)
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, linear_robot


@pytest.fixture(scope="module")
def conformal():
    """A geometric-mean GP of the tiny world, calibrated on held-out pairs, and its robot."""
    robot = linear_robot()
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    x, d = collect_pairs(robot, world, 600, 0, "true", 1.0, 0.5, 40)
    geometric = GeometricMean(robot, world)
    model, _ = fit_exact_gp(
        x[:300],
        d[:300] - geometric(x[:300]),
        iterations=30,
        learning_rate=0.1,
        progress=False,
        prior_mean="geometric",
    )
    predictor = freeze(model, geometric=geometric)
    predictor.calibrate(x[300:], d[300:])
    return predictor, robot


@pytest.mark.parametrize("trials", [10, 100, 1000])
def test_no_failure_has_the_closed_form_bound(trials):
    # P(Bin(n, p) = 0) = (1 - p)^n = 0.05  =>  p = 1 - 0.05^(1/n)  (the "rule of three" ~3/n).
    assert clopper_pearson_upper(0, trials) == pytest.approx(1 - 0.05 ** (1 / trials))


@pytest.mark.parametrize("failures,trials", [(1, 10), (9, 100), (50, 1000), (99, 100)])
def test_the_bound_is_where_the_binomial_tail_is_five_percent(failures, trials):
    upper = clopper_pearson_upper(failures, trials)
    assert failures / trials < upper < 1
    assert binom.cdf(failures, trials, upper) == pytest.approx(0.05, abs=1e-9)


def test_edge_cases_and_bad_counts():
    assert clopper_pearson_upper(5, 5) == 1.0
    assert clopper_pearson_upper(3, 100, 0.99) > clopper_pearson_upper(3, 100, 0.95)
    with pytest.raises(ValueError, match="failures <= trials"):
        clopper_pearson_upper(6, 5)


# --------------------------------------------------------------------------- the model's bound
def test_the_binomial_test_is_scipys():
    from scipy.stats import binomtest

    for failures, trials, budget in [
        (0, 100, 0.01),
        (3, 100, 0.01),
        (60, 1000, 0.05),
        (9, 200, 0.02),
    ]:
        p = binomtest(failures, trials, budget, alternative="greater").pvalue
        assert exceeds_budget(failures, trials, budget) == (p < 0.05)


def test_expected_visits_match_the_executions_visits():
    # The bound's steps per waypoint (tracker rollouts, no world) against the steps the
    # executions spend on each waypoint (other seeds, a world): the same tracker.
    robot = linear_robot()
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    states = np.array([[0.5, 0.5], [0.5, 5.5], [5.5, 5.5]])
    waypoints = robot.reference_path(states, 0.5)
    visits = expected_visits(robot, waypoints, seed=1, rollouts=2000)
    trials = execute_path(robot, world, states, 2000, seed=2, waypoint_spacing=0.5)
    observed = trials.visits / 2000
    assert visits.sum() == pytest.approx(trials.steps.mean(), rel=0.02)
    np.testing.assert_allclose(visits, observed, atol=0.06)
    assert (visits[1:-1] > 0.5).all()  # each waypoint is tracked about a step


def test_the_bound_is_the_visit_weighted_sum_of_waypoint_probabilities(conformal):
    predictor, robot = conformal
    states = np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]])
    bound = path_risk_bound(predictor, robot, states, 0.5, seed=0, rollouts=64)
    np.testing.assert_array_equal(bound.waypoints, robot.reference_path(states, 0.5))
    p = predictor.collision_probability(*predictor.predict_numpy(bound.waypoints))
    assert bound.bound == pytest.approx(min(1.0, float(bound.visits @ p)))
    through = path_risk_bound(predictor, robot, np.array([[0.5, 3.0], [5.5, 3.0]]), 0.5, 0, 64)
    assert through.bound == 1.0 and bound.bound < 1.0  # through the box: clipped to certain
    gaussian = path_risk_bound(predictor, robot, states, 0.5, 0, 64, step_model="gaussian")
    mean, var = predictor.predict_numpy(bound.waypoints)
    np.testing.assert_allclose(gaussian.p, norm.cdf(-mean / np.sqrt(var)), rtol=1e-12)
    np.testing.assert_array_equal(gaussian.visits, bound.visits)


def test_a_swept_noise_model_bounds_each_step_along_its_nominal_segment(conformal):
    """label swept_noise: p_k is the largest P(d < 0) on the segment from waypoint k - 1 to k
    (brute force over its 9 points here), never below the waypoint's own."""
    predictor, robot = conformal
    states = np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]])
    at_waypoints = path_risk_bound(predictor, robot, states, 0.5, 0, 64)
    predictor.label = "swept_noise"
    try:
        along = path_risk_bound(predictor, robot, states, 0.5, 0, 64)
    finally:
        predictor.label = None
    w = at_waypoints.waypoints
    previous = np.concatenate([w[:1], w[:-1]])
    brute = [
        predictor.collision_probability(
            *predictor.predict_numpy(a + np.linspace(0, 1, 9)[:, None] * (b - a))
        ).max()
        for a, b in zip(previous, w, strict=True)
    ]
    np.testing.assert_allclose(along.p, brute, rtol=1e-12)
    assert (along.p >= at_waypoints.p).all() and (along.p > 1.01 * at_waypoints.p).any()
    np.testing.assert_array_equal(along.visits, at_waypoints.visits)


def test_calibrated_probabilities_have_a_gaussian_tail_below_the_scores(conformal):
    predictor, _ = conformal
    scores = predictor.calibration.scores
    n = len(scores)
    t = np.array([scores[0] - 3.0, scores[0] - 1.0, scores[0], scores[0] + 1e-9, scores[5] + 1e-9])
    p = predictor.collision_probability(-t, np.ones_like(t))  # -E/sqrt(V) = t
    assert p[2] == pytest.approx(1 / n) and p[3] == pytest.approx(1 / n)  # continuous at s_(1)
    assert p[4] == pytest.approx(6 / n)  # the empirical fraction inside the scores
    assert 0 < p[0] < p[1] < p[2]
    assert p[1] / p[0] == pytest.approx(norm.cdf(t[1]) / norm.cdf(t[0]))
