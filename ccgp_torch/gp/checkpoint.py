"""Checkpoint I/O: a directory of meta.json + weights.safetensors; loading never unpickles.

DIR/meta.json             format, version, package version, model, kernel, input_dim,
                          dtype, robot, world and data hashes, hyperparameters, metrics
DIR/weights.safetensors   the model's state_dict + its training data ("train_inputs",
                          "train_targets"): an exact GP reloaded without its data would
                          predict differently (GPyTorch issues #677, #1787).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gpytorch
import torch
from safetensors.torch import save

import ccgp_torch
from ccgp_torch.errors import CheckpointError
from ccgp_torch.files import (
    atomic_write_bytes,
    atomic_write_json,
    read_meta_json,
    read_safetensors,
)
from ccgp_torch.gp.models import ExactGPModel, build_exact_gp

CHECKPOINT_FORMAT = "ccgp_checkpoint"
CHECKPOINT_VERSION = 1
META, WEIGHTS = "meta.json", "weights.safetensors"
SUPPORTED = {"model": {"exact"}, "kernel": {"rbf"}, "feature_map": {"identity"}}


def save_checkpoint(directory: Path | str, model: ExactGPModel, meta: dict[str, Any]) -> None:
    """Write a fitted exact GP and its metadata (weights first, then meta.json, both atomic)."""
    directory = Path(directory)
    tensors = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    tensors["train_inputs"] = model.train_inputs[0].detach().contiguous()
    tensors["train_targets"] = model.train_targets.detach().contiguous()
    tensors = {k: v.cpu() for k, v in tensors.items()}
    atomic_write_bytes(directory / WEIGHTS, save(tensors))
    full = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "package_version": ccgp_torch.__version__,
        "model": "exact",
        "kernel": "rbf",
        "feature_map": "identity",
        "input_dim": int(tensors["train_inputs"].shape[-1]),
        "num_train": int(tensors["train_inputs"].shape[0]),
        "dtype": str(tensors["train_inputs"].dtype).removeprefix("torch."),
        "hyperparameters": model.hyperparameters(),
        "library_versions": {"torch": torch.__version__, "gpytorch": gpytorch.__version__},
        **meta,
    }
    atomic_write_json(directory / META, full)


def read_checkpoint_meta(directory: Path | str) -> dict[str, Any]:
    """Read and validate meta.json of a checkpoint directory."""
    directory = Path(directory)
    meta = read_meta_json(
        directory,
        CheckpointError,
        CHECKPOINT_FORMAT,
        CHECKPOINT_VERSION,
        "checkpoint",
        "retrain with `ccgp train`",
    )
    path = directory / META
    for key, allowed in SUPPORTED.items():
        if meta.get(key) not in allowed:
            raise CheckpointError(
                f"{path}: field '{key}' is {meta.get(key)!r}; supported: {sorted(allowed)}"
            )
    return meta


def load_checkpoint(
    directory: Path | str, device: str | torch.device = "cpu"
) -> tuple[ExactGPModel, dict[str, Any]]:
    """Rebuild the model from a checkpoint directory, strictly; returns (model in eval, meta)."""
    directory = Path(directory)
    meta = read_checkpoint_meta(directory)
    path = directory / WEIGHTS
    tensors = read_safetensors(path, CheckpointError, "the checkpoint is incomplete; retrain")
    try:
        train_x = tensors.pop("train_inputs").to(device)
        train_y = tensors.pop("train_targets").to(device)
    except KeyError as exc:
        raise CheckpointError(f"{path}: tensor {exc} missing") from None
    if (
        train_x.ndim != 2
        or train_x.shape[-1] != meta.get("input_dim")
        or len(train_y) != len(train_x)
    ):
        raise CheckpointError(f"{path}: training data shapes do not match meta.json 'input_dim'")
    model, _ = build_exact_gp(train_x, train_y)
    try:
        model.load_state_dict({k: v.to(train_x) for k, v in tensors.items()}, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not match an exact RBF GP ({exc})") from None
    model.eval()
    return model, meta
