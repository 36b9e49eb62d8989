"""Property and fuzz tests (hypothesis): parsers raise only the toolkit's errors; the signed
distance is 1-Lipschitz, has the right sign, and mirrors with the world."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ccgp_torch.config import (
    CollectConfig,
    ExperimentConfig,
    PlanConfig,
    TrainConfig,
    WorldConfig,
    load_config,
    validate_config,
)
from ccgp_torch.data import read_dataset
from ccgp_torch.errors import CheckpointError, ConfigError, DataError
from ccgp_torch.gp import load_checkpoint
from ccgp_torch.worlds import World
from tests.helpers import PicklePayload

SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
MODELS = [WorldConfig, CollectConfig, TrainConfig, PlanConfig, ExperimentConfig]
FIELDS = sorted({name for m in MODELS for name in m.model_fields} | {"type", "center", "size"})

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.sampled_from(FIELDS), inner),
    max_leaves=12,
)
mappings = st.dictionaries(st.sampled_from(FIELDS) | st.text(max_size=8), values, max_size=8)


@SETTINGS
@given(model=st.sampled_from(MODELS), data=mappings)
def test_any_mapping_validates_or_raises_config_error(model, data):
    try:
        validate_config(model, data, "fuzz.yaml", Path("/nonexistent"))
    except ConfigError as exc:
        assert str(exc).startswith("fuzz.yaml: invalid configuration")


@SETTINGS
@given(model=st.sampled_from(MODELS), text=st.text(max_size=200))
def test_any_text_file_loads_or_raises_config_error(model, text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.yaml"
        path.write_text(text)
        try:
            load_config(model, path)
        except ConfigError as exc:
            assert str(path) in str(exc)


# --------------------------------------------------------------------------- worlds
coords = st.floats(-5, 5, allow_nan=False)
sizes = st.floats(0.05, 3, allow_nan=False)
boxes = st.builds(
    lambda c, s: {"type": "box", "center": list(c), "size": list(s)},
    st.tuples(coords, coords),
    st.tuples(sizes, sizes),
)
circles = st.builds(
    lambda c, r: {"type": "circle", "center": list(c), "radius": r},
    st.tuples(coords, coords),
    sizes,
)
worlds = st.builds(
    lambda obstacles, radius: {
        "bounds": [[-6.0, 6.0], [-6.0, 6.0]],
        "robot_radius": radius,
        "obstacles": obstacles,
    },
    st.lists(boxes | circles, min_size=1, max_size=6),
    st.floats(0, 0.5, allow_nan=False),
)
points = st.lists(st.tuples(coords, coords), min_size=1, max_size=20).map(
    lambda p: torch.tensor(p, dtype=torch.float64)
)


def _world(data: dict) -> World:
    return World.from_config(WorldConfig.model_validate(data))


def _inside(data: dict, x: torch.Tensor) -> torch.Tensor:
    """Brute-force point-in-obstacle test, straight from the obstacle specs."""
    hit = torch.zeros(len(x), dtype=torch.bool)
    for o in data["obstacles"]:
        c = torch.tensor(o["center"])
        if o["type"] == "box":
            hit |= ((x - c).abs() < torch.tensor(o["size"]) / 2).all(-1)
        else:
            hit |= (x - c).norm(dim=-1) < o["radius"]
    return hit


@SETTINGS
@given(data=worlds)
def test_world_yaml_round_trips(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "w.yaml"
        path.write_text(yaml.safe_dump(data))
        assert load_config(WorldConfig, path) == WorldConfig.model_validate(data)
        assert (
            _world(data).content_hash()
            == World.from_config(load_config(WorldConfig, path)).content_hash()
        )


@SETTINGS
@given(data=worlds, a=points, b=points)
def test_signed_distance_is_1_lipschitz(data, a, b):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    world = _world(data)
    gap = (world.signed_distance(a) - world.signed_distance(b)).abs()
    assert torch.all(gap <= (a - b).norm(dim=-1) + 1e-9)


@SETTINGS
@given(data=worlds, x=points)
def test_signed_distance_sign_matches_inside_outside(data, x):
    d = _world({**data, "robot_radius": 0.0}).signed_distance(x)
    inside = _inside(data, x)
    clear = d.abs() > 1e-9  # points on a boundary may go either way
    assert torch.equal((d < 0)[clear], inside[clear])
    # The robot disc of radius r shifts the distance by exactly r.
    r = data["robot_radius"]
    assert torch.allclose(_world(data).signed_distance(x), d - r, atol=1e-12)


@SETTINGS
@given(data=worlds, x=points)
def test_signed_distance_mirrors_with_the_world(data, x):
    mirrored = {
        **data,
        "obstacles": [
            {**o, "center": [-o["center"][0], o["center"][1]]} for o in data["obstacles"]
        ],
    }
    flip = torch.tensor([-1.0, 1.0], dtype=torch.float64)
    assert torch.allclose(
        _world(data).signed_distance(x), _world(mirrored).signed_distance(x * flip), atol=1e-12
    )


# --------------------------------------------------------------------------- mutated files
def _mutate(blob: bytes, kind: str, where: float, byte: int) -> bytes:
    i = int(where * max(len(blob) - 1, 0))
    if kind == "truncate":
        return blob[:i]
    if kind == "flip":
        return blob[:i] + bytes([blob[i] ^ (byte or 1)]) + blob[i + 1 :] if blob else blob
    return blob[:i] + bytes([byte]) * 64 + blob[i:]  # insert


mutations = st.tuples(
    st.sampled_from(["truncate", "flip", "insert"]),
    st.floats(0, 1),
    st.integers(0, 255),
)


@pytest.fixture(scope="module")
def dataset_and_checkpoint(tiny_run):
    return tiny_run["dirs"]["data"], tiny_run["dirs"]["model"]


@pytest.mark.slow
@SETTINGS
@given(which=st.sampled_from(["meta.json", "shard-00000.safetensors"]), mutation=mutations)
def test_mutated_datasets_raise_only_data_error(dataset_and_checkpoint, which, mutation):
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        shutil.copytree(dataset_and_checkpoint[0], data)
        (data / which).write_bytes(_mutate((data / which).read_bytes(), *mutation))
        with contextlib.suppress(DataError):
            read_dataset(data)


@pytest.mark.slow
@SETTINGS
@given(which=st.sampled_from(["meta.json", "weights.safetensors"]), mutation=mutations)
def test_mutated_checkpoints_raise_only_checkpoint_error(dataset_and_checkpoint, which, mutation):
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / "model"
        shutil.copytree(dataset_and_checkpoint[1], ckpt)
        (ckpt / which).write_bytes(_mutate((ckpt / which).read_bytes(), *mutation))
        with contextlib.suppress(CheckpointError):
            load_checkpoint(ckpt)


@SETTINGS
@given(
    key=st.sampled_from(["format", "format_version", "input_dim", "num_train", "dtype"]),
    value=scalars,
)
@pytest.mark.slow
def test_checkpoint_meta_with_wrong_values_raises_checkpoint_error(
    dataset_and_checkpoint, key, value
):
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / "model"
        shutil.copytree(dataset_and_checkpoint[1], ckpt)
        meta = json.loads((ckpt / "meta.json").read_text())
        (ckpt / "meta.json").write_text(json.dumps({**meta, key: value}))
        with contextlib.suppress(CheckpointError):
            load_checkpoint(ckpt)


@pytest.mark.slow
def test_a_torch_save_payload_as_a_dataset_shard_is_refused_without_running(
    dataset_and_checkpoint, tmp_path
):
    data = tmp_path / "data"
    shutil.copytree(dataset_and_checkpoint[0], data)
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"inputs": PicklePayload(str(marker))}, buf)
    (data / "shard-00000.safetensors").write_bytes(buf.getvalue())
    with pytest.raises(DataError, match="shard-00000"):
        read_dataset(data)
    assert not marker.exists()


@pytest.mark.slow
def test_distances_in_mutated_shards_stay_finite_or_are_refused(dataset_and_checkpoint, tmp_path):
    """A NaN written into a shard (a valid safetensors file) is caught by the reader."""
    from safetensors.torch import load_file, save_file

    data = tmp_path / "data"
    shutil.copytree(dataset_and_checkpoint[0], data)
    shard = data / "shard-00000.safetensors"
    tensors = load_file(shard)
    tensors["distances"][3] = np.nan
    save_file(tensors, shard)
    with pytest.raises(DataError, match="NaN or inf"):
        read_dataset(data)
