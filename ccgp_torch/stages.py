"""The pipeline's stages: collect, train, plan, each from a validated config into a run directory.

Each stage writes its resolved `config.yaml` and `metrics.json` beside its outputs and returns
a summary dict for the CLI to print. Stages own file I/O and logging; the numerical parts
below them take plain arguments.
"""

from __future__ import annotations

import io
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ccgp_torch.collect import collect_dataset
from ccgp_torch.config import (
    CollectConfig,
    PlanConfig,
    TrainConfig,
    ValidatorConfig,
    dump_config,
)
from ccgp_torch.data import read_dataset
from ccgp_torch.errors import CheckpointError, ConfigError, DataError, NoSolutionError
from ccgp_torch.evaluate import execute_path
from ccgp_torch.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from ccgp_torch.gp import (
    GPModel,
    GPPredictor,
    fit_exact_gp,
    fit_sgpr,
    fit_svgp,
    load_checkpoint,
    save_checkpoint,
)
from ccgp_torch.gp.features import feature_map, resolve_feature_map
from ccgp_torch.parallel import Backend, task_seeds
from ccgp_torch.robots import Robot, make_robot
from ccgp_torch.validators import (
    CertifiedValidator,
    DenseValidator,
    EdgeValidator,
    GeometricValidator,
    ShgoValidator,
    Validator,
)
from ccgp_torch.worlds import Scene, World, load_world

REPORT_SPACING = 0.005  # metres (an arm: rad) between points where the path's min g is reported


def resolve_device(name: str) -> torch.device:
    """'auto' -> cuda when available, else cpu; 'cuda' without CUDA is a ConfigError."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("field 'device': 'cuda' requested but CUDA is not available; use auto")
    return torch.device(name)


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
    meta = {
        "robot": config.robot.kind,
        "state_dim": robot.state_dim,
        **({"kinematics": robot.kinematics} if robot.kinematics else {}),
        "world_hash": world.content_hash(),
        "label_state": config.label_state,
        "seed": config.seed,
        "config": config.model_dump(mode="json", exclude={"world", "workers"}),
    }
    t0 = time.perf_counter()
    rows = collect_dataset(
        out,
        robot,
        world,
        samples=config.samples,
        seed=config.seed,
        label_state=config.label_state,
        line_margin=config.line_margin,
        waypoint_spacing=config.waypoint_spacing,
        robots_per_batch=config.robots_per_batch,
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
def _check_world(expected: str, world: World, source: str, error: type[Exception]) -> None:
    if expected != world.content_hash():
        raise error(
            f"{source}: field 'world_hash' does not match the world named by the config; "
            "use the config's world for every stage, or recollect / retrain"
        )


def fit_model(config: TrainConfig, x: torch.Tensor, y: torch.Tensor) -> tuple[GPModel, list]:
    """The GP the config names, fitted to (x, y) (x: the feature map's features)."""
    common = {
        "iterations": config.iterations,
        "learning_rate": config.learning_rate,
        "ard": config.kernel == "rbf",
        "prior_mean": config.prior_mean,
    }
    if config.model == "exact":
        return fit_exact_gp(x, y, optimizer=config.optimizer, **common)
    if config.model == "sgpr":
        return fit_sgpr(
            x, y, config.inducing_points, seed=config.seed, optimizer=config.optimizer, **common
        )
    return fit_svgp(
        x, y, config.inducing_points, batch_size=config.batch_size, seed=config.seed, **common
    )


def run_train(config: TrainConfig, data_dir: Path, out: Path) -> dict[str, Any]:
    """Fit the configured GP to the dataset, report held-out RMSE/NLL, save the checkpoint."""
    data = read_dataset(data_dir)
    world = load_world(config.world)
    _check_world(data.meta.get("world_hash"), world, f"{data_dir}/meta.json", DataError)
    n = len(data)
    held = int(round(config.holdout_fraction * n))
    if n - held < 2:
        raise DataError(f"{data_dir}: {n} rows leave fewer than 2 to train on; collect more")
    device = resolve_device(config.device)
    dtype = getattr(torch, config.dtype)
    torch.manual_seed(config.seed)
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(config.seed))
    x = data.inputs[perm].to(device=device, dtype=dtype)
    y = data.distances[perm].to(device=device, dtype=dtype)
    name = resolve_feature_map(config.feature_map, config.kernel, data.meta.get("robot"))
    if name == "se2" and x.shape[-1] != 3:
        raise DataError(
            f"{data_dir}: field 'feature_map' se2 needs (x, y, theta) states, the dataset's "
            f"have {x.shape[-1]} dimensions"
        )
    if name == "fk" and data.meta.get("robot") != "arm":
        raise DataError(
            f"{data_dir}: field 'kernel' fk needs an arm's dataset, this one is the "
            f"{data.meta.get('robot')} robot's; use kernel rbf"
        )
    features = feature_map(name, data.meta)
    t0 = time.perf_counter()
    model, losses = fit_model(config, features(x[held:]), y[held:])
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
    if held:
        mean, var = GPPredictor.from_model(model, feature_map=features).predict(x[:held])
        err = mean - y[:held]
        metrics["holdout_rmse"] = float(err.square().mean().sqrt())
        metrics["holdout_nll"] = float(
            (0.5 * (err.square() / var + torch.log(2 * math.pi * var))).mean()
        )
    save_checkpoint(
        out,
        model,
        {
            "robot": data.meta.get("robot"),
            "kernel": config.kernel,
            **features.meta(),
            "state_dim": int(x.shape[-1]),
            "world_hash": data.meta.get("world_hash"),
            "data_hash": data.content_hash(),
            "metrics": metrics,
            "train_config": config.model_dump(mode="json", exclude={"world"}),
        },
        num_train=n - held,
    )
    _write_run_files(out, config, metrics)
    return {**metrics, "hyperparameters": model.hyperparameters(), "out": str(out)}


# --------------------------------------------------------------------------- plan
VALIDATORS = {"dense": DenseValidator, "shgo": ShgoValidator, "certified": CertifiedValidator}


def build_validator(
    config: ValidatorConfig,
    predictor: GPPredictor,
    delta: float | None,
    world: World | Scene,
    robot: Robot,
) -> Validator:
    """The validator named by the plan config, with its settings (geometric ignores delta)."""
    if config.kind == "geometric":
        return GeometricValidator(world, robot)
    if delta is None:
        raise ConfigError(f"validator '{config.kind}' needs a delta")
    return VALIDATORS[config.kind](predictor, delta, **config.model_dump(exclude={"kind"}))


FIELD_HEADINGS = 8  # a car's g-field picture shows the worst of this many headings


def g_field(validator: EdgeValidator, bounds: np.ndarray, resolution: int, state_dim: int = 2):
    """g on a resolution x resolution grid over the bounds (for pictures); for (x, y, theta)
    states the minimum over FIELD_HEADINGS headings."""
    from ccgp_torch.viz.rerun_log import GField

    xs = np.linspace(*bounds[0], resolution)
    ys = np.linspace(*bounds[1], resolution)
    grid = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)  # (H W, 2), row-major in y
    if state_dim == 2:
        g = validator.g(grid)
    else:
        headings = np.linspace(-np.pi, np.pi, FIELD_HEADINGS, endpoint=False)
        g = np.min(
            [validator.g(np.column_stack([grid, np.full(len(grid), h)])) for h in headings], 0
        )
    return GField(xs, ys, g.reshape(resolution, resolution))


def run_plan(
    config: PlanConfig,
    checkpoint: Path,
    out: Path,
    spawn: bool = False,
    connect: str | None = None,
) -> dict[str, Any]:
    """Plan with the CCGP validator; write path.json, metrics.json, plan.rrd and plan.png.

    Raises:
        NoSolutionError: after writing every output, when no exact solution was found.
    """
    # Imported here so that collect and train never load OMPL, rerun or matplotlib.
    from ccgp_torch.planning import plan_path
    from ccgp_torch.viz.figures import plot_plan
    from ccgp_torch.viz.rerun_log import log_plan, log_trials, open_recording

    world = load_world_for(config.robot.kind, config.world)
    model, meta = load_checkpoint(checkpoint, resolve_device(config.device))
    _check_world(meta.get("world_hash"), world, f"{checkpoint}/meta.json", CheckpointError)
    if meta.get("robot") != config.robot.kind:
        raise CheckpointError(
            f"{checkpoint}/meta.json: field 'robot' is {meta.get('robot')!r}, but the plan "
            f"config's robot is {config.robot.kind!r}; train a model for this robot"
        )
    robot = make_robot(config.robot)
    state_dim = meta.get("state_dim", meta["input_dim"])
    if state_dim != robot.state_dim:
        raise CheckpointError(
            f"{checkpoint}/meta.json: field 'state_dim' is {state_dim}; the {config.robot.kind} "
            f"robot's states have {robot.state_dim}"
        )
    for name in ("start", "goal"):
        if len(getattr(config, name)) != robot.state_dim:
            raise ConfigError(
                f"field '{name}': {len(getattr(config, name))} values, but the "
                f"{config.robot.kind} robot's states have {robot.state_dim}"
            )
    predictor = GPPredictor.from_checkpoint(model, meta, config.variance == "predictive")
    validator = build_validator(config.validator, predictor, config.delta, world, robot)
    # g for the report and the pictures, counted apart from the planner's validator.
    reporter = DenseValidator(predictor, config.delta)
    start, goal = np.asarray(config.start), np.asarray(config.goal)
    result = plan_path(
        validator,
        robot.state_bounds(world),
        start,
        goal,
        planner=config.planner,
        time_limit=config.time,
        goal_threshold=config.goal_threshold,
        step_range=config.range,
        seed=config.seed,
        progress=True,
        turning_radius=robot.turning_radius,
    )
    stats = validator.stats.as_dict()
    trials = None
    if result.exact and config.trials:
        trials = execute_path(
            robot,
            world,
            result.states,
            config.trials,
            seed=task_seeds(config.seed, 1)[0],
            waypoint_spacing=config.waypoint_spacing,
        )
    dense = (
        robot.reference_path(result.states, REPORT_SPACING)
        if result.solved
        else np.zeros((0, robot.state_dim))
    )
    dense_g = reporter.g(dense) if len(dense) else np.zeros(0)
    min_g = float(dense_g.min()) if len(dense_g) else None
    path_json = {
        "states": result.states.tolist(),
        "solved": result.solved,
        "exact": result.exact,
        "delta": config.delta,
        "threshold_c": reporter.c,
        "planner": config.planner,
        "validator": config.validator.kind,
        "min_g": min_g,
        "planning_time_s": result.planning_time_s,
        "length": result.length,
    }
    metrics = {
        **{k: v for k, v in path_json.items() if k != "states"},
        "waypoints": len(result.states),
        "tree_vertices": len(result.tree_vertices),
        "motion_checks": result.motion_checks,
        "validator_stats": stats,
        "edge_time_ms": validator.stats.edge_time_ms,
        "negative_variances_clamped": predictor.negative_variances,
        "execution": trials.summary() if trials else None,
    }
    atomic_write_json(out / "path.json", path_json)
    _write_run_files(out, config, metrics)

    title = f"{config.planner} + CCGP ({config.validator.kind}), delta = {config.delta}"
    if trials:
        title += f"\n{100 * trials.success_rate:.0f} % of {config.trials} executions succeeded"
    rec = open_recording("ccgp_plan", out / "plan.rrd", spawn=spawn, connect=connect)
    png = io.BytesIO()
    if isinstance(world, Scene):
        _arm_pictures(rec, png, world, robot, dense, dense_g, reporter.c, title, trials)
    else:
        field = g_field(reporter, world.bounds, config.field_resolution, robot.state_dim)
        # Pictures are in the plane (a car's heading dropped).
        tree = (result.tree_vertices[:, :2], result.tree_edges)
        log_plan(rec, world, field, reporter.c, *tree, dense[:, :2], dense_g, start[:2], goal[:2])
        if trials:
            tracks = trials.trajectories[..., :2]
            log_trials(rec, tracks, trials.steps, trials.success)
        plot_plan(png, world, field, reporter.c, *tree, dense[:, :2], title, trials)
    rec.flush()
    atomic_write_bytes(out / "plan.png", png.getvalue())
    if not result.exact:
        raise NoSolutionError(
            f"{config.planner} found no exact solution within {config.time} s (outputs and the "
            f"partial tree are in {out}); raise --time, raise delta, or check the start and goal"
        )
    return {**metrics, "out": str(out)}


def _arm_pictures(
    rec: Any,
    png: io.BytesIO,
    scene: Scene,
    robot: Robot,
    dense: np.ndarray,
    dense_g: np.ndarray,
    c: float,
    title: str,
    trials: Any,
) -> None:
    """An arm's plan.rrd (3D) and plan.png (top and side views) of the densified path."""
    from ccgp_torch.viz.figures import plot_arm_plan
    from ccgp_torch.viz.rerun_log import log_arm_plan

    frames = robot.joint_positions(dense) if len(dense) else np.zeros((0, 1, 3))
    tips = success = None
    if trials:  # one batched FK of every trial, then each cut at its last step
        tip_tracks = robot.joint_positions(trials.trajectories)[..., -1, :]  # (N, T + 1, 3)
        tips = [t[: n + 1] for t, n in zip(tip_tracks, trials.steps, strict=True)]
        success = trials.success
    log_arm_plan(rec, scene, frames, dense_g, c, tips, success)
    plot_arm_plan(png, scene, frames, dense_g, c, title, tips, success)
