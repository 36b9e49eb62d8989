"""Bad input gets one readable message naming the file and field, and a non-zero exit."""

from __future__ import annotations

import json
import pickle
import shutil

import pytest

from ccgp_torch.data import read_dataset
from ccgp_torch.errors import CheckpointError, DataError
from ccgp_torch.gp import load_checkpoint
from tests.helpers import PicklePayload, rrd_entities, run_main, write_yaml

pytestmark = pytest.mark.slow  # subprocesses of the CLI, pools, Ray


def assert_clean_error(proc, code: int, *needles: str) -> None:
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error: ")
    for needle in needles:
        assert needle in proc.stderr, proc.stderr


def test_unknown_and_out_of_range_fields_name_file_and_field(tiny_run, tmp_path):
    cfg = tiny_run["configs"]["plan"]
    ckpt, out = str(tiny_run["dirs"]["model"]), str(tmp_path / "p")
    proc = run_main("plan", str(cfg), "--checkpoint", ckpt, "--out", out, "--set", "deltaa=0.1")
    assert_clean_error(proc, 2, str(cfg), "field 'deltaa'", "unknown field")
    proc = run_main("plan", str(cfg), "--checkpoint", ckpt, "--out", out, "--delta", "0.7")
    assert_clean_error(proc, 2, "--delta 0.7: ", "less than 0.5")
    proc = run_main("plan", str(cfg), "--checkpoint", ckpt, "--out", out, "--set", "validator.tl=1")
    assert_clean_error(proc, 2, "field 'validator.tl'", "unknown field")
    proc = run_main("plan", str(cfg), "--checkpoint", ckpt, "--out", out, "--set", "nokey")
    assert_clean_error(proc, 2, "key=value")


def test_bad_collect_config_and_missing_world(tiny_configs, tmp_path):
    bad = write_yaml(tmp_path / "c.yaml", {"world": "nowhere.yaml", "samples": 0})
    proc = run_main("collect", str(bad), "--out", str(tmp_path / "d"))
    assert_clean_error(proc, 2, "field 'samples'", "greater than 0")
    bad = write_yaml(tmp_path / "c2.yaml", {"world": "nowhere.yaml"})
    proc = run_main("collect", str(bad), "--out", str(tmp_path / "d"))
    assert_clean_error(proc, 2, "nowhere.yaml", "file not found")


def test_a_bad_flag_value_names_the_flag_exits_2_and_speaks_of_this_robot(tiny_run, tmp_path):
    cfg, ckpt = str(tiny_run["configs"]["plan"]), str(tiny_run["dirs"]["model"])
    plan = ("plan", cfg, "--checkpoint", ckpt, "--out", str(tmp_path))
    proc = run_main(*plan, "--start", "3", "3")
    assert_clean_error(proc, 2, "--start 3 3: ", "chance constraint")
    proc = run_main(*plan, "--goal", "9", "1")
    assert_clean_error(proc, 2, "--goal 9 1: ", "outside the world bounds")
    assert "joint" not in proc.stderr
    proc = run_main(*plan, "--start", "1")
    assert_clean_error(proc, 2, "--start 1: 1 value, but this linear robot's states have 2")
    proc = run_main(*plan, "--planner", "RTT")
    assert_clean_error(proc, 2, "--planner RTT: unknown OMPL planner 'RTT'", "RRTstar")


def test_a_failed_plan_says_so_in_every_output(tiny_run, tmp_path):
    cfg, ckpt = str(tiny_run["configs"]["plan"]), str(tiny_run["dirs"]["model"])
    out = tmp_path / "failed"
    proc = run_main("plan", cfg, "--checkpoint", ckpt, "--out", str(out), "--set", "edges=2")
    assert proc.returncode == 3 and proc.stderr.startswith("error: "), proc.stderr
    assert "Error:" not in proc.stderr and "or 2 edge checks" in proc.stderr
    for name in ("path.json", "metrics.json"):
        record = json.loads((out / name).read_text())
        assert record["solved"] is False, name
    assert record["execution"] is None  # nothing to execute
    assert (out / "plan.png").stat().st_size > 10_000
    assert {"/plan/tree", "/plan/goal", "/plan/start"} <= rrd_entities(out / "plan.rrd")


def test_checkpoint_from_another_world_is_refused(tiny_run, tmp_path):
    world = tiny_run["configs"]["world"]
    other = write_yaml(tmp_path / "worlds" / "tiny.yaml", {"bounds": [[0, 6], [0, 6]]})
    cfg = write_yaml(
        tmp_path / "stages" / "plan.yaml",
        {"world": "../worlds/tiny.yaml", "start": [1, 1], "goal": [5, 5]},
    )
    assert other != world
    proc = run_main(
        "plan",
        str(cfg),
        "--checkpoint",
        str(tiny_run["dirs"]["model"]),
        "--out",
        str(tmp_path / "p"),
    )
    assert_clean_error(proc, 1, "meta.json", "world_hash")


def test_checkpoint_of_another_robot_and_world_names_both_sides_of_both(tiny_run, tmp_path):
    ckpt = tmp_path / "ckpt"
    shutil.copytree(tiny_run["dirs"]["model"], ckpt)
    meta = json.loads((ckpt / "meta.json").read_text())
    (ckpt / "meta.json").write_text(json.dumps({**meta, "robot": "dubins"}))
    cfg = str(tiny_run["configs"]["plan"])
    proc = run_main("plan", cfg, "--checkpoint", str(ckpt), "--out", str(tmp_path / "p"))
    assert_clean_error(proc, 1, "meta.json", "the dubins robot", "the linear robot")
    write_yaml(tmp_path / "worlds" / "other.yaml", {"bounds": [[0, 6], [0, 6]]})
    other = write_yaml(
        tmp_path / "stages" / "plan.yaml",
        {"world": "../worlds/other.yaml", "start": [1, 1], "goal": [5, 5]},
    )
    proc = run_main("plan", str(other), "--checkpoint", str(ckpt), "--out", str(tmp_path / "p"))
    trained_in = meta["world"]
    assert_clean_error(proc, 1, "the dubins robot", trained_in, "other.yaml", "world hash")


def test_a_robot_with_other_noise_or_controller_is_refused_naming_both_values(tiny_run, tmp_path):
    cfg, ckpt = str(tiny_run["configs"]["plan"]), str(tiny_run["dirs"]["model"])
    trained = json.loads((tiny_run["dirs"]["model"] / "meta.json").read_text())["robot_config"]
    plan = ("plan", cfg, "--checkpoint", ckpt, "--out", str(tmp_path / "p"), "--set", "trials=0")
    noise = 2 * trained["motion_noise"]
    proc = run_main(*plan, "--set", f"robot.motion_noise={noise}")
    assert_clean_error(
        proc,
        1,
        "meta.json",
        f"field 'robot.motion_noise': it was trained with {trained['motion_noise']!r}, "
        f"the plan config has {noise!r}",
    )
    assert proc.stderr.count("\n") == 1 and "other_robot: warn" in proc.stderr  # one line
    proc = run_main(*plan, "--set", "robot.control_limit=0.3", "--set", "robot.state_weight=1")
    assert_clean_error(proc, 1, "field 'robot.control_limit'", "field 'robot.state_weight'")
    # How an execution ends does not change what its steps meet: the model still applies.
    proc = run_main(*plan, "--set", "robot.max_steps=99", "--set", "robot.goal_tolerance=0.4")
    assert proc.returncode == 0, proc.stderr
    assert "robot_differences" not in json.loads((tmp_path / "p" / "path.json").read_text())
    # To study a misspecified model: plan anyway, warn, and record it.
    proc = run_main(*plan, "--set", f"robot.motion_noise={noise}", "--set", "other_robot=warn")
    assert proc.returncode == 0, proc.stderr
    assert "warning: the model was trained with robot.motion_noise" in proc.stderr
    record = json.loads((tmp_path / "p" / "path.json").read_text())["robot_differences"]
    assert record == [
        {"field": "motion_noise", "trained": trained["motion_noise"], "planned": noise}
    ]


def test_corrupt_datasets_raise_data_error(tiny_run, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(tiny_run["dirs"]["data"], data)
    (data / "shard-00001.safetensors").write_bytes(b"\x00" * 40)
    with pytest.raises(DataError, match="shard-00001.safetensors"):
        read_dataset(data)
    (data / "meta.json").write_text("{not json")
    with pytest.raises(DataError, match="meta.json: not valid JSON"):
        read_dataset(data)
    with pytest.raises(DataError, match="no such dataset"):
        read_dataset(tmp_path / "missing")
    (data / "meta.json").write_text(
        json.dumps({"format": "ccgp_dataset", "format_version": 1, "shards": []})
    )
    with pytest.raises(DataError, match="no rows"):
        read_dataset(data)


def test_corrupt_and_foreign_checkpoints_raise_checkpoint_error(tiny_run, tmp_path):
    ckpt = tmp_path / "ckpt"
    shutil.copytree(tiny_run["dirs"]["model"], ckpt)
    meta = json.loads((ckpt / "meta.json").read_text())
    (ckpt / "meta.json").write_text(json.dumps({**meta, "format_version": 99}))
    with pytest.raises(CheckpointError, match="format_version"):
        load_checkpoint(ckpt)
    (ckpt / "meta.json").write_text(json.dumps({**meta, "kernel": "matern"}))
    with pytest.raises(CheckpointError, match="field 'kernel'"):
        load_checkpoint(ckpt)
    (ckpt / "meta.json").write_text(json.dumps(meta))
    weights = (ckpt / "weights.safetensors").read_bytes()
    (ckpt / "weights.safetensors").write_bytes(weights[: len(weights) // 2])
    with pytest.raises(CheckpointError, match="weights.safetensors"):
        load_checkpoint(ckpt)


def test_a_pickle_payload_is_refused_without_running(tiny_run, tmp_path):
    ckpt = tmp_path / "ckpt"
    shutil.copytree(tiny_run["dirs"]["model"], ckpt)
    marker = tmp_path / "pwned"
    (ckpt / "weights.safetensors").write_bytes(pickle.dumps(PicklePayload(str(marker))))
    with pytest.raises(CheckpointError):
        load_checkpoint(ckpt)
    assert not marker.exists()
