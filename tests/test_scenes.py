"""Scene sets and the scene-independent planar model: the clearance features against a brute
force over the obstacles one at a time, their rate bound, the certified validator on them,
and collect -> train -> plan of a model in a world it was never trained in."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import (
    CollectConfig,
    ExperimentConfig,
    PlanConfig,
    TrainConfig,
    WorldConfig,
    load_config,
)
from ccgp_torch.data import read_dataset
from ccgp_torch.errors import ConfigError, DataError
from ccgp_torch.gp import fit_exact_gp, freeze, load_checkpoint
from ccgp_torch.gp.checkpoint import read_calibration
from ccgp_torch.gp.features import FAR, ClearanceFeatures
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.loading import in_world, load_predictor
from ccgp_torch.info import describe
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.robots import make_robot
from ccgp_torch.robots.planar import PlanarRobot
from ccgp_torch.scenes import read_scenes
from ccgp_torch.stages import run_collect, run_train
from ccgp_torch.sweep import run_experiment
from ccgp_torch.worlds import World, load_world
from ccgp_torch.worlds.world import disc_nearest_two
from tests.helpers import REPO, assert_certified_sound, brute_min_g, linear_robot, write_yaml
from tests.test_geometric import BOXES

RANDOM = {
    "bounds": [[0, 6], [0, 6]],
    "random": {"boxes": 2, "circles": 2, "seed": 3, "center_low": 0.5, "center_high": 5.5},
}


def one_obstacle_worlds(config: dict) -> list[World]:
    """The world of each listed obstacle alone."""
    return [
        World.from_config(WorldConfig.model_validate({**config, "obstacles": [o]}))
        for o in config["obstacles"]
    ]


def test_clearances_are_the_two_nearest_obstacles_signed_distances():
    world = World.from_config(WorldConfig.model_validate(BOXES))
    x = torch.rand(500, 2, dtype=torch.float64) * 8 - 1
    each = torch.stack([w.signed_distance(x) for w in one_obstacle_worlds(BOXES)], -1)
    truth = each.sort(-1).values[:, :2].clamp_max(FAR)
    features = ClearanceFeatures(world)
    torch.testing.assert_close(features(x), truth)
    np.testing.assert_allclose(features(x.numpy()), truth.numpy(), atol=1e-12)
    alone = one_obstacle_worlds(BOXES)[0]  # one obstacle: the second is FAR away
    assert bool((ClearanceFeatures(alone)(x)[:, 1] == FAR).all())
    for w, features in ((world, ClearanceFeatures(world)), (alone, ClearanceFeatures(alone))):
        compiled = np.minimum(disc_nearest_two(x.numpy(), *w.disc_geometry()), FAR)
        np.testing.assert_allclose(compiled, features(x.numpy()), atol=1e-12)


def test_clearance_rate_bounds_every_motion():
    """||(f(x) - f(x')) / l|| <= ||(x - x') s||_2 on random pairs, near the kinks too."""
    world = World.from_config(WorldConfig.model_validate(BOXES))
    features = ClearanceFeatures(world)
    generator = np.random.default_rng(1)
    a = generator.uniform(-1, 7, (20_000, 2))
    b = a + generator.normal(0, 0.3, a.shape)
    inv_l = np.array([1 / 0.7, 1 / 0.2])
    s = features.state_scales(inv_l)
    change = np.linalg.norm((features(a) - features(b)) * inv_l, axis=-1)
    bound = np.linalg.norm((a - b) * s, axis=-1)
    assert bool(np.all(change <= bound + 1e-12))
    assert float((change / bound).max()) > 0.95  # the bound is attained (a tight rate)


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["constant", "geometric"])
def test_certified_on_clearances_never_accepts_a_bad_edge(noise):
    """The scene model's kind (clearance features, geometric mean, either noise): the compiled
    walk decides as the numpy walk, with the same points, and neither accepts a bad edge."""
    world = World.from_config(WorldConfig.model_validate(BOXES))
    features, geometric = ClearanceFeatures(world), GeometricMean(PlanarRobot(), world)
    x, d = collect_pairs(linear_robot(), world, 300, 0, "true", 1.0, 0.5, 40)
    g = geometric(x)
    knots = (0.0, 0.25, 0.5, 1.0, 2.0) if noise == "geometric" else None
    model, _ = fit_exact_gp(
        features(x), d - g, 40, 0.1, progress=False, prior_mean="geometric", geometry=g,
        noise_knots=knots,
    )  # fmt: skip
    predictor = freeze(model, features=features, geometric=geometric)
    rng = np.random.default_rng(2)
    a = rng.uniform(0, 6, (200, 2))
    b = np.clip(a + rng.uniform(-1.5, 1.5, a.shape), 0, 6)
    truth = brute_min_g(predictor, a, b, count=2001)
    for delta in (0.01, 0.2):
        compiled = CertifiedValidator(predictor, delta=delta)
        reference = CertifiedValidator(predictor, delta=delta, compiled=False)
        assert compiled.walk is not None
        verdict = assert_certified_sound(compiled, a, b, count=2001, truth=truth)
        np.testing.assert_array_equal(
            verdict, assert_certified_sound(reference, a, b, count=2001, truth=truth)
        )
        assert compiled.stats.evaluations == reference.stats.evaluations


@pytest.fixture(scope="module")
def scene_set(tmp_path_factory):
    """Four scenes of 150 pairs of RANDOM's generator, and a model of them."""
    root = tmp_path_factory.mktemp("scenes")
    world = write_yaml(root / "world.yaml", {"format_version": 1, **RANDOM})
    collect = load_config(
        CollectConfig,
        REPO / "configs" / "collect" / "linear.yaml",
        [f"world={world}", "scenes=4", "samples=150", "label=swept_noise"],
    )
    summary = run_collect(collect, root / "data")
    train = load_config(
        TrainConfig,
        REPO / "configs" / "train" / "exact_rbf.yaml",
        ["feature_map=clearances", "holdout_fraction=0.25", "iterations=20", "train_rows=400"],
    )
    run_train(train, root / "data", root / "model")
    return root, collect, summary


def test_a_scene_set_holds_each_scene_of_the_generator(scene_set):
    root, _, summary = scene_set
    scenes = read_scenes(root / "data")
    assert [s.directory.name for s in scenes] == [f"scene-{s:05d}" for s in (3, 4, 5, 6)]
    assert summary.rows == 600 and [len(s.data) for s in scenes] == [150] * 4
    for seed, scene in zip((3, 4, 5, 6), scenes, strict=True):
        config = {**RANDOM, "random": {**RANDOM["random"], "seed": seed}}
        drawn = World.from_config(WorldConfig.model_validate(config))
        assert scene.world.content_hash() == drawn.content_hash()
    # Each scene's rollouts are its own (its collect seed is derived from the scene's index).
    assert not torch.equal(scenes[0].data.inputs[:20], scenes[1].data.inputs[:20])


def test_a_scene_model_holds_out_whole_scenes_and_plans_anywhere(scene_set, tmp_path):
    root, _, _ = scene_set
    model, meta = load_checkpoint(root / "model")
    assert meta.feature_map == "clearances" and meta.scenes == 4 and meta.world_hash is None
    assert meta.num_train == 400 and meta.metrics["holdout_rows"] == 150  # one whole scene
    # A world it never saw (the demo world): no world-hash refusal, features of that world.
    plan = load_config(PlanConfig, REPO / "configs" / "plan" / "ccgp_rrt.yaml")
    world = load_world(plan.world)
    predictor = load_predictor(root / "model", plan, world, linear_robot())
    assert isinstance(predictor.feature_map, ClearanceFeatures)
    assert predictor.feature_map.world is world
    assert CertifiedValidator(predictor, plan.delta).walk is not None  # it plans compiled
    x = torch.tensor([[0.5, 0.5], [5.0, 5.0]], dtype=torch.float64)
    mean, _ = predictor.predict(x)
    far = torch.tensor([[40.0, 40.0]], dtype=torch.float64)  # beyond every obstacle: the map
    assert abs(float(predictor.predict(far)[0]) - float(world.signed_distance(far))) < 0.5
    assert mean.shape == (2,) and predictor.calibration is not None
    with pytest.raises(ConfigError, match="many scenes"):
        load_predictor(
            root / "model", plan.model_copy(update={"inducing": 50}), world, linear_robot()
        )


def test_a_scene_set_refuses_a_model_of_the_state(scene_set, tmp_path):
    root, _, _ = scene_set
    train = load_config(TrainConfig, REPO / "configs" / "train" / "exact_rbf.yaml")
    with pytest.raises(DataError, match="feature_map: clearances"):
        run_train(train, root / "data", tmp_path / "model")


def test_scenes_need_a_world_generator(tmp_path):
    collect = load_config(CollectConfig, REPO / "configs" / "collect" / "linear.yaml", ["scenes=2"])
    with pytest.raises(ConfigError, match="random"):
        run_collect(collect, tmp_path / "data")
    assert not (tmp_path / "data" / "meta.json").exists()


def test_an_interrupted_scene_set_resumes(scene_set, tmp_path):
    """A scene set without its index (the run stopped) is completed by the rerun, which
    recollects nothing already on disk."""
    root, collect, _ = scene_set
    out = tmp_path / "data"
    run_collect(collect, out)
    (out / "meta.json").unlink()
    last = out / "scene-00006"
    kept = {p.name: p.stat().st_mtime_ns for p in last.glob("shard-*")}
    run_collect(collect, out)
    assert json.loads((out / "meta.json").read_text())["format"] == "ccgp_scenes"
    assert {p.name: p.stat().st_mtime_ns for p in last.glob("shard-*")} == kept


@pytest.mark.slow
def test_an_experiment_setup_plans_with_the_model_it_names(scene_set, tmp_path):
    """A setup with `model:` collects and fits nothing: its cells plan with that checkpoint in
    the setup's world (here one the model was never trained in)."""
    root, _, _ = scene_set
    world = write_yaml(
        tmp_path / "world.yaml",
        {"format_version": 1, **RANDOM, "random": {**RANDOM["random"], "seed": 40}},
    )
    config = write_yaml(
        tmp_path / "experiment.yaml",
        {
            "format_version": 1,
            "world": str(world),
            "collect": str(REPO / "configs" / "collect" / "linear.yaml"),
            "train": str(REPO / "configs" / "train" / "exact_rbf.yaml"),
            "setups": [{"name": "shared", "model": str(root / "model")}],
            "planners": [{"name": "CCGP-MP", "planner": "RRT", "time": 5.0}],
            "quick": {"pairs": 1, "trials": 10, "deltas": [0.1]},
            "pair_sampling": {"min_clearance": 0.3, "min_separation": 2.0},
            "workers": 1,
        },
    )
    rows = run_experiment(load_config(ExperimentConfig, config), tmp_path / "out", quick=True)
    assert len(rows) == 1 and rows[0]["solved"], rows
    assert not (tmp_path / "out" / "shared" / "data").exists()


def test_info_describes_a_scene_set_and_its_model(scene_set):
    root, _, _ = scene_set
    text = describe(root / "data")
    assert "scene set of 4 scenes (scene-00003 ... scene-00006)" in text and "rows: 600" in text
    assert "any world (4 scenes)" in describe(root / "model")


def test_train_pools_datasets_of_other_worlds(tmp_path):
    """`ccgp train --data A B`: datasets collected in two world files are two scenes (one held
    out); datasets of another noise are refused, naming the field."""
    dirs = []
    for seed, noise in ((11, 0.1), (12, 0.1), (13, 0.2)):
        config = {**RANDOM, "random": {**RANDOM["random"], "seed": seed}}
        world = write_yaml(tmp_path / f"world{seed}.yaml", {"format_version": 1, **config})
        sets = [f"world={world}", "samples=120", f"robot.motion_noise={noise}"]
        collect = load_config(CollectConfig, REPO / "configs" / "collect" / "linear.yaml", sets)
        run_collect(collect, tmp_path / f"data{seed}")
        dirs.append(tmp_path / f"data{seed}")
    train = load_config(
        TrainConfig,
        REPO / "configs" / "train" / "exact_rbf.yaml",
        ["feature_map=clearances", "iterations=10", "train_rows=null"],
    )
    summary = run_train(train, dirs[:2], tmp_path / "model")
    assert summary.metrics.train_rows == 120 and summary.metrics.holdout_rows == 120
    assert load_checkpoint(tmp_path / "model")[1].scenes == 2
    with pytest.raises(DataError, match="one noise"):
        run_train(train, dirs[1:], tmp_path / "mixed")


@pytest.mark.slow
def test_an_arm_model_pools_scenes_and_plans_in_another(tmp_path):
    """An arm's datasets of two scenes pooled (its base is the same in each, so the fk features
    are): the last given is held out, and the checkpoint plans in a third scene."""
    shelf = yaml.safe_load((REPO / "configs" / "worlds" / "arm3_shelf.yaml").read_text())
    dirs = []
    for shift in (0.0, 0.15, -0.15):
        moved = [
            {**o, "center": [o["center"][0] + shift, *o["center"][1:]]} for o in shelf["obstacles"]
        ]
        world = write_yaml(tmp_path / f"shelf{shift}.yaml", {**shelf, "obstacles": moved})
        collect = load_config(
            CollectConfig,
            REPO / "configs" / "collect" / "arm3.yaml",
            [f"world={world}", "samples=150"],
        )
        run_collect(collect, tmp_path / f"data{shift}")
        dirs.append((tmp_path / f"data{shift}", world))
    train = load_config(
        TrainConfig,
        REPO / "configs" / "train" / "arm3_fk.yaml",
        ["iterations=10", "holdout_fraction=0.5", "holdout_scenes=last", "train_rows=null"],
    )
    summary = run_train(train, [d for d, _ in dirs[:2]], tmp_path / "model")
    assert summary.metrics.train_rows == 150 and summary.metrics.holdout_rows == 150
    held = read_calibration(tmp_path / "model").inputs  # the second scene's, all of them
    torch.testing.assert_close(held, read_dataset(dirs[1][0]).inputs)
    plan = load_config(
        PlanConfig, REPO / "configs" / "plan" / "arm3.yaml", [f"world={dirs[2][1]}", "trials=5"]
    )
    scene = load_world(dirs[2][1])
    predictor = load_predictor(tmp_path / "model", plan, scene, make_robot(plan.robot))
    assert predictor.geometric is not None and predictor.geometric.world is scene


def test_a_frozen_scene_model_moves_to_another_world(scene_set):
    """in_world: the same predictions as freezing the checkpoint in that world anew."""
    root, _, _ = scene_set
    plan = load_config(PlanConfig, REPO / "configs" / "plan" / "ccgp_rrt.yaml")
    first, second = load_world(plan.world), World.from_config(WorldConfig.model_validate(BOXES))
    predictor = load_predictor(root / "model", plan, first, linear_robot())
    moved = in_world(predictor, second, linear_robot())
    fresh = load_predictor(root / "model", plan, second, linear_robot())
    x = torch.rand(300, 2, dtype=torch.float64) * 6
    for a, b in zip(moved.predict(x), fresh.predict(x), strict=True):
        torch.testing.assert_close(a, b)
    assert moved.threshold(0.05) == fresh.threshold(0.05)
    assert predictor.feature_map.world is first  # the original stays where it was
