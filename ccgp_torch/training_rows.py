"""The rows a train stage fits and holds out: one dataset in the config's world, or scenes
pooled (a scene set's, scenes.py, or several datasets', each of its own world), each row with
its GP inputs and its prior mean already computed in the world it was collected in.

Held-out rows come first. One dataset holds out whole rollouts (data.holdout_split); a scene
set holds out whole scenes, so that the held-out rows, and the conformal quantiles calibrated
on them, are what the model will see in a scene it was not fitted to (pooled datasets are a
scene each).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from ccgp_torch.config import TrainConfig
from ccgp_torch.data import Dataset, DatasetMeta, holdout_split, read_dataset
from ccgp_torch.errors import DataError
from ccgp_torch.gp.features import FeatureMap, feature_map, resolve_feature_map
from ccgp_torch.gp.geometric import GeometricMean, geometry_of
from ccgp_torch.scenes import SceneData, is_scene_set, read_scene, read_scenes
from ccgp_torch.worlds import Scene, World, load_world, world_mismatch


@dataclass(frozen=True)
class TrainingRows:
    """Rows in hold-out order (the first `held` are held out).

    Attributes:
        states: (N, D) the pairs' states; labels: (N,) their distances.
        inputs: (N, F) the GP's inputs (the feature map of each row's world).
        prior: (N,) the prior mean's part of the label (d_geom, or 0 without the geometric mean).
        scores_of: (N,) what the conformal scores are of (the labels, or the steps' swept
            minima with calibration_label swept; NaN where a step starts in collision).
        features: the feature map (the checkpoint records its name and kinematics).
        meta: the (first) dataset's manifest: robot, label, kinematics.
        world_hash, world: the one world the rows were collected in (None for a scene set).
        scenes: how many scenes were pooled (0 for one dataset).
        data_hash: sha256 of the pairs.
    """

    states: torch.Tensor
    labels: torch.Tensor
    inputs: torch.Tensor
    prior: torch.Tensor
    scores_of: torch.Tensor
    held: int
    features: FeatureMap
    meta: DatasetMeta
    world_hash: str | None
    world: Path | None
    scenes: int
    data_hash: str


def training_rows(config: TrainConfig, data: Path | Sequence[Path], options: dict) -> TrainingRows:
    """The rows of `data` as tensors with `options` (device, dtype): one dataset in the config's
    world, or scenes pooled from a scene set or from several datasets (each of its own world),
    refused when they leave too little to train or calibrate on."""
    directories = [Path(data)] if isinstance(data, (str, Path)) else [Path(d) for d in data]
    where = ", ".join(map(str, directories))
    if len(directories) == 1 and not is_scene_set(directories[0]):
        rows = _world_rows(config, directories[0], read_dataset(directories[0]), options)
    else:
        scenes = [
            s for d in directories for s in (read_scenes(d) if is_scene_set(d) else [read_scene(d)])
        ]
        rows = _scene_rows(config, where, scenes, options)
    n = len(rows.labels)
    if n - rows.held < 2:
        raise DataError(f"{where}: {n} rows leave fewer than 2 to train on; collect more")
    if rows.held == 0 and config.calibration == "conformal":
        raise DataError(
            f"{where}: {n} rows leave none held out to calibrate with; collect more than "
            "train_rows, or raise holdout_fraction"
        )
    return rows


def _world_rows(config: TrainConfig, data_dir: Path, data: Dataset, options: dict) -> TrainingRows:
    world = load_world(config.world)
    mismatch = world_mismatch(data.meta.world_hash, data.meta.world, world, config.world)
    if mismatch:
        raise DataError(
            f"{data_dir}/meta.json: field 'world_hash': {mismatch}; use the config's world for "
            "every stage, or recollect / retrain"
        )
    perm, held = holdout_split(data, config.holdout_fraction, config.seed, config.train_rows)
    x = data.inputs[perm].to(**options)
    features = _features(config, data, data_dir, world)
    scores_of = _scores_of(config, data, data_dir)[perm].to(x)
    return TrainingRows(
        x, data.distances[perm].to(x), features(x), _prior(config, data, world, x), scores_of,
        held, features, data.meta, data.meta.world_hash, config.world, 0, data.content_hash(),
    )  # fmt: skip


def _scene_rows(
    config: TrainConfig, where: str, scenes: list[SceneData], options: dict
) -> TrainingRows:
    """Whole scenes held out (holdout_fraction of them, at least one when calibrating: a seeded
    random choice, or with holdout_scenes "last" the last ones), then train_rows rows drawn at
    random from the other scenes' pooled rows."""
    first = scenes[0].data.meta
    for scene in scenes[1:]:
        meta = scene.data.meta
        if (meta.robot, meta.label, meta.config.get("robot")) != (
            first.robot,
            first.label,
            first.config.get("robot"),
        ):
            raise DataError(
                f"{scene.directory}/meta.json: fields 'robot' and 'label': pooled data must be "
                f"of one robot with one noise and one label; {scenes[0].directory} differs"
            )
    generator = torch.Generator().manual_seed(config.seed)
    held_scenes = round(config.holdout_fraction * len(scenes))
    if config.calibration == "conformal":
        held_scenes = max(held_scenes, 1)
    if config.holdout_scenes == "last":
        fitted = len(scenes) - held_scenes
        order = [*range(fitted, len(scenes)), *range(fitted)]
    else:
        order = torch.randperm(len(scenes), generator=generator).tolist()
    parts = []
    for index in order:
        scene = scenes[index]
        features = _features(config, scene.data, scene.directory, scene.world)
        # An arm's base is the same in every scene, so its state (and its FK) means the same
        # thing in each; a planar robot's position does not.
        if not (features.scene_independent or first.robot == "arm"):
            raise DataError(
                f"{where}: field 'feature_map': a scene set pools many worlds, so the GP's "
                f"inputs must be the same function of each ({features.name} reads the "
                "position alone); train with feature_map: clearances"
            )
        x = scene.data.inputs.to(**options)
        parts.append((
            x, scene.data.distances.to(x), features(x), _prior(config, scene.data, scene.world, x),
            _scores_of(config, scene.data, scene.directory).to(x),
        ))  # fmt: skip
    held = sum(len(p[0]) for p in parts[:held_scenes])
    count = sum(len(p[0]) for p in parts[held_scenes:])
    keep = torch.randperm(count, generator=generator)[: config.train_rows or count].sort().values
    pick = torch.cat([torch.arange(held), held + keep])
    states, labels, inputs, prior, scores_of = (
        torch.cat(c)[pick] for c in zip(*parts, strict=True)
    )
    digest = "".join(s.data.content_hash() for s in scenes)
    return TrainingRows(
        states, labels, inputs, prior, scores_of, held, features, first, None, None,
        len(scenes), hashlib.sha256(digest.encode()).hexdigest(),
    )  # fmt: skip


def _features(
    config: TrainConfig, data: Dataset, data_dir: Path, world: World | Scene
) -> FeatureMap:
    """The feature map the config asks for, checked against the dataset's robot and states."""
    robot, dim = data.meta.robot, data.inputs.shape[-1]
    name = resolve_feature_map(config.feature_map, config.kernel, robot)
    if name == "se2" and dim != 3:
        raise DataError(
            f"{data_dir}: field 'feature_map' se2 needs (x, y, theta) states, the dataset's "
            f"have {dim} dimensions"
        )
    if name == "fk" and data.meta.kinematics is None:
        raise DataError(
            f"{data_dir}: field 'kernel' fk needs an arm's dataset, this one is the "
            f"{robot} robot's; use kernel rbf"
        )
    if name == "clearances" and robot != "linear":
        raise DataError(
            f"{data_dir}: field 'feature_map' clearances is the linear robot's, this dataset is "
            f"the {robot} robot's"
        )
    return feature_map(name, data.meta.kinematics, world)


def _prior(
    config: TrainConfig, data: Dataset, world: World | Scene, x: torch.Tensor
) -> torch.Tensor:
    """d_geom at the states with the geometric prior mean (the GP fits what the noise adds to
    the map), else zeros."""
    if config.prior_mean != "geometric":
        return torch.zeros_like(x[:, 0])
    return GeometricMean(geometry_of(data.meta.robot, data.meta.kinematics), world)(x)


def _scores_of(config: TrainConfig, data: Dataset, data_dir: Path) -> torch.Tensor:
    """(N,) what the conformal scores are of: the labels, or each pair's swept minimum (its
    label in a swept-labelled dataset, else the column `record_swept` collects)."""
    if config.calibration_label != "swept" or data.meta.label == "swept":
        return data.distances
    if data.swept is None:
        raise DataError(
            f"{data_dir}: field 'calibration_label' swept needs the steps' swept minima; "
            "collect with `record_swept: true` (or `label: swept`)"
        )
    return data.swept
