"""The pipeline's stages: collect, train, plan, each from a validated config into a run directory.

Each stage writes its resolved `config.yaml` and `metrics.json` beside its outputs and returns
a typed summary for the CLI to print. Stages own file I/O and logging; the numerical parts
below them take plain arguments.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from pydantic import BaseModel

from ccgp_torch.collect import DatasetPlan, collect_datasets, plan_dataset
from ccgp_torch.config import CollectConfig, PlanConfig, TrainConfig, WorldConfig, dump_config
from ccgp_torch.config.loading import load_world_config
from ccgp_torch.data import DatasetMeta, read_dataset
from ccgp_torch.devices import resolve_device
from ccgp_torch.errors import ConfigError, NoSolutionError
from ccgp_torch.files import atomic_write_json, atomic_write_text, display_path
from ccgp_torch.gp import KINDS, FitOptions, freeze, save_checkpoint
from ccgp_torch.gp.checkpoint import Calibration, Hyperparameters
from ccgp_torch.gp.linalg import gaussian_nll
from ccgp_torch.gp.noise import default_knots
from ccgp_torch.parallel import Backend, intra_op_threads
from ccgp_torch.robots import ROBOTS, Robot, make_robot
from ccgp_torch.scenes import scene_configs, scene_directory, write_scene_index
from ccgp_torch.seeds import SCENE, derive
from ccgp_torch.training_rows import training_rows
from ccgp_torch.worlds import Scene, World, load_world
from ccgp_torch.worlds.world import bounded_world

if TYPE_CHECKING:
    from ccgp_torch.planning.workflow import PlanOutcome


def load_world_for(robot_kind: str, path: Path) -> World | Scene:
    """The world a stage config names, checked to be the kind its robot moves in (the robot's
    `world_type`: a 3D Scene for an arm, a 2D World for the planar robots)."""
    world = load_world(path)
    robot = ROBOTS[robot_kind]
    if not isinstance(world, robot.world_type):
        raise ConfigError(
            f"field 'world': the {robot_kind} robot needs {robot.world_words}; {path} is not one"
        )
    return world


def _write_run_files(out: Path, config: BaseModel, metrics: Mapping[str, object]) -> None:
    atomic_write_text(out / "config.yaml", dump_config(config))
    atomic_write_json(out / "metrics.json", metrics)


# --------------------------------------------------------------------------- collect
@dataclass(frozen=True)
class CollectSummary:
    """What `run_collect` did (its metrics.json)."""

    rows: int
    shards: int
    fraction_negative: float
    wall_time_s: float
    out: str


def run_collect(
    config: CollectConfig, out: Path, backend: Backend = "pool", address: str | None = None
) -> CollectSummary:
    """Collect the dataset into `out` (resuming from shards already there), or with
    `config.scenes` one per scene (scenes.py); shards run on the local pool (config.workers
    processes) or on Ray."""
    t0 = time.perf_counter()
    if not config.scenes:
        world = load_world_for(config.robot.kind, config.world)
        plans = [_plan_world(config, world, out)]
    else:
        plans = _plan_scenes(config, out)
    collect_datasets(plans, config.workers, backend, address)
    if config.scenes:
        write_scene_index(out, [plan.out.name for plan in plans])
    distances = torch.cat([read_dataset(plan.out).distances for plan in plans])
    summary = CollectSummary(
        rows=len(distances),
        shards=sum(len(plan.rows) for plan in plans),
        fraction_negative=float((distances < 0).double().mean()),
        wall_time_s=time.perf_counter() - t0,
        out=str(out),
    )
    _write_run_files(out, config, asdict(summary))
    return summary


def _plan_scenes(config: CollectConfig, out: Path) -> list[DatasetPlan]:
    """A dataset per scene of the world file's generator (scenes.py), each with its own
    collect seed (seeds.py)."""
    if config.robot.kind != "linear":
        raise ConfigError(
            "field 'scenes': a scene set is for a scene-independent model, which the linear "
            f"robot has (feature_map: clearances); the {config.robot.kind} robot has none yet",
            "scenes",
        )
    world_config = load_world_config(config.world)
    if not isinstance(world_config, WorldConfig):
        raise ConfigError(f"{config.world}: field 'scenes' needs a 2D world", "scenes")
    plans = []
    for index, scene in enumerate(scene_configs(world_config, config.scenes, config.world)):
        name = scene_directory(scene)
        world = bounded_world(scene, config.world, f" (its scene {name})")
        seed = derive(config.seed, index, SCENE)
        scene_config = config.model_copy(update={"seed": seed})
        plans.append(_plan_world(scene_config, world, out / name, scene.model_dump(mode="json")))
    return plans


def _plan_world(
    config: CollectConfig, world: World | Scene, out: Path, world_config: dict | None = None
) -> DatasetPlan:
    """The shards of one dataset in `world` (a scene's: with its resolved `world_config`)."""
    robot = make_robot(config.robot)
    # record_swept, focus and scenes only where set: earlier datasets keep their fingerprints.
    unset = set() if config.record_swept else {"record_swept"}
    unset |= set() if config.focus else {"focus", "focus_fraction"}
    unset |= set() if config.scenes else {"scenes"}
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
    meta = DatasetMeta(
        robot=config.robot.kind,
        state_dim=robot.state_dim,
        **({"kinematics": robot.kinematics} if robot.kinematics else {}),
        **({"self_pairs_hash": measured} if len(pairs) else {}),
        world_hash=world.content_hash(),
        world=display_path(config.world),
        **({"world_config": world_config} if world_config else {}),
        label_state=config.label_state,
        label=config.label,
        seed=config.seed,
        config=config.model_dump(mode="json", exclude={"world", "workers", "threads"} | unset),
    )
    return plan_dataset(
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
        threads=config.threads,
        meta=meta,
    )


# --------------------------------------------------------------------------- train
def fit_options(config: TrainConfig, robot: str | None = None) -> FitOptions:
    """The fit settings of a train config (the fk kernel's RBF has one lengthscale; a
    geometric noise's knots default by `robot`)."""
    knots = None
    if config.noise == "geometric":
        knots = tuple(config.noise_knots or default_knots(robot))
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
        noise_knots=knots,
    )


@dataclass(frozen=True)
class TrainMetrics:
    """What a fit measured (metrics.json, and the checkpoint's `metrics`); the held-out
    figures are None without held-out pairs."""

    model: str
    kernel: str
    train_rows: int
    holdout_rows: int
    final_loss: float
    fit_time_s: float
    device: str
    holdout_rmse: float | None = None
    holdout_nll: float | None = None

    def record(self) -> dict[str, object]:
        return {k: v for k, v in asdict(self).items() if v is not None}


@dataclass(frozen=True)
class TrainSummary:
    """What `run_train` did: its metrics, the fitted hyperparameters and where it wrote."""

    metrics: TrainMetrics
    hyperparameters: Hyperparameters
    out: str


def run_train(config: TrainConfig, data_dir: Path | Sequence[Path], out: Path) -> TrainSummary:
    """Fit the configured GP to the dataset (or the scenes pooled from a scene set or several
    datasets: training_rows.py), report held-out RMSE/NLL, save the checkpoint (on
    config.threads torch and BLAS threads)."""
    with intra_op_threads(config.threads):
        return _train(config, data_dir, out)


def _train(config: TrainConfig, data_dir: Path | Sequence[Path], out: Path) -> TrainSummary:
    device = resolve_device(config.device)
    rows = training_rows(
        config, data_dir, {"device": device, "dtype": getattr(torch, config.dtype)}
    )
    held, y = rows.held, rows.labels
    t0 = time.perf_counter()
    targets = y[held:] - rows.prior[held:]  # with the geometric mean, what the noise adds to d
    options = fit_options(config, rows.meta.robot)
    model, losses = KINDS[config.model].fit(rows.inputs[held:], targets, options, rows.prior[held:])
    metrics = TrainMetrics(
        config.model, config.kernel, len(y) - held, held, losses[-1],
        time.perf_counter() - t0, str(device),
    )  # fmt: skip
    calibration = None
    if held:
        frozen = freeze(model, include_noise=False)  # of the GP's inputs, computed per world
        residual, latent = frozen.predict(rows.inputs[:held])
        mean = residual + rows.prior[:held]
        noise = frozen.noise_at(rows.prior[:held])  # the prior is d_geom with a geometric noise
        rmse = float((mean - y[:held]).square().mean().sqrt())
        nll = gaussian_nll(mean, latent + noise, y[:held])
        metrics = replace(metrics, holdout_rmse=rmse, holdout_nll=nll)
        if config.calibration == "conformal":
            scores_of = rows.scores_of[:held]
            keep = ~torch.isnan(scores_of)  # steps that start in collision (swept)
            x = rows.states[:held][keep]
            noises = noise[keep] if isinstance(noise, torch.Tensor) else None
            calibration = Calibration(x, scores_of[keep], mean[keep], latent[keep], noises)
    meta = save_checkpoint(
        out,
        model,
        num_train=len(y) - held,
        calibration=calibration,
        robot=rows.meta.robot,
        **({"robot_config": rows.meta.config["robot"]} if "robot" in rows.meta.config else {}),
        kernel=config.kernel,
        feature_map=rows.features.name,
        **({"kinematics": rows.features.kinematics} if rows.features.kinematics else {}),
        state_dim=int(rows.states.shape[-1]),
        world_hash=rows.world_hash,
        **({"world": display_path(rows.world)} if rows.world else {"scenes": rows.scenes}),
        data_hash=rows.data_hash,
        label=rows.meta.label,
        **({"calibration_bins": config.calibration_bins} if config.calibration_bins > 1 else {}),
        metrics=metrics.record(),
        train_config=config.model_dump(mode="json", exclude={"world"}),
    )
    _write_run_files(out, config, metrics.record())
    return TrainSummary(metrics, meta.hyperparameters, str(out))


# --------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class PlanSummary:
    """What `run_plan` did: the outcome (path, validator, executions, bound), the robot that
    executed it, the variances clamped on the way, and where it wrote."""

    outcome: PlanOutcome
    robot: Robot
    negative_variances: int
    out: str


def run_plan(
    config: PlanConfig,
    checkpoint: Path,
    out: Path,
    spawn: bool = False,
    connect: str | None = None,
) -> PlanSummary:
    """Plan and execute (planning.workflow.plan_and_execute); write path.json, metrics.json,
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
    assert validator is not None  # an OMPL plan's (only LQG-MP's outcome has none)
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
    return PlanSummary(outcome, robot, predictor.negative_variances, str(out))
