"""A checkpoint opened for planning: the frozen predictor with everything its meta.json names,
checked against the plan's world and robot (the checkpoint's own I/O is gp/checkpoint.py)."""

from __future__ import annotations

import copy
from pathlib import Path

import torch

from ccgp_torch.config import PlanConfig, robot_differences
from ccgp_torch.devices import resolve_device
from ccgp_torch.errors import CheckpointError, ConfigError
from ccgp_torch.gp.checkpoint import CheckpointMeta, load_checkpoint, read_calibration
from ccgp_torch.gp.features import feature_map
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.kinds import freeze
from ccgp_torch.gp.linalg import gaussian_nll
from ccgp_torch.gp.models import GPModel
from ccgp_torch.gp.predictor import GPPredictor
from ccgp_torch.robots import Robot
from ccgp_torch.worlds import Scene, World, world_mismatch

SPARSE_NLL_TOLERANCE = 0.05  # nats a held-out pair a sparse planning model may lose


def load_predictor(
    checkpoint: Path | str, config: PlanConfig, world: World | Scene, robot: Robot
) -> GPPredictor:
    """The frozen predictor of a checkpoint, on the config's device with its variance, after
    checking that the checkpoint was trained for this world and robot."""
    checkpoint = Path(checkpoint)
    model, meta = load_checkpoint(checkpoint, resolve_device(config.device))
    problems = []
    if meta.robot != config.robot.kind:
        problems.append(
            f"field 'robot': it was trained for the {meta.robot} robot, the plan config's is "
            f"the {config.robot.kind} robot"
        )
    elif meta.state_dim != robot.state_dim:
        problems.append(
            f"field 'state_dim': its states have {meta.state_dim} values, this "
            f"{config.robot.kind} robot's have {robot.state_dim}"
        )
    elif meta.robot_config is not None and config.other_robot == "refuse":
        problems += [
            f"field 'robot.{name}': it was trained with {was!r}, the plan config has {now!r}"
            for name, was, now in robot_differences(meta.robot_config, config.robot)
        ]
    mismatch = (
        None if meta.scenes else world_mismatch(meta.world_hash, meta.world, world, config.world)
    )
    if mismatch:
        problems.append(f"field 'world_hash': {mismatch}")
    if problems:
        raise CheckpointError(
            f"{checkpoint}/meta.json: trained for another problem: {'; '.join(problems)}. "
            "Train a model for this robot and world (or plan with the config it was trained for"
            + ("; other_robot: warn plans with it anyway" if "'robot." in problems[0] else "")
            + ")"
        )
    predictive = config.variance == "predictive"
    return frozen_predictor(checkpoint, model, meta, world, robot, predictive, config.inducing)


def frozen_predictor(
    checkpoint: Path | str,
    model: GPModel,
    meta: CheckpointMeta,
    world: World | Scene,
    robot: Robot,
    include_noise: bool = True,
    inducing: int | None = None,
) -> GPPredictor:
    """A loaded checkpoint's model frozen with all its meta.json names: the feature map, the
    geometric prior mean (from this world and robot), the conformal calibration pairs; with
    `inducing`, as a sparse model of the exact one (kinds.freeze), refused when it loses more
    than SPARSE_NLL_TOLERANCE nats a pair of held-out NLL against it.

    Raises:
        ConfigError: a sparse model that loses too much.
    """
    geometric = GeometricMean(robot, world) if meta.prior_mean == "geometric" else None
    if meta.scenes and inducing is not None:  # its held-out pairs are in other worlds
        raise ConfigError(
            f"field 'inducing': {checkpoint} is a model of many scenes, whose sparse version "
            "cannot be checked on its held-out pairs here; plan with inducing: null",
            "inducing",
        )
    features = meta.features(world)
    predictor = freeze(model, include_noise, features, geometric, inducing)
    predictor.label = meta.label
    predictor.trained_robot = meta.robot_config
    if meta.calibration != "conformal":
        if inducing is not None:
            raise ConfigError(
                "field 'inducing': a sparse planning model is checked on the checkpoint's "
                "held-out pairs, which only a conformal checkpoint keeps (train with "
                "calibration: conformal)",
                "inducing",
            )
        return predictor
    calibration = read_calibration(checkpoint)  # the held-out pairs
    x, d = calibration.inputs.to(predictor.alpha), calibration.targets.to(predictor.alpha)
    cached = None
    if calibration.mean is not None and calibration.latent_variance is not None:
        cached = (calibration.mean.to(x), calibration.latent_variance.to(x))
    if meta.hyperparameters.noise_knots is not None and calibration.noise is None:
        raise CheckpointError(
            f"{checkpoint}: a geometric noise's calibration needs its noise at the held-out "
            "pairs (calibration_noise); retrain"
        )
    noise = None if calibration.noise is None else calibration.noise.to(x)
    if inducing is None:
        predictor.calibrate(x, d, cached, meta.calibration_bins, noise)
        return predictor
    if cached is None:
        exact_nll = heldout_nll(freeze(model, include_noise, features, geometric), x, d)
    else:  # the same hyperparameters and variance setting, so the same noise
        exact_nll = gaussian_nll(cached[0], predictor.variance_from_latent(cached[1]), d)
    loss = heldout_nll(predictor, x, d) - exact_nll
    if loss > SPARSE_NLL_TOLERANCE:
        raise ConfigError(
            f"field 'inducing': {inducing} inducing points lose {loss:.3f} nats a pair of "
            f"held-out NLL against the exact GP (at most {SPARSE_NLL_TOLERANCE}); raise "
            "inducing, or plan with the exact model (inducing: null)",
            "inducing",
        )
    predictor.calibrate(x, d, bins=meta.calibration_bins)
    return predictor


def in_world(predictor: GPPredictor, world: World | Scene, robot: Robot) -> GPPredictor:
    """A frozen model of many scenes (a checkpoint with `scenes`) moved to another world of its
    robot: the same posterior, whose solves, variance bound and calibration do not depend on
    the world (frozen once: about a second for the Panda's), with that world's geometric mean
    and clearance features."""
    moved = copy.copy(predictor)  # shares the posterior's tensors
    if predictor.geometric is not None:
        moved.geometric = GeometricMean(robot, world)
    if predictor.feature_map.scene_independent:
        features = predictor.feature_map
        moved.feature_map = feature_map(features.name, features.kinematics, world)
    return moved


def heldout_nll(predictor: GPPredictor, x: torch.Tensor, d: torch.Tensor) -> float:
    """The mean Gaussian negative log likelihood of distances d (n,) at states x (n, D)."""
    return gaussian_nll(*predictor.predict(x), d)
