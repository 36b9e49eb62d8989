"""The pipeline's stages: collect, train, plan, each from a validated config into a run directory.

Each stage writes its resolved `config.yaml` and `metrics.json` beside its outputs and returns
a summary dict for the CLI to print. Stages own file I/O and logging; the numerical parts
below them take plain arguments.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ccgp_torch.collect import collect_dataset
from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, dump_config
from ccgp_torch.data import Dataset, holdout_split, read_dataset
from ccgp_torch.devices import resolve_device
from ccgp_torch.errors import ConfigError, DataError, NoSolutionError
from ccgp_torch.files import atomic_write_json, atomic_write_text, display_path
from ccgp_torch.gp import KINDS, FitOptions, freeze, save_checkpoint
from ccgp_torch.gp.checkpoint import Calibration
from ccgp_torch.gp.features import feature_map, resolve_feature_map
from ccgp_torch.gp.geometric import GeometricMean, geometry_of
from ccgp_torch.gp.predictor import gaussian_nll
from ccgp_torch.parallel import Backend, intra_op_threads
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import Scene, World, load_world, world_mismatch


def load_world_for(robot_kind: str, path: Path) -> World | Scene:
    """The world a stage config names, checked to be the kind its robot moves in: a 3D Scene
    for an arm, a 2D World for the planar robots."""
    world = load_world(path)
    if (robot_kind == "arm") != isinstance(world, Scene):
        need = "a 3D scene (`kind: scene`)" if robot_kind == "arm" else "a 2D world"
        raise ConfigError(f"field 'world': the {robot_kind} robot needs {need}; {path} is not one")
    return world


def _write_run_files(out: Path, config: Any, metrics: dict[str, Any]) -> None:
    atomic_write_text(out / "config.yaml", dump_config(config))
    atomic_write_json(out / "metrics.json", metrics)


# --------------------------------------------------------------------------- collect
def run_collect(
    config: CollectConfig, out: Path, backend: Backend = "pool", address: str | None = None
) -> dict[str, Any]:
    """Collect the dataset into `out` (resuming from shards already there); shards run on the
    local pool (config.workers processes) or on Ray."""
    world = load_world_for(config.robot.kind, config.world)
    robot = make_robot(config.robot)
    # record_swept and focus only where set: earlier datasets keep their fingerprints.
    unset = set() if config.record_swept else {"record_swept"}
    unset |= set() if config.focus else {"focus", "focus_fraction"}
    if any(len(state) != robot.state_dim for state in config.focus):
        raise ConfigError(
            f"field 'focus': each state needs {robot.state_dim} values for this "
            f"{config.robot.kind} robot",
            "focus",
        )
    focus = torch.tensor(config.focus, dtype=torch.float64) if config.focus else None
    # The self pairs an arm's labels measure (a rule for them can change with the code).
    pairs = getattr(robot, "self_pairs", np.zeros((0, 2)))
    measured = hashlib.sha256(np.ascontiguousarray(pairs, dtype=np.int64).tobytes()).hexdigest()
    meta = {
        "robot": config.robot.kind,
        "state_dim": robot.state_dim,
        **({"kinematics": robot.kinematics} if robot.kinematics else {}),
        **({"self_pairs_hash": measured} if len(pairs) else {}),
        "world_hash": world.content_hash(),
        "world": display_path(config.world),
        "label_state": config.label_state,
        "label": config.label,
        "seed": config.seed,
        "config": config.model_dump(mode="json", exclude={"world", "workers"} | unset),
    }
    t0 = time.perf_counter()
    rows = collect_dataset(
        out,
        robot,
        world,
        samples=config.samples,
        seed=config.seed,
        label_state=config.label_state,
        label=config.label,
        record_swept=config.record_swept,
        focus=focus,
        focus_fraction=config.focus_fraction,
        line_margin=config.line_margin,
        waypoint_spacing=config.waypoint_spacing,
        robots_per_batch=config.robots_per_batch,
        pair_order=config.pair_order,
        shard_size=config.shard_size,
        workers=config.workers,
        meta=meta,
        backend=backend,
        address=address,
    )
    data = read_dataset(out)
    summary = {
        "rows": len(data),
        "shards": len(rows),
        "fraction_negative": float((data.distances < 0).double().mean()),
        "wall_time_s": time.perf_counter() - t0,
        "out": str(out),
    }
    _write_run_files(out, config, summary)
    return summary


# --------------------------------------------------------------------------- train
def fit_options(config: TrainConfig) -> FitOptions:
    """The fit settings of a train config (the fk kernel's RBF has one lengthscale)."""
    return FitOptions(
        iterations=config.iterations,
        learning_rate=config.learning_rate,
        optimizer=config.optimizer,
        ard=config.kernel == "rbf",
        prior_mean=config.prior_mean,
        inducing_points=config.inducing_points,
        batch_size=config.batch_size,
        seed=config.seed,
        noise_floor=config.noise_floor,
    )


def swept_labels(data: Dataset, data_dir: Path) -> torch.Tensor:
    """(N,) each pair's swept minimum: its label in a swept-labelled dataset, else the column
    `record_swept` collects (NaN where the step starts in collision)."""
    if data.meta.get("label") == "swept":
        return data.distances
    if data.swept is None:
        raise DataError(
            f"{data_dir}: field 'calibration_label' swept needs the steps' swept minima; "
            "collect with `record_swept: true` (or `label: swept`)"
        )
    return data.swept


def run_train(config: TrainConfig, data_dir: Path, out: Path) -> dict[str, Any]:
    """Fit the configured GP to the dataset, report held-out RMSE/NLL, save the checkpoint."""
    data = read_dataset(data_dir)
    world = load_world(config.world)
    mismatch = world_mismatch(
        data.meta.get("world_hash"), data.meta.get("world"), world, config.world
    )
    if mismatch:
        raise DataError(
            f"{data_dir}/meta.json: field 'world_hash': {mismatch}; use the config's world for "
            "every stage, or recollect / retrain"
        )
    n = len(data)
    perm, held = holdout_split(data, config.holdout_fraction, config.seed, config.train_rows)
    if n - held < 2:
        raise DataError(f"{data_dir}: {n} rows leave fewer than 2 to train on; collect more")
    if held == 0 and config.calibration == "conformal":
        raise DataError(
            f"{data_dir}: {n} rows leave none held out to calibrate with; collect more than "
            "train_rows, or raise holdout_fraction"
        )
    device = resolve_device(config.device)
    dtype = getattr(torch, config.dtype)
    x = data.inputs[perm].to(device=device, dtype=dtype)
    y = data.distances[perm].to(device=device, dtype=dtype)
    robot = data.meta.get("robot")
    name = resolve_feature_map(config.feature_map, config.kernel, robot)
    if name == "se2" and x.shape[-1] != 3:
        raise DataError(
            f"{data_dir}: field 'feature_map' se2 needs (x, y, theta) states, the dataset's "
            f"have {x.shape[-1]} dimensions"
        )
    if name == "fk" and robot != "arm":
        raise DataError(
            f"{data_dir}: field 'kernel' fk needs an arm's dataset, this one is the "
            f"{robot} robot's; use kernel rbf"
        )
    features = feature_map(name, data.meta)
    geometric = None
    if config.prior_mean == "geometric":  # the GP fits what the noise adds to the map
        geometric = GeometricMean(geometry_of(robot, data.meta), world)
    targets = y[held:] if geometric is None else y[held:] - geometric(x[held:])
    t0 = time.perf_counter()
    model, losses = KINDS[config.model].fit(features(x[held:]), targets, fit_options(config))
    fit_time = time.perf_counter() - t0
    metrics: dict[str, Any] = {
        "model": config.model,
        "kernel": config.kernel,
        "train_rows": n - held,
        "holdout_rows": held,
        "final_loss": losses[-1],
        "fit_time_s": fit_time,
        "device": str(device),
    }
    calibration = None
    if held:
        frozen = freeze(model, include_noise=False, features=features, geometric=geometric)
        mean, latent = frozen.predict(x[:held])
        metrics["holdout_rmse"] = float((mean - y[:held]).square().mean().sqrt())
        metrics["holdout_nll"] = gaussian_nll(mean, latent + frozen.noise, y[:held])
        if config.calibration == "conformal":
            scores_of = y[:held]
            if config.calibration_label == "swept":
                scores_of = swept_labels(data, data_dir)[perm][:held].to(y)
            keep = ~torch.isnan(scores_of)  # steps that start in collision (swept)
            calibration = Calibration(x[:held][keep], scores_of[keep], mean[keep], latent[keep])
    save_checkpoint(
        out,
        model,
        num_train=n - held,
        calibration=calibration,
        robot=robot,
        kernel=config.kernel,
        **features.meta(),
        state_dim=int(x.shape[-1]),
        world_hash=data.meta.get("world_hash"),
        world=display_path(config.world),
        data_hash=data.content_hash(),
        label=data.meta.get("label"),
        **({"calibration_bins": config.calibration_bins} if config.calibration_bins > 1 else {}),
        metrics=metrics,
        train_config=config.model_dump(mode="json", exclude={"world"}),
    )
    _write_run_files(out, config, metrics)
    return {**metrics, "hyperparameters": model.hyperparameters(), "out": str(out)}


# --------------------------------------------------------------------------- plan
def run_plan(
    config: PlanConfig,
    checkpoint: Path,
    out: Path,
    spawn: bool = False,
    connect: str | None = None,
) -> dict[str, Any]:
    """Plan and execute (plan_execute.plan_and_execute); write path.json, metrics.json,
    plan.rrd and plan.png.

    Raises:
        NoSolutionError: after writing every output, when no solution was found.
    """
    # Imported here so that collect and train never load OMPL, rerun or matplotlib.
    from ccgp_torch.gp.loading import load_predictor
    from ccgp_torch.planning.workflow import plan_and_execute
    from ccgp_torch.viz.plan_pictures import write_plan_pictures

    world = load_world_for(config.robot.kind, config.world)
    robot = make_robot(config.robot)
    # The whole stage on the planner's threads: reductions then sum in one order, so the
    # conformal quantile and the reported g are bit-identical between runs.
    with intra_op_threads(config.threads):
        predictor = load_predictor(checkpoint, config, world, robot)
        outcome = plan_and_execute(config, predictor, world, robot, progress=True)
    path_json = outcome.path_record()
    result, validator, trials = outcome.result, outcome.validator, outcome.trials
    metrics = {
        **{k: v for k, v in path_json.items() if k != "states"},
        "waypoints": len(result.states),
        "tree_vertices": len(result.tree_vertices),
        "motion_checks": result.motion_checks,
        "validator_stats": validator.stats.as_dict(),
        "edge_time_ms": validator.stats.edge_time_ms,
        "negative_variances_clamped": predictor.negative_variances,
        "execution": trials.summary() if trials else None,
    }
    atomic_write_json(out / "path.json", path_json)
    _write_run_files(out, config, metrics)
    write_plan_pictures(outcome, world, robot, out, spawn=spawn, connect=connect)
    if outcome.failure is not None:
        raise outcome.failure
    if not result.solved:
        raise NoSolutionError(
            f"{config.planner} found no solution within {config.budget} (outputs and the "
            f"partial tree are in {out}); raise --time, raise delta, or check the start and goal"
        )
    return {**metrics, "out": str(out)}
