"""End to end through the CLI on a tiny world: collect -> train -> plan, and what it wrote."""

from __future__ import annotations

import json
import re

import gpytorch
import numpy as np
import pytest
import torch

from ccgp_torch.chance import g_value, threshold
from ccgp_torch.data import read_dataset
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.polylines import densify
from ccgp_torch.worlds import load_world
from tests.helpers import assert_strict_json, rrd_print, run_cli, run_main

pytestmark = pytest.mark.slow  # subprocesses of the CLI, pools, Ray


def test_every_stage_succeeds_with_a_clean_stderr(tiny_run):
    for name, proc in tiny_run["procs"].items():
        assert proc.returncode == 0, f"{name} failed:\n{proc.stderr}"
        assert "Traceback" not in proc.stderr and "leaked" not in proc.stderr, proc.stderr
        assert proc.stdout.startswith(f"{name}:")


def test_dataset_has_the_requested_rows_and_world(tiny_run):
    data = read_dataset(tiny_run["dirs"]["data"])
    assert len(data) == 400 and data.inputs.shape == (400, 2)
    assert [s.rows for s in data.meta.shards] == [150, 150, 100]
    assert (
        data.meta.label_state == "true"
        and data.meta.label == "state"
        and len(data.meta.world_hash) == 64
    )
    assert (data.distances < 0).any() and (data.distances > 0).any()


def test_plan_is_solved_and_safe_by_gpytorchs_own_predictions(tiny_run):
    path = json.loads((tiny_run["dirs"]["plan"] / "path.json").read_text())
    assert path["solved"] and not path["approximate"] and path["planner"] == "RRT"
    assert set(path) >= {"states", "delta", "min_g", "planning_time_s", "length"}
    states = np.array(path["states"])
    np.testing.assert_allclose(states[0], [0.5, 0.5])
    assert np.linalg.norm(states[-1] - [5.5, 5.5]) <= 0.05
    assert np.all((states >= 0) & (states <= 6))
    np.testing.assert_allclose(
        np.linalg.norm(np.diff(states, axis=0), axis=1).sum(), path["length"]
    )
    # Independent check: GPyTorch's own predictive distribution of the residual d - d_geom
    # (the default geometric prior mean) plus the world's exact distance, along the path.
    model, meta = load_checkpoint(tiny_run["dirs"]["model"])
    assert (meta.prior_mean, meta.calibration) == ("geometric", "conformal")
    points = torch.as_tensor(densify(states, 0.005))
    with torch.no_grad(), gpytorch.settings.max_cholesky_size(10_000):
        pred = model.likelihood(model(points))
    world = load_world(tiny_run["configs"]["world"])
    g = g_value(pred.mean + world.signed_distance(points), pred.variance)
    # Every edge was certified (the default validator), so g >= c holds between the samples
    # too; c is the conformal quantile of delta = 0.1 (the Gaussian erfinv(0.8) is another).
    assert path["threshold_c"] != threshold(0.1)
    assert float(g.min()) >= path["threshold_c"] - 1e-6
    assert abs(float(g.min()) - path["min_g"]) < 1e-6
    metrics = json.loads((tiny_run["dirs"]["plan"] / "metrics.json").read_text())
    assert metrics["validator"] == "certified" and metrics["validator_stats"]["undecided"] == 0
    execution = metrics["execution"]
    assert execution["trials"] == 100 and 0.0 <= execution["success_rate"] <= 1.0
    assert (
        execution["success_rate"] + execution["collision_rate"] >= execution["reached_rate"] - 1e-9
    )
    assert metrics["validator_stats"]["edges"] >= metrics["motion_checks"] > 0
    # The executions' path failure and its Clopper-Pearson bound are in path.json.
    assert path["risk_mc"] == pytest.approx(1 - execution["success_rate"])
    assert path["risk_mc"] <= path["risk_mc_upper"] <= 1


def test_recording_holds_the_scene_tree_and_path(tiny_run):
    printed = rrd_print(tiny_run["dirs"]["plan"] / "plan.rrd")
    entities = set(re.findall(r" - (/\S+) - ", printed))
    expected = {
        "/world/obstacles/boxes",
        "/world/obstacles/circles",
        "/world/bounds",
        "/gp/g_field",
        "/plan/tree",
        "/plan/path",
        "/plan/start",
        "/plan/goal",
    }
    assert expected <= entities, printed
    assert re.search(r"/plan/path - data columns: \[[^\]]*LineStrips2D:colors", printed)
    executions = json.loads((tiny_run["dirs"]["plan"] / "metrics.json").read_text())["execution"]
    assert "/eval/trials/0" in entities
    assert ("/eval/collisions" in entities) == (executions["collision_rate"] > 0)


def test_run_directories_hold_their_resolved_configs(tiny_run):
    for d in tiny_run["dirs"].values():
        assert (d / "config.yaml").is_file() and (d / "metrics.json").is_file()
    assert (tiny_run["dirs"]["plan"] / "plan.png").stat().st_size > 10_000
    assert assert_strict_json(tiny_run["dirs"]["data"].parent) >= 6


def test_collection_is_bit_identical_for_a_seed(tiny_run, tmp_path):
    proc = run_cli("collect", str(tiny_run["configs"]["collect"]), "--out", str(tmp_path / "d"))
    assert proc.returncode == 0, proc.stderr
    for name in ("shard-00000.safetensors", "shard-00002.safetensors"):
        assert (tmp_path / "d" / name).read_bytes() == (
            tiny_run["dirs"]["data"] / name
        ).read_bytes()


def test_info_describes_datasets_and_checkpoints(tiny_run, tmp_path):
    proc = run_main("info", str(tiny_run["dirs"]["data"]))
    assert proc.returncode == 0 and "rows: 400 in 3 shard(s)" in proc.stdout, proc.stderr
    proc = run_main("info", str(tiny_run["dirs"]["model"]))
    assert proc.returncode == 0 and "exact GP, kernel rbf" in proc.stdout, proc.stderr
    assert "held-out: RMSE" in proc.stdout
    meta = json.loads((tiny_run["dirs"]["model"] / "meta.json").read_text())
    assert f"label: {meta['label']}, calibration: " in proc.stdout
    mean = "prior mean: constant (learned)" if meta["prior_mean"] == "constant" else "geometric"
    assert mean in proc.stdout and ("constant mean" in proc.stdout) == ("learned" in mean)
    proc = run_main("info", str(tmp_path))
    assert proc.returncode == 1
    assert "neither a ccgp_torch dataset, scene set nor checkpoint" in proc.stderr
