"""The dataset format: (state, signed distance) pairs in safetensors shards + a JSON manifest.

    DIR/meta.json                 format, version, robot, world hash, config, shard list
    DIR/shard-00000.safetensors   "inputs" (N, D) float64, "distances" (N,) float64,
                                  "rollouts" (N,) int64: which rollout of the shard each pair
                                  is from (older shards lack it), and with collect's
                                  `record_swept` "swept" (N,) float64: the step's swept
                                  minimum (NaN where the step starts in collision)

Shards are written atomically and carry their own metadata (index, collection fingerprint),
so an interrupted collection keeps finished shards and resumes. Reading validates everything
and raises DataError naming the file; nothing is ever unpickled.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from pydantic import BaseModel, ConfigDict
from safetensors import SafetensorError
from safetensors.torch import safe_open, save

from ccgp_torch.errors import DataError
from ccgp_torch.files import (
    atomic_write_bytes,
    atomic_write_json,
    read_meta_json,
    read_safetensors,
    validate_meta,
)
from ccgp_torch.robots.arm import Kinematics

DATASET_FORMAT = "ccgp_dataset"
DATASET_VERSION = 1
MANIFEST = "meta.json"


class ShardEntry(BaseModel):
    """One shard of the manifest: its file name and row count."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    file: str
    rows: int


class DatasetMeta(BaseModel):
    """meta.json of a dataset: what the collection was (robot, world, labels, its resolved
    config) and, once written, its shards. Validated once on read; a collection sets only the
    fields that apply (an arm's kinematics, its self pairs' hash), and only those are written,
    so the manifest and the collection's fingerprint are the same as when it was a dict.

    Attributes:
        robot: the robot's kind; state_dim: its state's size.
        kinematics: an arm's geometry (robots/arm.py), for the fk map and the geometric mean.
        self_pairs_hash: sha256 of the arm's self-collision pairs its labels measure.
        world_hash, world: the world's content hash and its file.
        world_config: a scene's world as resolved (scenes.py: its seed is not the file's).
        label_state, label, seed: collect's settings of the same names.
        config: the collect config as resolved (JSON, less its world and worker count).
        rows, shards: written by `write_manifest` once every shard is on disk.
    """

    model_config = ConfigDict(frozen=True, extra="ignore")  # older files may hold more

    format: str = DATASET_FORMAT
    format_version: int = DATASET_VERSION
    robot: str | None = None
    state_dim: int | None = None
    kinematics: Kinematics | None = None
    self_pairs_hash: str | None = None
    world_hash: str | None = None
    world: str | None = None
    label_state: str | None = None
    label: str | None = None
    seed: int | None = None
    config: dict[str, Any] = {}  # the collect config's JSON (a boundary with the file)
    world_config: dict[str, Any] | None = None  # a scene's world (scenes.py), as JSON
    rows: int | None = None
    shards: tuple[ShardEntry, ...] = ()

    def record(self) -> dict[str, object]:
        """The fields set, as JSON values (the manifest; hashed, the fingerprint)."""
        return self.model_dump(mode="json", exclude_unset=True)


@dataclass(frozen=True)
class Dataset:
    """State-distance pairs and their metadata.

    Attributes:
        inputs: (N, D) float64 states at which the distance was observed.
        distances: (N,) float64 signed distances, metres.
        meta: the manifest (DatasetMeta).
        rollouts: (N,) int64 the rollout each pair comes from, unique over the dataset (None
            for older datasets): consecutive pairs of a rollout are alike, so a held-out split
            that should look like new data holds out whole rollouts.
        swept: (N,) float64 each step's swept minimum, NaN where the step starts in
            collision (collect's `record_swept`; else None).
    """

    inputs: torch.Tensor
    distances: torch.Tensor
    meta: DatasetMeta = field(default_factory=DatasetMeta)
    rollouts: torch.Tensor | None = None
    swept: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.distances)

    def content_hash(self) -> str:
        """sha256 of the pairs: checkpoints record which data they were fitted to."""
        h = hashlib.sha256(self.inputs.contiguous().numpy().tobytes())
        h.update(self.distances.contiguous().numpy().tobytes())
        return h.hexdigest()


def holdout_split(
    data: Dataset, fraction: float, seed: int, max_train: int | None = None
) -> tuple[torch.Tensor, int]:
    """A permutation of the rows with the held-out ones first, and how many they are: whole
    rollouts in a random order until they make `fraction` of the rows and leave at most
    `max_train` to train on (random rows for an older dataset without rollout ids). A held-out
    row whose neighbours on the same rollout were trained on looks easier than new data
    (conformal quantiles calibrated on such rows under-cover a fresh collection)."""
    n = len(data)
    generator = torch.Generator().manual_seed(seed)
    target = max(round(fraction * n), 0 if max_train is None else n - max_train)
    if data.rollouts is None:
        return torch.randperm(n, generator=generator), target
    _, group = torch.unique(data.rollouts, return_inverse=True)
    order = torch.randperm(int(group.max()) + 1, generator=generator)
    rank = torch.empty_like(order)
    rank[order] = torch.arange(len(order))
    perm = torch.argsort(rank[group] * n + torch.arange(n))  # rollouts in their random order
    if target == 0:
        return perm, 0
    sizes = torch.cumsum(torch.bincount(group)[order], 0)
    return perm, int(sizes[torch.searchsorted(sizes, target)])


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.safetensors"


def write_shard(
    path: Path,
    inputs: torch.Tensor,
    distances: torch.Tensor,
    fingerprint: str,
    rollouts: torch.Tensor | None = None,
    swept: torch.Tensor | None = None,
) -> None:
    """Write one shard atomically; `fingerprint` identifies the collection that made it."""
    tensors = {
        "inputs": inputs.to(torch.float64).contiguous(),
        "distances": distances.to(torch.float64).contiguous(),
    }
    if rollouts is not None:
        tensors["rollouts"] = rollouts.to(torch.int64).contiguous()
    if swept is not None:
        tensors["swept"] = swept.to(torch.float64).contiguous()
    atomic_write_bytes(path, save(tensors, metadata={"fingerprint": fingerprint}))


def shard_is_complete(path: Path, fingerprint: str, rows: int) -> bool:
    """True when `path` is a readable shard of this collection with the expected row count."""
    try:
        with safe_open(str(path), framework="pt") as f:
            if (f.metadata() or {}).get("fingerprint") != fingerprint:
                return False
            return f.get_slice("distances").get_shape() == [rows]
    except (OSError, SafetensorError, ValueError, KeyError):
        return False


def write_manifest(directory: Path, meta: DatasetMeta, shard_rows: list[int]) -> None:
    """Write meta.json listing the shards, after all of them are on disk."""
    shards = tuple(ShardEntry(file=shard_name(i), rows=n) for i, n in enumerate(shard_rows))
    manifest = {
        "format": DATASET_FORMAT,
        "format_version": DATASET_VERSION,
        **meta.record(),
        "rows": sum(shard_rows),
        "shards": [shard.model_dump() for shard in shards],
    }
    atomic_write_json(directory / MANIFEST, manifest)


def _read_manifest(directory: Path) -> DatasetMeta:
    remedy = "rerun `ccgp collect`, which resumes where it stopped"
    values = read_meta_json(
        directory, DataError, DATASET_FORMAT, DATASET_VERSION, "dataset", remedy
    )
    return validate_meta(DatasetMeta, values, directory / MANIFEST, DataError)


def _read_shard(
    path: Path, rows: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
    """A shard's inputs, distances, rollouts and swept minima (the last two may be None)."""
    tensors = read_safetensors(path, DataError, "a shard listed in meta.json; rerun collect")
    x, y, r = tensors.get("inputs"), tensors.get("distances"), tensors.get("rollouts")
    swept = tensors.get("swept")
    if x is None or y is None or x.ndim != 2 or y.ndim != 1 or len(x) != len(y):
        raise DataError(f"{path}: expected 'inputs' (N, D) and 'distances' (N,) tensors")
    if r is not None and r.shape != y.shape:
        raise DataError(f"{path}: 'rollouts' must have one entry per row")
    if swept is not None and (swept.shape != y.shape or torch.isinf(swept).any()):
        raise DataError(f"{path}: 'swept' must have one finite or NaN entry per row")
    if len(y) != rows:
        raise DataError(f"{path}: holds {len(y)} rows but meta.json says {rows}")
    if not (torch.isfinite(x).all() and torch.isfinite(y).all()):
        raise DataError(f"{path}: contains NaN or inf values; recollect this dataset")
    return x.to(torch.float64), y.to(torch.float64), r, swept


def read_dataset(directory: Path | str) -> Dataset:
    """Read and validate a dataset directory written by `ccgp collect`."""
    directory = Path(directory)
    meta = _read_manifest(directory)
    xs: list[torch.Tensor] = []
    ys: list[torch.Tensor] = []
    rs: list[torch.Tensor | None] = []
    ss: list[torch.Tensor | None] = []
    for entry in meta.shards:
        name = Path(entry.file).name  # never follow paths out of the dataset directory
        x, y, r, swept = _read_shard(directory / name, entry.rows)
        xs.append(x)
        ys.append(y)
        rs.append(r)
        ss.append(swept)
    if not ys or sum(len(y) for y in ys) == 0:
        raise DataError(f"{directory}: the dataset has no rows")
    if len({x.shape[1] for x in xs}) != 1:
        raise DataError(f"{directory}: shards disagree on the state dimension")
    swept_parts = _all_or_none(ss)
    swept = None if swept_parts is None else torch.cat(swept_parts).to(torch.float64)
    return Dataset(torch.cat(xs), torch.cat(ys), meta, _rollout_ids(rs), swept)


def _all_or_none(parts: list[torch.Tensor | None]) -> list[torch.Tensor] | None:
    """The shards' optional tensors when every shard has one."""
    present = [p for p in parts if p is not None]
    return present if len(present) == len(parts) else None


def _rollout_ids(parts: list[torch.Tensor | None]) -> torch.Tensor | None:
    """Shard i's rollout j -> one id over the dataset (None when a shard has no ids)."""
    rs = _all_or_none(parts)
    if rs is None:
        return None
    offsets = torch.cumsum(torch.tensor([0] + [int(r.max()) + 1 for r in rs[:-1]]), 0)
    return torch.cat([r + o for r, o in zip(rs, offsets, strict=True)])
