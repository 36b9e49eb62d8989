"""Experiment sweeps: setups x start/goal pairs x delta (or a budgeted planner's risk) x
planners, every path executed N times.

A setup is one world, one dataset and one model (collected and trained by the stages, resuming
from what is on disk in `DIR/<setup>/`). Each (setup, start/goal pair) is an independent task
seeded from the experiment's seed and the pair's index (ccgp_torch.seeds), so the numbers do
not depend on the number of workers or the backend; a cell (planner, delta) runs the same
plan_and_execute as `ccgp plan`. Its rows are written atomically to
`DIR/<setup>/cells/pair-NNNNN.json`, and a rerun skips the pairs already there.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ccgp_torch.config import (
    CollectConfig,
    ExperimentConfig,
    ExperimentSize,
    PairSampling,
    TrainConfig,
    dump_config,
    load_config,
    robot_differences,
)
from ccgp_torch.data import read_dataset
from ccgp_torch.errors import ConfigError, PlanningError
from ccgp_torch.files import atomic_write_json, atomic_write_text
from ccgp_torch.gp import GPPredictor
from ccgp_torch.gp.checkpoint import read_checkpoint_meta
from ccgp_torch.parallel import Backend, map_tasks
from ccgp_torch.planning.records import SweepRow
from ccgp_torch.planning.risk import step_probability
from ccgp_torch.robots import Robot, make_robot
from ccgp_torch.seeds import task_seeds
from ccgp_torch.worlds import Scene, World, load_world

MAX_DRAWS_PER_PAIR = 10_000


def sample_pairs(
    robot: Robot, world: World | Scene, count: int, sampling: PairSampling, seed: int
) -> list[tuple[list[float], list[float]]]:
    """Start/goal pairs from `sampling`, inside the robot's state bounds, clear of obstacles and
    far enough apart. The bounds cover the position (an arm: every joint); a car's heading is
    uniform in [-pi, pi) unless its mean gives one."""
    rng = np.random.default_rng(seed)
    bounds = robot.state_bounds(world)
    lo, hi, dims = bounds[:, 0], bounds[:, 1], len(bounds)

    def draw(mean: tuple[float, ...] | None, std: float) -> np.ndarray:
        position = rng.uniform(lo, hi) if mean is None else rng.normal(mean[:dims], std)
        if robot.state_dim == dims:
            return position
        if mean is not None and len(mean) == robot.state_dim:
            return np.r_[position, mean[-1]]
        return np.r_[position, rng.uniform(-np.pi, np.pi)]

    pairs: list[tuple[list[float], list[float]]] = []
    for _ in range(MAX_DRAWS_PER_PAIR * count):
        if len(pairs) == count:
            return pairs
        ends = np.stack(
            [
                draw(sampling.start_mean, sampling.start_std),
                draw(sampling.goal_mean, sampling.goal_std),
            ]
        )
        position = ends[:, :dims]
        if np.any(position < lo) or np.any(position > hi):
            continue
        d = robot.clearance(world, torch.as_tensor(ends)).numpy()
        if (
            d.min() >= sampling.min_clearance
            and np.linalg.norm(position[1] - position[0]) >= sampling.min_separation
        ):
            pairs.append((ends[0].tolist(), ends[1].tolist()))
    if len(pairs) == count:
        return pairs
    raise ConfigError(
        f"field 'pair_sampling': drew only {len(pairs)} of {count} start/goal pairs that are "
        "in the bounds, clear of obstacles and far enough apart; lower min_clearance or "
        "min_separation, or move the means"
    )


@dataclass(frozen=True)
class PairTask:
    """One start/goal pair of one setup: every planner and delta of the sweep plans it.

    `seed` is the pair's plan seed (ccgp_torch.seeds); its rows go to `out`, under the
    `fingerprint` of what made them (a rerun reuses them only when it matches).
    """

    setup: str
    index: int
    start: tuple[float, ...]
    goal: tuple[float, ...]
    seed: int
    world: Path
    checkpoint: Path
    config: ExperimentConfig
    size: ExperimentSize
    out: Path
    fingerprint: str


def run_pair(task: PairTask) -> list[SweepRow]:
    """All planners and deltas for one start/goal pair of one setup (runs in its own process),
    each cell through planning.workflow with the plan config ExperimentConfig.plan_config gives."""
    from ccgp_torch.gp.loading import load_predictor
    from ccgp_torch.planning.workflow import lqg_mp_and_execute, plan_and_execute

    config, size = task.config, task.size
    world = load_world(task.world)
    robot = make_robot(config.robot)
    predictors: dict[tuple[str, str], GPPredictor] = {}  # by (variance, device)
    rows: list[SweepRow] = []
    for spec in config.planners:
        levels: list[tuple[float | None, float | None]]
        if spec.uses_delta:
            levels = [(d, None) for d in size.deltas]
        elif spec.budgeted:
            levels = [(None, r) for r in size.risks]
        else:
            levels = [(None, None)]
        for delta, risk in levels:
            plan = config.plan_config(
                spec, task.world, task.start, task.goal, task.seed, delta, size.trials, risk
            )
            key = (plan.variance, plan.device)
            if key not in predictors:
                predictors[key] = load_predictor(task.checkpoint, plan, world, robot)
            predictor = predictors[key]
            row: SweepRow = {
                "setup": task.setup,
                "pair": task.index,
                "planner": spec.name,
                "delta": delta,
                "risk": risk,
                "start": list(task.start),
                "goal": list(task.goal),
            }
            try:
                if spec.method == "lqg_mp":
                    candidates = size.candidates or spec.candidates
                    outcome = lqg_mp_and_execute(plan, candidates, predictor, world, robot)
                else:
                    outcome = plan_and_execute(plan, predictor, world, robot)
            except PlanningError as exc:  # e.g. a start too near an obstacle for this delta
                rows.append({**row, "solved": False, "error": str(exc)})
                continue
            row.update(outcome.row())
            if outcome.failure is not None:
                row["error"] = str(outcome.failure)
            trials = outcome.trials
            if trials is not None and config.record_min_distances:
                row["min_distances"] = trials.min_distance.tolist()
            if trials is not None and config.calibration:
                p = predictor.collision_probability(*predictor.predict_numpy(trials.waypoints))
                row["calibration"] = {
                    "predicted": p.tolist(),
                    "predicted_step": step_probability(predictor, trials.waypoints).tolist(),
                    "visits": trials.visits.tolist(),
                    "hits": trials.hits.tolist(),
                }
            rows.append(row)
    atomic_write_json(task.out, {"fingerprint": task.fingerprint, "rows": rows})
    return rows


def prepare_setups(config: ExperimentConfig, out: Path) -> list[tuple[str, Path, Path]]:
    """Collect and train every setup whose data or model is missing or was made by another
    config (or from other data), but those that name their model: (name, world, checkpoint)."""
    from ccgp_torch.stages import run_collect, run_train

    prepared = []
    for setup in config.setups:
        world = setup.world or config.world
        if setup.model is not None:
            read_checkpoint_meta(setup.model)  # a clear error now, not in every pair's plan
            prepared.append((setup.name, world, setup.model))
            continue
        where = [f"world={world}"]
        collect_cfg = load_config(CollectConfig, config.collect, where + list(setup.collect_set))
        train_cfg = load_config(TrainConfig, config.train, where + list(setup.train_set))
        if collect_cfg.robot.kind != config.robot.kind:
            raise ConfigError(
                f"{config.collect}: field 'robot.kind' is {collect_cfg.robot.kind!r}, but the "
                f"experiment's robot is {config.robot.kind!r}; collect with the executing robot"
            )
        differences = robot_differences(collect_cfg.robot, config.robot)
        if differences:  # its models would be refused by every plan (gp/loading.py)
            raise ConfigError(
                f"{config.collect} (setup {setup.name!r}): "
                + "; ".join(f"field 'robot.{n}' is {a!r}, the experiment's robot has {b!r}"
                            for n, a, b in differences)
                + "; collect with the executing robot"
            )  # fmt: skip
        root = out / setup.name
        if not _made_by(root / "data", collect_cfg):  # collection resumes its finished shards
            run_collect(collect_cfg, root / "data")
        data_hash = read_dataset(root / "data").content_hash()
        model = root / "model"
        if not _made_by(model, train_cfg) or read_checkpoint_meta(model).data_hash != data_hash:
            run_train(train_cfg, root / "data", model)
        prepared.append((setup.name, world, root / "model"))
    return prepared


def _made_by(directory: Path, config: Any) -> bool:
    """Whether `directory` holds a finished stage run of exactly this resolved config."""
    written = directory / "config.yaml"
    return (
        (directory / "meta.json").is_file()
        and written.is_file()
        and (written.read_text() == dump_config(config))
    )


def _cell_fingerprint(config: ExperimentConfig, size: ExperimentSize, checkpoint: Path) -> str:
    """What a cell's rows depend on: the experiment's planning settings and size, and the
    model (its meta.json, which changes with every retraining). Not the number of pairs: pair
    i and its seed are the same for any count, so a sweep can grow."""
    blob = json.dumps(
        [
            config.model_dump(mode="json", exclude={"workers", "quick", "full"}),
            size.model_dump(mode="json", exclude={"pairs"}),
            (checkpoint / "meta.json").read_text(),
        ],
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def _cached_rows(path: Path, fingerprint: str) -> list[SweepRow] | None:
    """The rows of a finished cell made under `fingerprint`, else None."""
    if not path.is_file():
        return None
    cell = json.loads(path.read_text())
    if isinstance(cell, dict) and cell.get("fingerprint") == fingerprint:
        return cell["rows"]
    return None


def run_experiment(
    config: ExperimentConfig,
    out: Path,
    quick: bool = False,
    workers: int | None = None,
    backend: Backend = "pool",
    address: str | None = None,
) -> list[SweepRow]:
    """Run (or resume) an experiment into `out`; returns every row."""
    size = config.quick if quick else config.full
    budgeted = [p.name for p in config.planners if p.budgeted]
    if budgeted and not size.risks:
        which = "quick" if quick else "full"
        raise ConfigError(
            f"field '{which}.risks': empty, but planner {budgeted[0]!r} plans to path budgets; "
            "list them, e.g. risks: [0.05]",
            f"{which}.risks",
        )
    seeds = task_seeds(config.seed, size.pairs)
    tasks, rows = [], []
    robot = make_robot(config.robot)
    for name, world_path, checkpoint in prepare_setups(config, out):
        world = load_world(world_path)
        pairs = sample_pairs(robot, world, size.pairs, config.pair_sampling, config.seed)
        cells = out / name / "cells"
        cells.mkdir(parents=True, exist_ok=True)
        fingerprint = _cell_fingerprint(config, size, checkpoint)
        for i, ((s, g), seed) in enumerate(zip(pairs, seeds, strict=True)):
            path = cells / f"pair-{i:05d}.json"
            cached = _cached_rows(path, fingerprint)
            if cached is not None:
                rows += cached
                continue
            task = PairTask(
                name,
                i,
                tuple(s),
                tuple(g),
                seed,
                world_path,
                checkpoint,
                config,
                size,
                path,
                fingerprint,
            )
            tasks.append((task,))
    for result in map_tasks(
        run_pair,
        tasks,
        workers=workers or config.workers,
        desc="start/goal pairs",
        isolated=True,
        backend=backend,
        address=address,
    ):
        rows += result
    atomic_write_text(out / "config.yaml", dump_config(config))
    order = {setup.name: k for k, setup in enumerate(config.setups)}
    rows.sort(
        key=lambda r: (
            order[r["setup"]],
            r["pair"],
            r["planner"],
            r["delta"] or 0.0,
            r.get("risk") or 0.0,
        )
    )
    atomic_write_json(out / "results.json", rows)
    return rows
