"""Shared fixtures: a tiny world and one tiny collect -> train -> plan run, made once."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from tests.helpers import TINY_WORLD, run_cli, write_yaml

# Under pytest-xdist each worker has a core of its own: torch's default (every core) would run
# two workers' BLAS on each core, which on 2 cores is slower than one thread each.
if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


@pytest.fixture(scope="session")
def tiny_configs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("configs")
    write_yaml(root / "worlds" / "tiny.yaml", TINY_WORLD)
    common = {"format_version": 1, "seed": 3, "world": "../worlds/tiny.yaml"}
    return {
        "root": root,
        "world": root / "worlds" / "tiny.yaml",
        "collect": write_yaml(
            root / "stages" / "collect.yaml",
            {**common, "samples": 400, "shard_size": 150, "robots_per_batch": 40},
        ),
        "train": write_yaml(
            root / "stages" / "train.yaml", {**common, "iterations": 40, "learning_rate": 0.1}
        ),
        "plan": write_yaml(
            root / "stages" / "plan.yaml",
            {
                **common,
                "start": [0.5, 0.5],
                "goal": [5.5, 5.5],
                "delta": 0.1,
                "time": 5.0,
                "field_resolution": 32,
            },
        ),
    }


@pytest.fixture(scope="session")
def tiny_run(tiny_configs, tmp_path_factory) -> dict:
    """One end-to-end run through the CLI; each stage's CompletedProcess and its directory."""
    out = tmp_path_factory.mktemp("run")
    c = tiny_configs
    dirs = {"data": out / "data", "model": out / "model", "plan": out / "plan"}
    procs = {
        "collect": run_cli("collect", str(c["collect"]), "--out", str(dirs["data"])),
    }
    procs["train"] = run_cli(
        "train", str(c["train"]), "--data", str(dirs["data"]), "--out", str(dirs["model"])
    )
    procs["plan"] = run_cli(
        "plan", str(c["plan"]), "--checkpoint", str(dirs["model"]), "--out", str(dirs["plan"])
    )
    return {"procs": procs, "dirs": dirs, "configs": c}
