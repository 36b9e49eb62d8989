"""The Dubins car through the pipeline: collect, train on (x, y, cos, sin) features, plan in
OMPL's DubinsStateSpace, execute; and the certified validator on Dubins curves."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ccgp_torch.gp import load_checkpoint
from ccgp_torch.gp.loading import frozen_predictor
from ccgp_torch.planning.certified import CertifiedValidator
from ccgp_torch.planning.ompl import StateIO
from ccgp_torch.robots.dubins import dubins_curve
from ccgp_torch.worlds import load_world
from tests.helpers import dubins_robot, run_main, write_yaml

pytestmark = pytest.mark.slow  # subprocesses of the CLI, pools, Ray


@pytest.fixture(scope="module")
def dubins_run(tiny_configs, tmp_path_factory):
    root, out = tiny_configs["root"], tmp_path_factory.mktemp("dubins")
    common = {"seed": 4, "world": "../worlds/tiny.yaml"}
    robot = {"kind": "dubins"}
    collect = write_yaml(
        root / "stages" / "dubins_collect.yaml",
        {
            **common,
            "robot": robot,
            "samples": 600,
            "label_state": "true",
            "line_margin": 0.0,
            "robots_per_batch": 20,
            "shard_size": 300,
        },
    )
    train = write_yaml(
        root / "stages" / "dubins_train.yaml",
        {**common, "iterations": 40, "learning_rate": 0.1},
    )
    plan = write_yaml(
        root / "stages" / "dubins_plan.yaml",
        {
            **common,
            "robot": robot,
            "start": [0.5, 0.5, 0.0],
            "goal": [5.5, 5.5, 1.57],
            "delta": 0.1,
            "time": 20.0,
            "goal_threshold": 0.3,
            "trials": 10,
            "field_resolution": 16,
        },
    )
    procs = [
        run_main("collect", str(collect), "--out", str(out / "data")),
        run_main("train", str(train), "--data", str(out / "data"), "--out", str(out / "model")),
        run_main("plan", str(plan), "--checkpoint", str(out / "model"), "--out", str(out / "plan")),
    ]
    return out, procs


def test_dubins_pipeline_plans_and_executes_in_bounds(dubins_run):
    out, procs = dubins_run
    for proc in procs:
        assert proc.returncode == 0, proc.stderr
    _, meta = load_checkpoint(out / "model")
    assert meta.feature_map == "se2" and meta.input_dim == 4 and meta.state_dim == 3
    path = json.loads((out / "plan" / "path.json").read_text())
    states = np.array(path["states"])
    assert states.shape[1] == 3 and path["solved"] and path["min_g"] >= path["threshold_c"]
    dense = np.concatenate(
        [dubins_curve(a, b, 0.5, 0.01) for a, b in zip(states[:-1], states[1:], strict=True)]
    )
    assert np.all(dense[:, :2] >= 0) and np.all(dense[:, :2] <= 6)  # the curves stay in bounds
    execution = json.loads((out / "plan" / "metrics.json").read_text())["execution"]
    assert execution["trials"] == 10


def test_certified_is_sound_on_dubins_curves(dubins_run, tiny_configs):
    from ompl import base as ob

    out, _ = dubins_run
    model, meta = load_checkpoint(out / "model")
    assert meta.prior_mean == "geometric"  # the default: the curve bound has its d_geom term
    world = load_world(tiny_configs["world"])
    predictor = frozen_predictor(out / "model", model, meta, world, dubins_robot())
    validator = CertifiedValidator(predictor, delta=0.1)
    space = ob.DubinsStateSpace(0.5)
    s1, s2, scratch = space.allocState(), space.allocState(), space.allocState()
    io = StateIO(3, 0.5)
    rng = np.random.default_rng(0)
    accepted = rejected = 0
    for _ in range(60):
        a = np.r_[rng.uniform(0, 6, 2), rng.uniform(-np.pi, np.pi)]
        b = np.r_[np.clip(a[:2] + rng.uniform(-1.5, 1.5, 2), 0, 6), rng.uniform(-np.pi, np.pi)]
        io.put(s1, a)
        io.put(s2, b)

        def curve(t):
            out = np.empty((len(t), 3))
            for i, ti in enumerate(t):
                space.interpolate(s1, s2, float(ti), scratch)
                out[i] = io.get(scratch)
            return out

        verdict = validator.check_curve(curve, space.distance(s1, s2), turn_rate=1 / 0.5)
        truth = float(validator.g(dubins_curve(a, b, 0.5, 0.002)).min()) >= validator.c
        assert not (verdict and not truth)  # never accepts a curve that dips below c
        accepted += verdict
        rejected += not verdict
    assert accepted > 5 and rejected > 5


def test_a_steps_prediction_turns_the_short_way_through_pi(dubins_run, tiny_configs):
    """risk.step_probability on SE(2): a step from heading 3.1 to -3.1 turns 0.083 rad through
    pi, not 6.2 rad the other way (through heading 0, facing the box, where the model's
    probability is higher); brute force over the short turn's 9 points."""
    from ccgp_torch.planning.risk import step_probability

    out, _ = dubins_run
    model, meta = load_checkpoint(out / "model")
    world = load_world(tiny_configs["world"])
    predictor = frozen_predictor(out / "model", model, meta, world, dubins_robot())
    waypoints = np.array([[2.2, 3.0, 3.1], [2.2, 3.0, -3.1]])  # 0.2 m left of the box, turning
    t = np.linspace(0.0, 1.0, 9)[:, None]
    short = waypoints[0] + t * np.array([0.0, 0.0, 2 * np.pi - 6.2])
    expected = predictor.collision_probability(*predictor.predict_numpy(short)).max()
    the_long_way = waypoints[0] + t * (waypoints[1] - waypoints[0])
    naive = predictor.collision_probability(*predictor.predict_numpy(the_long_way)).max()
    p = step_probability(predictor, waypoints)
    assert p[1] == pytest.approx(expected, rel=1e-12) and naive != pytest.approx(expected, rel=1e-3)
    assert p[0] == pytest.approx(
        predictor.collision_probability(*predictor.predict_numpy(waypoints[:1]))[0], rel=1e-12
    )
