"""Checkpoint I/O: a directory of meta.json + weights.safetensors; loading never unpickles.

DIR/meta.json             format, version, package version, model, kernel, input_dim,
                          dtype, robot, world and data hashes, hyperparameters, metrics
DIR/weights.safetensors   the model's state_dict + (exact, SGPR) its training data
                          ("train_inputs", "train_targets"): an exact GP reloaded without
                          its data would predict differently (GPyTorch issues #677, #1787).
                          An SVGP needs only its inducing points and q(u).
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
from ccgp_torch.gp.models import (
    GPModel,
    SGPRModel,
    SVGPModel,
    build_exact_gp,
    build_sgpr,
    build_svgp,
    prior_mean_of,
)

CHECKPOINT_FORMAT = "ccgp_checkpoint"
CHECKPOINT_VERSION = 1
META, WEIGHTS = "meta.json", "weights.safetensors"
SUPPORTED = {
    "model": {"exact", "sgpr", "svgp"},
    "prior_mean": {"constant", "zero"},
    "kernel": {"rbf", "fk"},
    "feature_map": {"identity", "se2", "fk"},
}
INDUCING = {"sgpr": "covar_module.inducing_points", "svgp": "variational_strategy.inducing_points"}


def model_kind(model: GPModel) -> str:
    """'exact', 'sgpr' or 'svgp'."""
    if isinstance(model, SVGPModel):
        return "svgp"
    return "sgpr" if isinstance(model, SGPRModel) else "exact"


def save_checkpoint(
    directory: Path | str, model: GPModel, meta: dict[str, Any], num_train: int | None = None
) -> None:
    """Write a fitted GP and its metadata (weights first, then meta.json, both atomic).

    `num_train` records the training set size of an SVGP (which does not keep its data).
    """
    directory = Path(directory)
    kind = model_kind(model)
    tensors = _unique_state(model)
    if kind != "svgp":
        tensors["train_inputs"] = model.train_inputs[0].detach().contiguous()
        tensors["train_targets"] = model.train_targets.detach().contiguous()
        num_train = len(tensors["train_targets"])
    tensors = {k: v.cpu() for k, v in tensors.items()}
    states = tensors["train_inputs"] if kind != "svgp" else tensors[INDUCING[kind]]
    atomic_write_bytes(directory / WEIGHTS, save(tensors))
    full = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "package_version": ccgp_torch.__version__,
        "model": kind,
        "kernel": "rbf",
        "prior_mean": prior_mean_of(model),
        "feature_map": "identity",
        "input_dim": int(states.shape[-1]),
        "num_train": int(num_train or 0),
        "num_inducing": int(tensors[INDUCING[kind]].shape[0]) if kind != "exact" else None,
        "dtype": str(states.dtype).removeprefix("torch."),
        "hyperparameters": model.hyperparameters(),
        "library_versions": {"torch": torch.__version__, "gpytorch": gpytorch.__version__},
        **meta,
    }
    atomic_write_json(directory / META, full)


def _aliases(model: GPModel) -> set[str]:
    """state_dict keys that name a tensor already named by an earlier key (SGPR's kernel holds
    the likelihood too); they are saved once, under the first name."""
    seen, aliases = set(), set()
    for key, value in model.state_dict().items():
        if value.data_ptr() in seen:
            aliases.add(key)
        seen.add(value.data_ptr())
    return aliases


def _unique_state(model: GPModel) -> dict[str, torch.Tensor]:
    aliases = _aliases(model)
    return {k: v.detach().contiguous() for k, v in model.state_dict().items() if k not in aliases}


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
    meta.setdefault("prior_mean", "constant")  # checkpoints older than the option had one
    for key, allowed in SUPPORTED.items():
        if meta.get(key) not in allowed:
            raise CheckpointError(
                f"{path}: field '{key}' is {meta.get(key)!r}; supported: {sorted(allowed)}"
            )
    kinematics = meta.get("kinematics")
    if meta["feature_map"] == "fk" and not (
        isinstance(kinematics, dict)
        and isinstance(kinematics.get("urdf"), str)
        and isinstance(kinematics.get("end_link"), str)
    ):
        raise CheckpointError(f"{path}: field 'kinematics' (the arm's urdf and end_link) missing")
    return meta


def load_checkpoint(
    directory: Path | str, device: str | torch.device = "cpu"
) -> tuple[GPModel, dict[str, Any]]:
    """Rebuild the model from a checkpoint directory, strictly; returns (model in eval, meta)."""
    directory = Path(directory)
    meta = read_checkpoint_meta(directory)
    kind = meta["model"]
    path = directory / WEIGHTS
    tensors = read_safetensors(path, CheckpointError, "the checkpoint is incomplete; retrain")
    try:
        inducing = tensors[INDUCING[kind]].to(device) if kind != "exact" else None
        if kind != "svgp":
            train_x = tensors.pop("train_inputs").to(device)
            train_y = tensors.pop("train_targets").to(device)
    except KeyError as exc:
        raise CheckpointError(f"{path}: tensor {exc} missing") from None
    states = inducing if kind == "svgp" else train_x
    if (
        states.ndim != 2
        or states.shape[-1] != meta.get("input_dim")
        or (kind != "svgp" and len(train_y) != len(train_x))
        or (inducing is not None and inducing.shape[-1] != states.shape[-1])
    ):
        raise CheckpointError(f"{path}: tensor shapes do not match meta.json 'input_dim'")
    # The FK kernel has one lengthscale.
    options = {"ard": meta["kernel"] == "rbf", "prior_mean": meta["prior_mean"]}
    if kind == "exact":
        model, _ = build_exact_gp(train_x, train_y, **options)
    elif kind == "sgpr":
        model = build_sgpr(train_x, train_y, inducing, **options)
    else:
        model = build_svgp(inducing, **options)
    try:
        result = model.load_state_dict({k: v.to(states) for k, v in tensors.items()}, strict=False)
        if not set(result.missing_keys) <= _aliases(model) or result.unexpected_keys:
            raise RuntimeError(
                f"missing {sorted(set(result.missing_keys) - _aliases(model))}, "
                f"unexpected {result.unexpected_keys}"
            )
    except RuntimeError as exc:
        raise CheckpointError(
            f"{path}: weights do not match a {kind} GP with kernel {meta['kernel']} ({exc})"
        ) from None
    model.eval()
    return model, meta
