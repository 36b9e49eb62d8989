"""Shared fixtures: a tiny world and one tiny collect -> train -> plan run, made once."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
import yaml

REPO = Path(__file__).resolve().parents[1]

TINY_WORLD = {
    "format_version": 1,
    "bounds": [[0.0, 6.0], [0.0, 6.0]],
    "robot_radius": 0.1,
    "obstacles": [
        {"type": "box", "center": [3.0, 3.0], "size": [1.0, 1.0]},
        {"type": "circle", "center": [1.5, 4.5], "radius": 0.5},
    ],
}


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


def write_yaml(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return path


def run_cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """Run `python -m ccgp_torch.cli ARGS` in a subprocess (so stderr and exit codes are real)."""
    env = {**os.environ, "RERUN_TELEMETRY_ENABLED": "false"}
    return subprocess.run(
        [sys.executable, "-m", "ccgp_torch.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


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
