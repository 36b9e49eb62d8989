"""Helpers the tests share (fixtures live in conftest.py): paths, tiny worlds, the CLI in a
subprocess, robots with overrides, and brute-force truths."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
import yaml

from ccgp_torch.chance import g_value
from ccgp_torch.config import DubinsRobotConfig, LinearRobotConfig
from ccgp_torch.gp import GPPredictor
from ccgp_torch.robots import DubinsRobot, LinearRobot, make_robot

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


def write_yaml(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return path


def run_main(*args: str) -> subprocess.CompletedProcess:
    """`ccgp ARGS` in this process (the CLI's `main`), its output and exit code as a
    CompletedProcess: for tests of messages and exit codes, which need not pay a subprocess's
    seconds of imports (run_cli is for what only a real process shows: tracebacks, leaks,
    signals)."""
    from ccgp_torch.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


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


def rrd_print(rrd: Path) -> str:
    """What `rerun rrd print` says of a recording (its entities and their columns)."""
    rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
    env = {**os.environ, "RERUN_TELEMETRY_ENABLED": "false"}
    return subprocess.run(
        [rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, env=env, check=True
    ).stdout


def rrd_entities(rrd: Path) -> set[str]:
    """The entity paths of a recording."""
    return set(re.findall(r" - (/\S+) - ", rrd_print(rrd)))


def assert_strict_json(root: Path) -> int:
    """Parse every .json file under `root` as strict JSON (no NaN or Infinity, which Python's
    json module reads but the JSON standard forbids); returns how many there were."""

    def reject(constant: str) -> None:
        raise AssertionError(f"{constant} is not JSON")

    files = sorted(root.rglob("*.json"))
    for path in files:
        try:
            json.loads(path.read_text(), parse_constant=reject)
        except AssertionError as exc:
            raise AssertionError(f"{path}: {exc}") from None
    return len(files)


def brute_min_g(predictor: GPPredictor, a, b, count: int = 10_001) -> np.ndarray:
    """min of g over `count` evenly spaced points of each edge (E,), in memory-bounded chunks."""
    a, b = torch.as_tensor(a), torch.as_tensor(b)
    t = torch.linspace(0, 1, count, dtype=torch.float64)[:, None, None]
    chunk = max(1, 200_000 // len(a))
    mins = [g_value(*predictor.predict(a + tc * (b - a))).min(0).values for tc in t.split(chunk)]
    return torch.stack(mins).min(0).values.numpy()


def assert_certified_sound(
    validator, a, b, count: int, min_clear: int = 20, truth: np.ndarray | None = None
) -> np.ndarray:
    """The certified validator's verdicts on edges a -> b against a brute force of `count`
    points per edge (or its result `truth`, computed once for several validators): no false
    accept, nothing undecided, and every clearly valid edge (margin 1e-3) accepted, at least
    `min_clear` of them. Returns the verdicts."""
    verdict = validator.check_edges(a, b)
    if truth is None:
        truth = brute_min_g(validator.predictor, a, b, count=count)
    assert not np.any(verdict & (truth < validator.c - 1e-6)), "false accept"
    assert validator.stats.undecided == 0
    clear = truth >= validator.c + 1e-3
    assert int((verdict & clear).sum()) == int(clear.sum()) > min_clear
    return verdict


def random_edges(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 6, (count, 2))
    return a, np.clip(a + rng.uniform(-1.5, 1.5, (count, 2)), 0, 6)


class PicklePayload:
    """Opens (creates) the file `marker` when unpickled: a pickle that must never be loaded."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def linear_robot(**overrides) -> LinearRobot:
    """The linear robot of LinearRobotConfig's defaults with `overrides`."""
    return make_robot(LinearRobotConfig(**overrides))


def dubins_robot(**overrides) -> DubinsRobot:
    """The Dubins car of DubinsRobotConfig's defaults with `overrides`."""
    return make_robot(DubinsRobotConfig(**overrides))
