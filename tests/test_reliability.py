"""Nothing lost, nothing different: SIGKILL mid-collection resumes; one seed, identical bytes."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ccgp_torch.data import read_dataset
from tests.helpers import REPO, run_cli, write_yaml

pytestmark = pytest.mark.slow  # subprocesses of the CLI, pools, Ray


SHARDS = 24


def _collect_config(tiny_configs, tmp_path):
    return write_yaml(
        tmp_path / "stages" / "collect.yaml",
        {
            "seed": 5,
            "world": str(tiny_configs["world"]),
            "samples": SHARDS * 250,
            "shard_size": 250,
            "robots_per_batch": 20,
        },
    )


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_sigkill_midway_then_rerun_equals_an_uninterrupted_run(tiny_configs, tmp_path):
    cfg = _collect_config(tiny_configs, tmp_path)
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ccgp_torch.cli", "collect", str(cfg), "--out", str(killed)],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while len(list(killed.glob("shard-*.safetensors"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = {p.name: (_sha(p), p.stat().st_mtime_ns) for p in killed.glob("shard-*")}
    assert 3 <= len(finished) < SHARDS, "the kill must land midway through the collection"
    assert not (killed / "meta.json").exists()

    assert run_cli("collect", str(cfg), "--out", str(killed)).returncode == 0
    assert run_cli("collect", str(cfg), "--out", str(clean)).returncode == 0
    shards = sorted(p.name for p in killed.glob("shard-*"))
    assert shards == [f"shard-{i:05d}.safetensors" for i in range(SHARDS)]  # none duplicated
    assert not list(killed.glob(".*.tmp"))
    for name, (sha, mtime) in finished.items():  # finished shards kept, not rewritten
        assert (killed / name).stat().st_mtime_ns == mtime and _sha(killed / name) == sha
    for name in shards:
        assert _sha(killed / name) == _sha(clean / name)
    a, b = read_dataset(killed), read_dataset(clean)  # readable, so none is corrupt
    assert len(a) == SHARDS * 250 and a.content_hash() == b.content_hash()


def test_same_seed_gives_bit_identical_dataset_checkpoint_and_plan(tiny_run, tmp_path):
    c, first = tiny_run["configs"], tiny_run["dirs"]
    again = {name: tmp_path / name for name in ("data", "model", "plan")}
    assert run_cli("collect", str(c["collect"]), "--out", str(again["data"])).returncode == 0
    assert (
        run_cli(
            "train", str(c["train"]), "--data", str(again["data"]), "--out", str(again["model"])
        ).returncode
        == 0
    )
    assert (
        run_cli(
            "plan", str(c["plan"]), "--checkpoint", str(again["model"]), "--out", str(again["plan"])
        ).returncode
        == 0
    )
    for name in sorted(p.name for p in first["data"].glob("shard-*")):
        assert _sha(first["data"] / name) == _sha(again["data"] / name)
    assert _sha(first["model"] / "weights.safetensors") == _sha(
        again["model"] / "weights.safetensors"
    )
    path_a = json.loads((first["plan"] / "path.json").read_text())
    path_b = json.loads((again["plan"] / "path.json").read_text())
    path_a.pop("planning_time_s"), path_b.pop("planning_time_s")
    assert path_a == path_b
    exec_a = json.loads((first["plan"] / "metrics.json").read_text())["execution"]
    exec_b = json.loads((again["plan"] / "metrics.json").read_text())["execution"]
    assert exec_a == exec_b


def test_debug_shows_the_traceback_and_plain_mode_does_not(tmp_path):
    bad = write_yaml(tmp_path / "c.yaml", {"world": "nowhere.yaml"})
    plain = run_cli("collect", str(bad), "--out", str(tmp_path / "d"))
    debug = run_cli("--debug", "collect", str(bad), "--out", str(tmp_path / "d"))
    assert plain.returncode == 2 and "Traceback" not in plain.stderr
    assert "nowhere.yaml: file not found" in plain.stderr
    assert debug.returncode != 0 and "Traceback" in debug.stderr
    assert "ConfigError" in debug.stderr and "nowhere.yaml" in debug.stderr


def test_every_subcommand_has_help_with_examples():
    top = run_cli("--help")
    assert top.returncode == 0 and "examples:" in top.stdout
    for command in ("collect", "train", "plan", "evaluate", "report", "info"):
        assert command in top.stdout
        sub = run_cli(command, "--help")
        assert sub.returncode == 0 and "usage: ccgp " + command in sub.stdout


def test_planning_time_budget_bar_shows_the_time_spent():
    import io

    from tqdm import tqdm

    from ccgp_torch.planning.ompl import _budget

    out = io.StringIO()
    bar = tqdm(total=0.3, file=out, mininterval=0)
    done = _budget(0.3, None, None, bar)
    t0 = time.perf_counter()
    while not done():
        time.sleep(0.01)
    assert time.perf_counter() - t0 >= 0.3  # never ends before its budget (how late: benchmarks)
    bar.close()
    assert abs(bar.n - 0.3) < 1e-9 and "0.3/0.3" in out.getvalue()


def test_collection_on_ray_writes_the_pool_shards(tiny_configs, tmp_path):
    import pytest

    pytest.importorskip("ray")
    cfg = write_yaml(
        tmp_path / "collect.yaml",
        {"seed": 2, "world": str(tiny_configs["world"]), "samples": 900, "shard_size": 300},
    )
    pool = run_cli("collect", str(cfg), "--out", str(tmp_path / "pool"), "--workers", "2")
    ray = run_cli(
        "collect", str(cfg), "--out", str(tmp_path / "ray"), "--backend", "ray", "--workers", "2"
    )
    assert pool.returncode == 0 and ray.returncode == 0, ray.stderr
    for i in range(3):
        name = f"shard-{i:05d}.safetensors"
        assert _sha(tmp_path / "pool" / name) == _sha(tmp_path / "ray" / name)
