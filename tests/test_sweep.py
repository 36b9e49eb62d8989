"""Experiment sweeps: a quick run, its report, resuming, and independence from worker count."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml

from tests.helpers import REPO, assert_strict_json, linear_robot, run_main, write_yaml

pytestmark = pytest.mark.slow  # subprocesses of the CLI, pools, Ray


PLANNERS = [
    {"name": "CCGP-MP", "planner": "RRT", "validator": {"kind": "certified"}, "time": 3.0},
    {"name": "RRT", "planner": "RRT", "validator": {"kind": "geometric"}, "time": 3.0},
    # Budgets far above what the tiny world needs: a plan that stops at its first solution is
    # then the same however loaded the machine is (a timed-out candidate would not be).
    {"name": "LQG-MP", "method": "lqg_mp", "planner": "RRT", "time": 5.0},
    {
        "name": "CCGP-MP (risk)",
        "planner": "RRT",
        "validator": {"kind": "certified"},
        "time": 3.0,
        "budgeted": True,
    },
]


@pytest.fixture(scope="module")
def experiment(tiny_configs, tmp_path_factory):
    root = tiny_configs["root"]
    cfg = write_yaml(
        root / "stages" / "experiment.yaml",
        {
            "seed": 1,
            "world": "../worlds/tiny.yaml",
            "collect": "collect.yaml",
            "train": "train.yaml",
            "planners": PLANNERS,
            "quick": {
                "pairs": 2,
                "trials": 10,
                "deltas": [0.1],
                "risks": [0.3],
                "candidates": 2,
            },
            "pair_sampling": {"min_clearance": 0.3, "min_separation": 3.0},
            "calibration": True,
        },
    )
    out = tmp_path_factory.mktemp("experiment")
    proc = run_main("evaluate", str(cfg), "--out", str(out / "a"), "--quick", "--workers", "1")
    return cfg, out, proc


def _outcomes(directory):
    rows = json.loads((directory / "results.json").read_text())
    timings = {"planning_time_s", "edge_time_ms"}
    for r in rows:
        for step in r.get("allocation", []):
            step.pop("planning_time_s")
    return [{k: v for k, v in r.items() if k not in timings} for r in rows]


def test_quick_experiment_writes_results_and_report(experiment):
    _, out, proc = experiment
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "leaked" not in proc.stderr
    rows = json.loads((out / "a" / "results.json").read_text())
    assert len(rows) == 2 * 4
    assert {r["planner"] for r in rows} == {"CCGP-MP", "RRT", "LQG-MP", "CCGP-MP (risk)"}
    for r in rows:
        if r["solved"]:
            assert r["trials"] == 10 and 0 <= r["success_rate"] <= 1 and r["length"] > 0
            assert 0 <= r["risk_bound"] <= 1  # every path gets the model's bound
        if r["planner"] == "CCGP-MP (risk)":
            assert r["risk"] == 0.3 and r["delta"] is None and r["allocation"]
            assert not r["solved"] or r["risk_bound"] <= 0.3
    report = (out / "a" / "report.md").read_text()
    assert "| main | CCGP-MP | 0.1 | 2 |" in report and "success.png" in report
    assert (out / "a" / "success.png").stat().st_size > 5_000
    summary = json.loads((out / "a" / "summary.json").read_text())
    lqg = next(line for line in summary["lines"] if line["planner"] == "LQG-MP")
    assert lqg["median_edge_time_ms"] is None  # it checks no edges: null, not NaN
    assert "| — |" in report
    assert "## Path risk" in report and "| main | CCGP-MP (risk) | Δ = 0.3 |" in report
    assert (out / "a" / "risk.png").stat().st_size > 5_000
    assert assert_strict_json(out) >= 3


def test_report_writes_an_ompl_log(experiment):
    _, out, _ = experiment
    proc = run_main("report", str(out / "a"), "--ompl-log")
    assert proc.returncode == 0, proc.stderr
    log = (out / "a" / "ompl" / "main.log").read_text()
    assert log.startswith("ccgp_torch version 0\nExperiment main\n") and "CCGP-MP (δ = 0.1)" in log
    assert "ompl_benchmark_statistics" in proc.stdout


def test_resume_keeps_finished_pairs(experiment):
    cfg, out, _ = experiment
    cell = out / "a" / "main" / "cells" / "pair-00000.json"
    before = cell.stat().st_mtime_ns
    proc = run_main("evaluate", str(cfg), "--out", str(out / "a"), "--quick")
    assert proc.returncode == 0, proc.stderr
    assert cell.stat().st_mtime_ns == before


def test_resume_redoes_what_another_config_made(experiment, tmp_path):
    """A changed delta reruns the cells; a changed train setting retrains, reusing the data."""
    cfg, out, _ = experiment
    first = out / "a"
    for part in ("main/data", "main/model", "main/cells"):
        (tmp_path / "b" / part).parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(first / part, tmp_path / "b" / part)
    changed = yaml.safe_load(cfg.read_text())
    changed["quick"]["deltas"] = [0.2]
    changed["setups"] = [{"name": "main", "train_set": ["iterations=10"]}]
    other = write_yaml(cfg.parent / "experiment_changed.yaml", changed)
    data_meta = (tmp_path / "b" / "main" / "data" / "meta.json").read_text()
    proc = run_main("evaluate", str(other), "--out", str(tmp_path / "b"), "--quick")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((tmp_path / "b" / "results.json").read_text())
    assert {r["delta"] for r in rows} == {0.2, None}  # not the cached delta 0.1
    train = yaml.safe_load((tmp_path / "b" / "main" / "model" / "config.yaml").read_text())
    assert train["iterations"] == 10  # retrained with the new setting
    assert (tmp_path / "b" / "main" / "data" / "meta.json").read_text() == data_meta


def test_numbers_do_not_depend_on_worker_count(experiment):
    cfg, out, _ = experiment
    # Same data and model, so only the sweep itself reruns, on two workers.
    _share_model(out / "a", out / "b")
    proc = run_main("evaluate", str(cfg), "--out", str(out / "b"), "--quick", "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    assert _outcomes(out / "a") == _outcomes(out / "b")


def _share_model(source, target):
    (target / "main").mkdir(parents=True)
    for name in ("data", "model"):
        (target / "main" / name).symlink_to(source / "main" / name)


def test_ray_backend_gives_the_pool_numbers(experiment):
    pytest.importorskip("ray")
    cfg, out, _ = experiment
    _share_model(out / "a", out / "ray")
    proc = run_main(
        "evaluate",
        str(cfg),
        "--out",
        str(out / "ray"),
        "--quick",
        "--backend",
        "ray",
        "--workers",
        "2",
    )
    assert proc.returncode == 0, proc.stderr
    assert _outcomes(out / "a") == _outcomes(out / "ray")


def test_calibration_records_match_the_trials(experiment):
    _, out, _ = experiment
    rows = [r for r in json.loads((out / "a" / "results.json").read_text()) if r["solved"]]
    assert rows
    for r in rows:
        c = r["calibration"]
        assert len(c["predicted"]) == len(c["visits"]) == len(c["hits"])
        assert all(0 <= p <= 1 for p in c["predicted"])
        assert all(0 <= h <= v for h, v in zip(c["hits"], c["visits"], strict=True))
        # Every step of every trial tracks exactly one waypoint.
        assert sum(c["visits"]) >= r["trials"] * r["median_steps"] / 2
        step = np.asarray(c["predicted_step"])  # the largest along the step's segment
        assert len(step) == len(c["predicted"]) and (step >= np.asarray(c["predicted"])).all()
        if r["delta"] is not None:  # accepted by the chance constraint along every edge
            assert step.max() <= r["delta"] + 1e-9
    report = (out / "a" / "report.md").read_text()
    assert "## Calibration" in report and (out / "a" / "reliability.png").is_file()


def test_summary_counts_refused_starts_as_unsolved():
    from ccgp_torch.report import summarise

    rows = [
        {"pair": 0, "planner": "CCGP-MP", "delta": 0.01, "solved": False, "error": "start"},
        {
            "pair": 1,
            "planner": "CCGP-MP",
            "delta": 0.01,
            "solved": True,
            "planning_time_s": 0.5,
            "success_rate": 0.9,
            "length": 3.0,
        },
    ]
    (line,) = summarise(rows)
    assert line["solved"] == 0.5 and line["median_success"] == 0.9
    assert line["median_planning_time_s"] == 0.5


def test_gaussian_pairs_keep_clear_and_in_bounds_or_fail_clearly(tiny_configs):
    import numpy as np
    import torch

    from ccgp_torch.config import PairSampling
    from ccgp_torch.errors import ConfigError
    from ccgp_torch.sweep import sample_pairs
    from ccgp_torch.worlds import load_world

    world, robot = load_world(tiny_configs["world"]), linear_robot()
    sampling = PairSampling(
        start_mean=(0.5, 5.5), goal_mean=(5.5, 0.5), min_clearance=0.2, min_separation=4.0
    )
    pairs = np.array(sample_pairs(robot, world, 50, sampling, seed=0))  # (50, 2 ends, 2)
    assert np.all(pairs >= 0) and np.all(pairs <= 6)
    assert np.all(world.signed_distance(torch.as_tensor(pairs)).numpy() >= 0.2)
    assert np.allclose(pairs.mean(0), [[0.5, 5.5], [5.5, 0.5]], atol=0.35)
    assert pairs.tolist() == np.array(sample_pairs(robot, world, 50, sampling, seed=0)).tolist()
    with pytest.raises(ConfigError, match="pair_sampling"):
        sample_pairs(robot, world, 1, PairSampling(min_separation=100.0), seed=0)


def test_a_setup_collecting_with_another_robot_is_refused_before_it_collects(
    tiny_configs, tmp_path
):
    cfg = write_yaml(
        tiny_configs["root"] / "stages" / "noisier.yaml",
        {
            "world": "../worlds/tiny.yaml",
            "collect": "collect.yaml",
            "train": "train.yaml",
            "planners": PLANNERS[:1],
            "setups": [{"name": "noisier", "collect_set": ["robot.motion_noise=0.3"]}],
        },
    )
    proc = run_main("evaluate", str(cfg), "--out", str(tmp_path / "e"), "--quick")
    assert proc.returncode == 2, proc.stderr
    assert "setup 'noisier'" in proc.stderr and "field 'robot.motion_noise' is 0.3" in proc.stderr
    assert not (tmp_path / "e" / "noisier" / "data").exists()


def test_setups_override_the_stage_configs(tiny_configs):
    from ccgp_torch.config import CollectConfig, load_config

    cfg = load_config(CollectConfig, tiny_configs["collect"], ["label_state=true"])
    assert cfg.label_state == "true"  # YAML's boolean true means the true state here


@pytest.mark.parametrize(
    "path", sorted((REPO / "configs" / "experiments").glob("*.yaml")), ids=lambda p: p.stem
)
def test_shipped_experiments_and_their_stage_configs_validate(path):
    """Every shipped experiment, with each setup's world and overrides, loads (no stale field)."""
    from ccgp_torch.config import (
        CollectConfig,
        ExperimentConfig,
        TrainConfig,
        load_config,
        robot_differences,
    )
    from ccgp_torch.worlds import load_world

    config = load_config(ExperimentConfig, path)
    assert config.quick.pairs <= 2 and config.quick.trials <= 20  # a quick run stays quick
    for setup in config.setups:
        world = setup.world or config.world
        load_world(world)
        collect = load_config(CollectConfig, config.collect, [f"world={world}", *setup.collect_set])
        assert robot_differences(collect.robot, config.robot) == []  # its models plan
        load_config(TrainConfig, config.train, [f"world={world}", *setup.train_set])


def test_arm_experiment_samples_configurations_and_compares_kernels(tmp_path):
    """An arm sweep: pairs in joint space, clear of the scene, one setup per kernel."""
    import numpy as np
    import torch

    from ccgp_torch.config import ArmRobotConfig, PairSampling
    from ccgp_torch.robots import make_robot
    from ccgp_torch.sweep import sample_pairs
    from ccgp_torch.worlds import load_world

    robot, world = make_robot(ArmRobotConfig()), load_world(REPO / "configs/worlds/arm3_shelf.yaml")
    sampling = PairSampling(min_clearance=0.1, min_separation=2.0)
    pairs = np.array(sample_pairs(robot, world, 20, sampling, seed=0))  # (20, 2 ends, 3 joints)
    bounds = robot.state_bounds(world)
    assert pairs.shape == (20, 2, 3)
    assert np.all(pairs >= bounds[:, 0]) and np.all(pairs <= bounds[:, 1])
    assert np.all(robot.clearance(world, torch.as_tensor(pairs)).numpy() >= 0.1)
    assert np.all(np.linalg.norm(pairs[:, 1] - pairs[:, 0], axis=-1) >= 2.0)

    experiments = REPO / "configs" / "experiments"
    cfg = write_yaml(
        tmp_path / "arm.yaml",
        {
            **yaml.safe_load((experiments / "arm3_kernels.yaml").read_text()),
            "world": str(REPO / "configs/worlds/arm3_shelf.yaml"),
            "collect": str(REPO / "configs/collect/arm3.yaml"),
            "train": str(REPO / "configs/train/arm3_fk.yaml"),
            "setups": [
                {"name": "fk", "collect_set": ["samples=400"], "train_set": ["iterations=20"]},
                {
                    "name": "rbf",
                    "collect_set": ["samples=400"],
                    "train_set": ["iterations=20", "kernel=rbf"],
                },
            ],
            "quick": {"pairs": 1, "trials": 5, "deltas": [0.05]},
        },
    )
    proc = run_main(
        "evaluate", str(cfg), "--out", str(tmp_path / "out"), "--quick", "--workers", "1"
    )
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((tmp_path / "out" / "results.json").read_text())
    assert {(r["setup"], r["planner"]) for r in rows} == {
        (s, p) for s in ("fk", "rbf") for p in ("CCGP-MP", "RRT")
    }
    kernels = {
        s: json.loads((tmp_path / "out" / s / "model" / "meta.json").read_text())["kernel"]
        for s in ("fk", "rbf")
    }
    assert kernels == {"fk": "fk", "rbf": "rbf"}


def test_a_sweep_cell_equals_ccgp_plan_with_the_same_settings(experiment, tiny_configs, tmp_path):
    """One pair through both entry points: the sweep's row and `ccgp plan` run with the pair's
    seed (ccgp_torch.seeds) and the planner's settings give the same path and executions."""
    from ccgp_torch.config import PlanConfig, load_config
    from ccgp_torch.seeds import derive
    from ccgp_torch.stages import run_plan

    _, out, proc = experiment
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "a" / "results.json").read_text())
    row = next(r for r in rows if r["planner"] == "CCGP-MP" and r["pair"] == 0 and r["solved"])
    overrides = [
        f"seed={derive(1, 0)}",
        f"start={row['start']}",
        f"goal={row['goal']}",
        "delta=0.1",
        "planner=RRT",
        "time=3.0",
        "validator.kind=certified",
        "trials=10",
    ]
    config = load_config(PlanConfig, tiny_configs["plan"], overrides)
    run_plan(config, out / "a" / "main" / "model", tmp_path / "plan")
    path = json.loads((tmp_path / "plan" / "path.json").read_text())
    execution = json.loads((tmp_path / "plan" / "metrics.json").read_text())["execution"]
    assert path["states"] == row["states"]
    # g's last bits depend on BLAS's thread count (this process vs a one-thread sweep worker).
    assert path["min_g"] == pytest.approx(row["min_g"], abs=1e-12)
    assert execution["successes"] == row["successes"] and execution["trials"] == row["trials"]
    assert execution["collisions"] == row["collisions"]


def test_every_planner_setting_of_a_sweep_reaches_its_plan_config(tmp_path):
    """No field is honoured by `ccgp plan` and ignored by a sweep: every PlannerSettings field
    of a planner, and the experiment's robot, goal region and spacing, reach the plan config."""
    from ccgp_torch.config import ExperimentConfig, PlannerSettings, PlannerSpec

    spec = PlannerSpec(
        name="x",
        planner="RRTstar",
        time=1.5,
        range=0.7,
        validator={"kind": "dense", "spacing": 0.05},
        variance="latent",
        device="auto",
    )
    config = ExperimentConfig(
        world=tmp_path / "w.yaml",
        collect=tmp_path / "c.yaml",
        train=tmp_path / "t.yaml",
        planners=(spec,),
        goal_threshold=0.2,
        waypoint_spacing=0.3,
        robot={"kind": "linear", "motion_noise": 0.05},
    )
    plan = config.plan_config(spec, tmp_path / "w.yaml", (1.0, 1.0), (5.0, 5.0), 7, 0.02, 30)
    for name in PlannerSettings.model_fields:
        assert getattr(plan, name) == getattr(spec, name), name
    assert (plan.seed, plan.delta, plan.trials, plan.goal_threshold) == (7, 0.02, 30, 0.2)
    assert plan.robot == config.robot and plan.waypoint_spacing == 0.3
