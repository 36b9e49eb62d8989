"""Checkpoint I/O: a directory of meta.json + weights.safetensors; loading never unpickles.

DIR/meta.json             CheckpointMeta: format, version, package version, model kind,
                          kernel, feature map, input dim, dtype, robot, world and data hashes,
                          hyperparameters, metrics, the training config
DIR/weights.safetensors   the model's state_dict + (kinds that keep their data) the training
                          data ("train_inputs", "train_targets"): an exact GP reloaded without
                          its data would predict differently (GPyTorch issues #677, #1787).
                          An SVGP needs only its inducing points and q(u). A conformal model
                          adds its held-out calibration pairs ("calibration_inputs", states,
                          and "calibration_targets", distances; see GPPredictor.calibrate) and
                          the model's prediction there ("calibration_mean",
                          "calibration_latent_variance"), so that a plan need not predict
                          thousands of pairs again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gpytorch
import torch
from pydantic import BaseModel, ConfigDict, field_validator, model_validator
from safetensors.torch import save

import ccgp_torch
from ccgp_torch.config import RobotConfig
from ccgp_torch.errors import CheckpointError
from ccgp_torch.files import (
    atomic_write_bytes,
    atomic_write_json,
    read_meta_json,
    read_safetensors,
    validate_meta,
)
from ccgp_torch.gp.features import FeatureMap, feature_map
from ccgp_torch.gp.kinds import KINDS, kind_of
from ccgp_torch.gp.models import GPModel, prior_mean_of
from ccgp_torch.robots.arm import Kinematics
from ccgp_torch.worlds import Scene, World

CHECKPOINT_FORMAT = "ccgp_checkpoint"
CHECKPOINT_VERSION = 1
META, WEIGHTS = "meta.json", "weights.safetensors"
CALIBRATION = ("calibration_inputs", "calibration_targets")
PREDICTION = ("calibration_mean", "calibration_latent_variance", "calibration_noise")


@dataclass(frozen=True)
class Calibration:
    """A conformal model's held-out pairs, and its prediction there (None in older files).

    Attributes:
        inputs (n, D) states; targets (n,) distances; mean (n,) E[d], latent_variance (n,)
        V[d] without the noise, of the saved model (geometric mean included, if any); noise
        (n,): a geometric noise's variance at each (None for one noise variance).
    """

    inputs: torch.Tensor
    targets: torch.Tensor
    mean: torch.Tensor | None = None
    latent_variance: torch.Tensor | None = None
    noise: torch.Tensor | None = None


class _Schema(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", protected_namespaces=())


class Hyperparameters(_Schema):
    """The fitted hyperparameters in natural units (metres, metres^2)."""

    mean: float
    lengthscale: list[float]
    outputscale: float
    noise: float  # with a geometric noise (gp/noise.py): the smallest variance it gives
    noise_knots: list[float] | None = None  # a geometric noise's d_geom knots
    noise_variances: list[float] | None = None  # and its variance at each


class CheckpointMeta(_Schema):
    """meta.json of a checkpoint, validated once on load.

    Older checkpoints of format version 1 load too: one without `prior_mean` had a learned
    constant, one without `state_dim` had the identity feature map (state_dim = input_dim).
    """

    format: Literal["ccgp_checkpoint"]
    format_version: Literal[1]
    package_version: str
    model: str
    kernel: Literal["rbf", "fk"]
    prior_mean: Literal["constant", "zero", "geometric"] = "constant"
    calibration: Literal["none", "conformal"] = "none"
    calibration_bins: int = 1  # conformal quantiles in bins of E[d] (newer checkpoints)
    feature_map: Literal["identity", "se2", "fk", "clearances"]
    kinematics: Kinematics | None = None
    input_dim: int
    state_dim: int
    num_train: int
    num_inducing: int | None
    dtype: Literal["float64", "float32"]
    hyperparameters: Hyperparameters
    library_versions: dict[str, str]
    robot: str | None = None
    robot_config: RobotConfig | None = None  # the robot its data was collected with (newer)
    world_hash: str | None = None
    world: str | None = None  # the world file it was trained for (newer checkpoints)
    scenes: int | None = None  # trained on a scene set: plans in any world of its robot
    data_hash: str | None = None
    label: Literal["state", "swept", "swept_noise"] | None = None  # the data's (newer files)
    metrics: dict[str, Any] = {}
    train_config: dict[str, Any] | None = None

    @model_validator(mode="before")
    @classmethod
    def _state_dim_of_older_checkpoints(cls, data: Any) -> Any:
        if isinstance(data, dict) and "state_dim" not in data:
            return {**data, "state_dim": data.get("input_dim")}
        return data

    @field_validator("model")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        if v not in KINDS:
            raise ValueError(f"unknown GP kind; supported: {sorted(KINDS)}")
        return v

    @field_validator("input_dim", "state_dim")
    @classmethod
    def _positive(cls, v: int) -> int:
        if v < 1:
            raise ValueError("must be at least 1")
        return v

    @model_validator(mode="after")
    def _fk_has_kinematics(self) -> CheckpointMeta:
        if self.feature_map == "fk" and self.kinematics is None:
            raise ValueError("kinematics (the arm's urdf and end_link) missing for feature map fk")
        return self

    def features(self, world: World | Scene | None = None) -> FeatureMap:
        """The feature map the model was trained on (clearances: of `world`)."""
        return feature_map(self.feature_map, self.kinematics, world)


def save_checkpoint(
    directory: Path | str,
    model: GPModel,
    num_train: int | None = None,
    calibration: Calibration | None = None,
    **fields: Any,
) -> CheckpointMeta:
    """Write a fitted GP and its metadata (weights first, then meta.json, both atomic).

    Args:
        num_train: the training set size of a kind that does not keep its data (an SVGP).
        calibration: the held-out pairs (and prediction) of a conformal model.
        fields: CheckpointMeta fields the model does not know (robot, kernel, feature_map,
            kinematics, state_dim, world_hash, data_hash, label, metrics, train_config).
    Raises:
        CheckpointError: when `fields` do not fit the schema.
    """
    directory = Path(directory)
    kind = kind_of(model)
    tensors = _unique_state(model)
    if kind.keeps_data:
        tensors["train_inputs"] = model.train_inputs[0].detach().contiguous()
        tensors["train_targets"] = model.train_targets.detach().contiguous()
        num_train = len(tensors["train_targets"])
    if calibration is not None:
        c = calibration
        parts = (c.inputs, c.targets, c.mean, c.latent_variance, c.noise)
        named = zip(CALIBRATION + PREDICTION, parts, strict=True)
        tensors.update({k: v for k, v in named if v is not None})
    tensors = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    inducing = tensors[kind.inducing_key] if kind.inducing_key else None
    states = tensors["train_inputs"] if kind.keeps_data or inducing is None else inducing
    values = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "package_version": ccgp_torch.__version__,
        "model": kind.name,
        "kernel": "rbf",
        "prior_mean": prior_mean_of(model),
        "calibration": "none" if calibration is None else "conformal",
        "feature_map": "identity",
        "input_dim": int(states.shape[-1]),
        "num_train": int(num_train or 0),
        "num_inducing": None if inducing is None else int(inducing.shape[0]),
        "dtype": str(states.dtype).removeprefix("torch."),
        "hyperparameters": model.hyperparameters(),
        "library_versions": {"torch": torch.__version__, "gpytorch": gpytorch.__version__},
        **fields,
    }
    meta = validate_meta(CheckpointMeta, values, directory / META, CheckpointError)
    atomic_write_bytes(directory / WEIGHTS, save(tensors))
    atomic_write_json(directory / META, meta.model_dump(mode="json", exclude_unset=True))
    return meta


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


def read_checkpoint_meta(directory: Path | str) -> CheckpointMeta:
    """Read and validate meta.json of a checkpoint directory."""
    directory = Path(directory)
    values = read_meta_json(
        directory,
        CheckpointError,
        CHECKPOINT_FORMAT,
        CHECKPOINT_VERSION,
        "checkpoint",
        "retrain with `ccgp train`",
    )
    return validate_meta(CheckpointMeta, values, directory / META, CheckpointError)


def load_checkpoint(
    directory: Path | str, device: str | torch.device = "cpu"
) -> tuple[GPModel, CheckpointMeta]:
    """Rebuild the model from a checkpoint directory, strictly; returns (model in eval, meta)."""
    directory = Path(directory)
    meta = read_checkpoint_meta(directory)
    kind = KINDS[meta.model]
    path = directory / WEIGHTS
    tensors = read_safetensors(path, CheckpointError, "the checkpoint is incomplete; retrain")
    calibration = [tensors.pop(k, None) for k in CALIBRATION]
    for key in PREDICTION:
        tensors.pop(key, None)
    if meta.calibration == "conformal" and any(t is None for t in calibration):
        raise CheckpointError(f"{path}: the calibration pairs of a conformal model are missing")
    train_x = train_y = inducing = None
    try:
        if kind.inducing_key:
            inducing = tensors[kind.inducing_key].to(device)
        if kind.keeps_data:
            train_x = tensors.pop("train_inputs").to(device)
            train_y = tensors.pop("train_targets").to(device)
    except KeyError as exc:
        raise CheckpointError(f"{path}: tensor {exc} missing") from None
    states = train_x if kind.keeps_data else inducing
    mismatched = states is None or states.ndim != 2 or states.shape[-1] != meta.input_dim
    if train_x is not None and train_y is not None:
        mismatched |= len(train_y) != len(train_x)
    if inducing is not None:
        mismatched |= inducing.ndim != 2 or inducing.shape[-1] != meta.input_dim
    if mismatched or states is None:
        raise CheckpointError(f"{path}: tensor shapes do not match meta.json 'input_dim'")
    # The FK kernel has one lengthscale.
    model = kind.rebuild(
        train_x,
        train_y,
        inducing,
        meta.kernel == "rbf",
        meta.prior_mean,
        meta.hyperparameters.noise_knots,
    )
    try:
        result = model.load_state_dict({k: v.to(states) for k, v in tensors.items()}, strict=False)
        if not set(result.missing_keys) <= _aliases(model) or result.unexpected_keys:
            raise RuntimeError(
                f"missing {sorted(set(result.missing_keys) - _aliases(model))}, "
                f"unexpected {result.unexpected_keys}"
            )
    except RuntimeError as exc:
        raise CheckpointError(
            f"{path}: weights do not match a {kind.name} GP with kernel {meta.kernel} ({exc})"
        ) from None
    model.eval()
    return model, meta


def read_calibration(directory: Path | str) -> Calibration:
    """The held-out pairs a conformal checkpoint calibrates with, and its prediction there."""
    path = Path(directory) / WEIGHTS
    tensors = read_safetensors(path, CheckpointError, "the checkpoint is incomplete; retrain")
    x, d, mean, var, noise = (tensors.get(k) for k in CALIBRATION + PREDICTION)
    if x is None or d is None or x.ndim != 2 or d.shape != x.shape[:1]:
        raise CheckpointError(f"{path}: calibration pairs missing or of mismatched shapes")
    prediction = [t for t in (mean, var) if t is not None]
    shaped = [t for t in (mean, var, noise) if t is not None]
    if len(prediction) == 1 or any(t.shape != d.shape for t in shaped):
        raise CheckpointError(f"{path}: the calibration prediction has mismatched shapes")
    return Calibration(x, d, mean, var, noise)
