"""The dataset format: (state, signed distance) pairs in safetensors shards + a JSON manifest.

    DIR/meta.json                 format, version, robot, world hash, config, shard list
    DIR/shard-00000.safetensors   "inputs" (N, D) float64, "distances" (N,) float64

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
from safetensors import SafetensorError
from safetensors.torch import safe_open, save

from ccgp_torch.errors import DataError
from ccgp_torch.files import (
    atomic_write_bytes,
    atomic_write_json,
    read_meta_json,
    read_safetensors,
)

DATASET_FORMAT = "ccgp_dataset"
DATASET_VERSION = 1
MANIFEST = "meta.json"


@dataclass(frozen=True)
class Dataset:
    """State-distance pairs and their metadata.

    Attributes:
        inputs: (N, D) float64 states at which the distance was observed.
        distances: (N,) float64 signed distances, metres.
        meta: the manifest (robot, world_hash, config, ...).
    """

    inputs: torch.Tensor
    distances: torch.Tensor
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.distances)

    def content_hash(self) -> str:
        """sha256 of the pairs: checkpoints record which data they were fitted to."""
        h = hashlib.sha256(self.inputs.contiguous().numpy().tobytes())
        h.update(self.distances.contiguous().numpy().tobytes())
        return h.hexdigest()


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.safetensors"


def write_shard(
    path: Path, inputs: torch.Tensor, distances: torch.Tensor, fingerprint: str
) -> None:
    """Write one shard atomically; `fingerprint` identifies the collection that made it."""
    tensors = {
        "inputs": inputs.to(torch.float64).contiguous(),
        "distances": distances.to(torch.float64).contiguous(),
    }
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


def write_manifest(directory: Path, meta: dict[str, Any], shard_rows: list[int]) -> None:
    """Write meta.json listing the shards, after all of them are on disk."""
    manifest = {
        "format": DATASET_FORMAT,
        "format_version": DATASET_VERSION,
        **meta,
        "rows": sum(shard_rows),
        "shards": [{"file": shard_name(i), "rows": n} for i, n in enumerate(shard_rows)],
    }
    atomic_write_json(directory / MANIFEST, manifest)


def _read_manifest(directory: Path) -> dict[str, Any]:
    remedy = "rerun `ccgp collect`, which resumes where it stopped"
    meta = read_meta_json(directory, DataError, DATASET_FORMAT, DATASET_VERSION, "dataset", remedy)
    if not isinstance(meta.get("shards"), list):
        raise DataError(f"{directory / MANIFEST}: field 'shards' must be a list")
    return meta


def _read_shard(path: Path, rows: Any) -> tuple[torch.Tensor, torch.Tensor]:
    tensors = read_safetensors(path, DataError, "a shard listed in meta.json; rerun collect")
    x, y = tensors.get("inputs"), tensors.get("distances")
    if x is None or y is None or x.ndim != 2 or y.ndim != 1 or len(x) != len(y):
        raise DataError(f"{path}: expected 'inputs' (N, D) and 'distances' (N,) tensors")
    if len(y) != rows:
        raise DataError(f"{path}: holds {len(y)} rows but meta.json says {rows}")
    if not (torch.isfinite(x).all() and torch.isfinite(y).all()):
        raise DataError(f"{path}: contains NaN or inf values; recollect this dataset")
    return x.to(torch.float64), y.to(torch.float64)


def read_dataset(directory: Path | str) -> Dataset:
    """Read and validate a dataset directory written by `ccgp collect`."""
    directory = Path(directory)
    meta = _read_manifest(directory)
    xs, ys = [], []
    for i, entry in enumerate(meta["shards"]):
        if not isinstance(entry, dict) or "file" not in entry or "rows" not in entry:
            raise DataError(f"{directory / MANIFEST}: field 'shards.{i}' needs 'file' and 'rows'")
        name = Path(str(entry["file"])).name  # never follow paths out of the dataset directory
        x, y = _read_shard(directory / name, entry["rows"])
        xs.append(x)
        ys.append(y)
    if not ys or sum(len(y) for y in ys) == 0:
        raise DataError(f"{directory}: the dataset has no rows")
    if len({x.shape[1] for x in xs}) != 1:
        raise DataError(f"{directory}: shards disagree on the state dimension")
    return Dataset(torch.cat(xs), torch.cat(ys), meta)
