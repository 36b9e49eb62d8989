"""Split-conformal quantiles: the order statistic, coverage on a fresh collection, and a model
with the geometric mean and conformal quantiles through train -> checkpoint -> plan."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from ccgp_torch.chance import threshold
from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, WorldConfig, load_config
from ccgp_torch.data import Dataset, holdout_split
from ccgp_torch.errors import ConfigError
from ccgp_torch.gp import fit_exact_gp, freeze, load_checkpoint
from ccgp_torch.gp.checkpoint import read_calibration
from ccgp_torch.gp.loading import frozen_predictor, load_predictor
from ccgp_torch.robots import make_robot
from ccgp_torch.stages import run_collect, run_plan, run_train
from ccgp_torch.worlds import World
from tests.helpers import TINY_WORLD, linear_robot


@pytest.fixture(scope="module")
def data():
    """A model fitted on 400 pairs, 400 calibration pairs and 6000 fresh test pairs."""
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    x, d = collect_pairs(linear_robot(), world, 800, 0, "true", 1.0, 0.5, 40)
    test_x, test_d = collect_pairs(linear_robot(), world, 6000, 1, "true", 1.0, 0.5, 100)
    model, _ = fit_exact_gp(x[:400], d[:400], iterations=40, learning_rate=0.1, progress=False)
    return freeze(model), (x[400:], d[400:]), (test_x, test_d)


def test_the_threshold_is_the_conformal_order_statistic(data):
    predictor, (x, d), _ = data
    assert predictor.threshold(0.05) == threshold(0.05)  # uncalibrated: Gaussian
    predictor.calibrate(x, d)
    mean, var = predictor.predict(x)
    scores = np.sort(((d - mean) / var.sqrt()).numpy())
    for delta in (0.01, 0.05, 0.2):
        k = math.floor(delta * 401)
        assert predictor.threshold(delta) == pytest.approx(-scores[k - 1] / math.sqrt(2))
    with pytest.raises(ConfigError, match="field 'delta'.*400 calibration pairs"):
        predictor.threshold(0.002)  # below 1 / 401


@pytest.mark.parametrize("delta", [0.02, 0.05, 0.2])
def test_conformal_quantiles_cover_a_fresh_collection(data, delta):
    predictor, (x, d), (test_x, test_d) = data
    predictor.calibrate(x, d)
    mean, var = predictor.predict(test_x)
    q = math.sqrt(2) * predictor.threshold(delta)
    below = float((test_d < mean - q * var.sqrt()).double().mean())
    # The guarantee is marginal over calibration sets: E[miss] <= delta. One calibration set
    # of 400 spreads it by ~sqrt(delta / 400); 6000 test pairs add ~sqrt(delta / 6000).
    spread = 3 * math.sqrt(delta * (1 - delta) * (1 / 400 + 1 / 6000))
    assert below <= delta + spread


def test_a_geometric_conformal_model_trains_saves_and_plans(tmp_path, tiny_configs):
    collect = load_config(CollectConfig, tiny_configs["collect"], ["label=swept"])
    run_collect(collect, tmp_path / "data")
    train = load_config(
        TrainConfig, tiny_configs["train"], ["prior_mean=geometric", "calibration=conformal"]
    )
    summary = run_train(train, tmp_path / "data", tmp_path / "model")
    model, meta = load_checkpoint(tmp_path / "model")
    assert (meta.prior_mean, meta.calibration) == ("geometric", "conformal")
    assert summary.metrics.holdout_nll < 1.0
    plan = load_config(PlanConfig, tiny_configs["plan"], ["trials=20"])
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    predictor = load_predictor(tmp_path / "model", plan, world, make_robot(plan.robot))
    # The held-out whole rollouts: at least 20 % of the 400 rows.
    assert len(predictor.calibration.scores) == meta.metrics["holdout_rows"] >= 80
    assert predictor.threshold(0.1) != threshold(0.1)
    far = torch.tensor([[30.0, 30.0]], dtype=torch.float64)
    assert float(predictor.predict(far)[0]) == pytest.approx(
        float(world.signed_distance(far)), abs=1e-9
    )
    run_plan(plan, tmp_path / "model", tmp_path / "plan")
    path = json.loads((tmp_path / "plan" / "path.json").read_text())
    assert path["solved"] and path["min_g"] >= path["threshold_c"] - 1e-6
    assert path["threshold_c"] == pytest.approx(predictor.threshold(0.1))


def test_the_holdout_split_keeps_rollouts_whole():
    rollouts = torch.arange(50).repeat_interleave(torch.arange(1, 51))  # rollout i has i + 1 rows
    data = Dataset(torch.zeros(len(rollouts), 2), torch.zeros(len(rollouts)), {}, rollouts)
    perm, held = holdout_split(data, 0.2, seed=4)
    assert sorted(perm.tolist()) == list(range(len(rollouts)))
    inside, outside = set(rollouts[perm[:held]].tolist()), set(rollouts[perm[held:]].tolist())
    assert not inside & outside  # no rollout on both sides
    assert 0.2 * len(rollouts) <= held < 0.2 * len(rollouts) + 50
    assert holdout_split(data, 0.0, seed=4)[1] == 0
    perm, held = holdout_split(data, 0.2, seed=4, max_train=300)  # at most 300 rows fit
    assert len(rollouts) - 300 <= held < len(rollouts) - 300 + 50
    assert not set(rollouts[perm[:held]].tolist()) & set(rollouts[perm[held:]].tolist())


def test_train_rows_caps_the_fit_and_the_rest_calibrate_from_a_cached_prediction(
    tmp_path, tiny_configs
):
    """train_rows: the GP fits at most that many pairs, every other pair calibrates; the
    checkpoint's cached prediction gives the scores a fresh prediction gives, in both variance
    settings, so a plan does not predict them again."""
    run_collect(load_config(CollectConfig, tiny_configs["collect"], []), tmp_path / "data")
    train = load_config(TrainConfig, tiny_configs["train"], ["train_rows=150"])
    summary = run_train(train, tmp_path / "data", tmp_path / "model")
    model, meta = load_checkpoint(tmp_path / "model")
    assert meta.num_train <= 150 and meta.num_train + summary.metrics.holdout_rows == 400
    calibration = read_calibration(tmp_path / "model")
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    for include_noise in (True, False):
        predictor = frozen_predictor(
            tmp_path / "model", model, meta, world, linear_robot(), include_noise
        )
        cached = predictor.calibration.scores
        predictor.calibrate(calibration.inputs, calibration.targets)  # predicted again
        assert len(cached) == summary.metrics.holdout_rows
        np.testing.assert_allclose(cached, predictor.calibration.scores, rtol=1e-9, atol=1e-9)


def test_a_conformal_model_with_nothing_held_out_is_refused_before_the_fit(tmp_path, tiny_configs):
    from ccgp_torch.errors import DataError

    run_collect(load_config(CollectConfig, tiny_configs["collect"], []), tmp_path / "data")
    train = load_config(
        TrainConfig, tiny_configs["train"], ["train_rows=100000", "holdout_fraction=0"]
    )
    with pytest.raises(DataError, match="none held out to calibrate with"):
        run_train(train, tmp_path / "data", tmp_path / "model")
    assert not (tmp_path / "model").exists()


def test_record_swept_keeps_the_state_labels_and_adds_the_swept_label():
    """record_swept leaves the state-labelled pairs as they were and adds each step's swept
    minimum: <= the state's distance, NaN exactly where the step starts in collision, and on
    the free steps the labels a swept collection of the same rollouts gives."""
    from ccgp_torch.collect import collect_rollouts

    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    robot = linear_robot()
    args = (robot, world, 1500, 0, "true", 1.0, 0.5, 40)
    x, d, _, swept = collect_rollouts(*args, record_swept=True)
    plain_x, plain_d, _, none = collect_rollouts(*args)
    swept_x, swept_d, _, _ = collect_rollouts(*args, label="swept")
    assert none is None and torch.equal(x, plain_x) and torch.equal(d, plain_d)
    free = ~torch.isnan(swept)
    assert int((~free).sum()) > 0 and bool((swept[free] <= d[free] + 1e-12).all())
    n = min(int(free.sum()), len(swept_x))
    assert torch.equal(x[free][:n], swept_x[:n])
    torch.testing.assert_close(swept[free][:n], swept_d[:n], rtol=0, atol=1e-12)


def _brute_segment_minimum(world: World, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(N, 2) twice -> (N,) the disc's smallest signed distance over 2001 points of each segment."""
    t = torch.linspace(0.0, 1.0, 2001, dtype=torch.float64)[:, None, None]
    return world.signed_distance(a + t * (b - a)).amin(0)


def test_swept_noise_labels_the_waypoint_with_what_the_noise_sweeps_beyond_the_nominal_step():
    """label swept_noise: the pairs of label swept (the steps that start free), each labelled
    d_geom(w) + (swept minimum - the nominal step's minimum), where the nominal step runs from
    the previous target to w; rebuilt here from the same rollouts with a brute-force segment
    minimum. It is never below the swept label (the nominal step's minimum is <= d_geom(w))."""
    from ccgp_torch.collect import collect_rollouts

    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    robot = linear_robot()
    generator = torch.Generator().manual_seed(0)
    paths, lengths, _ = robot.training_paths(world, 40, 1.0, 0.5, generator)
    rollout = robot.track(paths, lengths, generator)
    true, aims = rollout.true_states, rollout.targets
    previous = torch.cat([paths[None, :, 0], true[:-1]])
    mask = rollout.active & (torch.cumsum(robot.off_map(world, true, 1.0).int(), 0) == 0)
    mask[mask.clone()] = robot.clearance(world, previous[mask]) >= 0
    aimed_from = torch.cat([paths[None, :, 0], aims[:-1]])
    nominal = _brute_segment_minimum(world, aimed_from[mask], aims[mask])
    swept = _brute_segment_minimum(world, previous[mask], true[mask])
    expected = robot.clearance(world, aims[mask]) + swept - nominal

    args = (robot, world, int(mask.sum()), 0, "true", 1.0, 0.5, 40)
    x, labels, _, _ = collect_rollouts(*args, label="swept_noise", pair_order="time")
    swept_x, swept_labels, _, _ = collect_rollouts(*args, label="swept", pair_order="time")
    assert torch.equal(x, aims[mask]) and torch.equal(x, swept_x)
    torch.testing.assert_close(labels, expected, rtol=0, atol=1e-4)
    assert bool((labels >= swept_labels - 1e-12).all())
    assert bool(((labels - swept_labels).abs() > 1e-3).any())


@pytest.mark.slow
def test_swept_calibration_scores_the_swept_label_of_the_held_out_pairs(tmp_path, tiny_configs):
    """calibration_label swept: the GP fits the state labels, the conformal scores compare its
    prediction with the held-out steps' swept minima (the free steps), so its quantiles are
    at least those of the state labels; a dataset without the column is refused by name."""
    from ccgp_torch.data import read_dataset
    from ccgp_torch.errors import DataError

    collect = load_config(CollectConfig, tiny_configs["collect"], ["record_swept=true"])
    run_collect(collect, tmp_path / "data")
    data = read_dataset(tmp_path / "data")
    assert data.swept is not None
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    predictors = {}
    for label in ("label", "swept"):
        train = load_config(
            TrainConfig,
            tiny_configs["train"],
            ["calibration=conformal", f"calibration_label={label}"],
        )
        run_train(train, tmp_path / "data", tmp_path / label)
        model, meta = load_checkpoint(tmp_path / label)
        predictors[label] = frozen_predictor(tmp_path / label, model, meta, world, linear_robot())
    state, swept = predictors["label"], predictors["swept"]
    assert state.label == swept.label == data.meta.label == "state"  # the data's, recorded
    torch.testing.assert_close(state.alpha, swept.alpha)  # the same GP
    calibration = read_calibration(tmp_path / "swept")
    mean, var = swept.predict(calibration.inputs)
    expected = np.sort(((calibration.targets - mean) / var.sqrt()).numpy())
    np.testing.assert_allclose(np.sort(swept.calibration.scores), expected, atol=1e-9)
    assert len(swept.calibration.scores) <= len(state.calibration.scores)  # free steps only
    for delta in (0.05, 0.2):
        assert swept.threshold(delta) >= state.threshold(delta)
    run_collect(load_config(CollectConfig, tiny_configs["collect"], []), tmp_path / "plain")
    with pytest.raises(DataError, match="calibration_label"):
        run_train(train, tmp_path / "plain", tmp_path / "refused")
    with pytest.raises(ConfigError, match="calibration_label"):
        load_config(
            TrainConfig, tiny_configs["train"], ["calibration_label=swept", "calibration=none"]
        )


def test_binned_quantiles_hold_in_each_bin_of_the_predicted_clearance(data):
    predictor, (x, d), (test_x, test_d) = data
    predictor.calibrate(x, d, bins=3)
    mean, var = (t.numpy() for t in predictor.predict(x))
    edges = np.quantile(mean, [1 / 3, 2 / 3])
    np.testing.assert_allclose(predictor.calibration.edges, edges)
    scores = (d.numpy() - mean) / np.sqrt(var)
    groups = [np.sort(scores[np.digitize(mean, edges) == b]) for b in range(3)]
    assert [len(g) for g in groups] == [len(g) for g in predictor.calibration.groups]
    assert abs(len(groups[0]) - len(groups[2])) <= 1
    for delta in (0.05, 0.2):
        each = [-g[math.floor(delta * (len(g) + 1)) - 1] / math.sqrt(2) for g in groups]
        assert predictor.threshold(delta) == pytest.approx(max(each))
    # Each state's probability comes from its own bin's scores.
    m, v = (t.numpy() for t in predictor.predict(test_x))
    t, which = -m / np.sqrt(v), np.digitize(m, edges)
    p = predictor.collision_probability(m, v)
    for b, g in enumerate(groups):
        inside = (which == b) & (t > g[0])
        np.testing.assert_allclose(p[inside], np.searchsorted(g, t[inside]) / len(g))
    # Coverage within each bin on the fresh collection, at the one shared threshold.
    q = math.sqrt(2) * predictor.threshold(0.1)
    miss = test_d.numpy() < m - q * np.sqrt(v)
    for b in range(3):
        n = int((which == b).sum())
        assert miss[which == b].mean() <= 0.1 + 3 * math.sqrt(0.09 * (3 / 400 + 1 / n))
    with pytest.raises(ConfigError, match="its smallest bin"):
        predictor.threshold(1 / 140)  # below 1 / (n + 1) for a bin of about 133
    predictor.calibrate(x, d)  # back to one bin for the other tests


def test_bins_that_ties_in_the_prediction_would_leave_empty_are_merged(data):
    predictor, (x, d), _ = data
    mean = torch.full((len(x),), 0.5, dtype=torch.float64)
    mean[:50] = torch.linspace(0.0, 0.4, 50)  # 50 distinct, 350 tied at the top
    latent = torch.full_like(mean, 0.01)
    predictor.calibrate(x, d, (mean, latent), bins=4)
    sizes = [len(g) for g in predictor.calibration.groups]
    assert sum(sizes) == len(x) and min(sizes) > 0 and len(sizes) < 4
    predictor.calibrate(x, d)  # back to one bin for the other tests


def test_a_binned_conformal_checkpoint_keeps_its_bins(tmp_path, tiny_configs):
    run_collect(load_config(CollectConfig, tiny_configs["collect"]), tmp_path / "data")
    options = ["prior_mean=geometric", "calibration=conformal", "calibration_bins=2"]
    run_train(
        load_config(TrainConfig, tiny_configs["train"], options),
        tmp_path / "data",
        tmp_path / "model",
    )
    assert json.loads((tmp_path / "model" / "meta.json").read_text())["calibration_bins"] == 2
    plan = load_config(PlanConfig, tiny_configs["plan"])
    world = World.from_config(WorldConfig.model_validate(TINY_WORLD))
    predictor = load_predictor(tmp_path / "model", plan, world, make_robot(plan.robot))
    assert len(predictor.calibration.groups) == 2
    with pytest.raises(ValueError, match="calibration_bins > 1 needs calibration 'conformal'"):
        TrainConfig.model_validate(
            {"world": tiny_configs["world"], "calibration": "none", "calibration_bins": 2}
        )
