"""Experiment sweeps: setups x start/goal pairs x delta x planners, every path executed N times.

A setup is one world, one dataset and one model (collected and trained by the stages, resuming
from what is on disk in `DIR/<setup>/`). Each (setup, start/goal pair) is an independent task
run in a fresh process (OMPL seeds once per process), seeded from the experiment's seed and the
pair's index, so the numbers do not depend on the number of workers or the backend; its rows
are written atomically to `DIR/<setup>/cells/pair-NNNNN.json`, and a rerun skips the pairs
already there.
"""

from __future__ import annotations

import json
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
    load_config,
)
from ccgp_torch.errors import ConfigError, PlanningError
from ccgp_torch.files import atomic_write_json
from ccgp_torch.parallel import Backend, map_tasks, task_seeds
from ccgp_torch.paths import path_length
from ccgp_torch.robots import Robot, make_robot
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
        given = mean is not None and len(mean) == robot.state_dim
        return np.r_[position, mean[-1] if given else rng.uniform(-np.pi, np.pi)]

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


def run_pair(
    setup: str,
    index: int,
    start: list[float],
    goal: list[float],
    seed: int,
    checkpoint: str,
    world_path: str,
    config_json: str,
    size_json: str,
    out: str,
) -> list[dict[str, Any]]:
    """All planners and deltas for one start/goal pair of one setup (runs in a fresh process)."""
    from ccgp_torch.chance import collision_probability
    from ccgp_torch.evaluate import execute_path
    from ccgp_torch.gp import GPPredictor, load_checkpoint
    from ccgp_torch.lqg_mp import plan_lqg_mp
    from ccgp_torch.planning import plan_path
    from ccgp_torch.stages import build_validator

    config = ExperimentConfig.model_validate_json(config_json)
    size = ExperimentSize.model_validate_json(size_json)
    world = load_world(world_path)
    model, meta = load_checkpoint(checkpoint)
    predictor = GPPredictor.from_checkpoint(model, meta)
    robot = make_robot(config.robot)
    s, g = np.asarray(start), np.asarray(goal)
    rows = []
    for spec in config.planners:
        for delta in size.deltas if spec.uses_delta else (None,):
            row = {"setup": setup, "pair": index, "planner": spec.name, "delta": delta}
            if spec.method == "lqg_mp":
                result = plan_lqg_mp(
                    world,
                    robot,
                    s,
                    g,
                    planner=spec.planner,
                    candidates=size.candidates or spec.candidates,
                    time_per_candidate=spec.time,
                    waypoint_spacing=config.waypoint_spacing,
                    seed=seed,
                )
                states = result.states
                row.update(solved=len(states) > 0, planning_time_s=result.planning_time_s)
            else:
                validator = build_validator(spec.validator, predictor, delta, world, robot)
                try:
                    result = plan_path(
                        validator,
                        robot.state_bounds(world),
                        s,
                        g,
                        planner=spec.planner,
                        time_limit=spec.time,
                        goal_threshold=config.goal_threshold,
                        seed=seed,
                        turning_radius=robot.turning_radius,
                    )
                except PlanningError as exc:  # e.g. a start too near an obstacle for this delta
                    rows.append({**row, "solved": False, "error": str(exc)})
                    continue
                states = result.states
                row.update(
                    length=result.length,
                    solved=result.exact,
                    planning_time_s=result.planning_time_s,
                    edges=validator.stats.edges,
                    edge_time_ms=validator.stats.edge_time_ms,
                )
            if row["solved"]:
                trials = execute_path(
                    robot,
                    world,
                    states,
                    size.trials,
                    seed=seed,
                    waypoint_spacing=config.waypoint_spacing,
                )
                row.setdefault("length", path_length(states))
                row.update(**trials.summary())
                if config.record_min_distances:
                    row["min_distances"] = trials.min_distance.tolist()
                if config.calibration:
                    mean, var = predictor.predict_numpy(trials.waypoints)
                    p = collision_probability(*map(torch.as_tensor, (mean, var)))
                    row["calibration"] = {
                        "predicted": p.tolist(),
                        "visits": trials.visits.tolist(),
                        "hits": trials.hits.tolist(),
                    }
            rows.append(row)
    atomic_write_json(Path(out), rows)
    return rows


def prepare_setups(config: ExperimentConfig, out: Path) -> list[tuple[str, Path, Path]]:
    """Collect and train every setup that lacks its data or model: (name, world, checkpoint)."""
    from ccgp_torch.stages import run_collect, run_train

    prepared = []
    for setup in config.setups:
        world = setup.world or config.world
        where = [f"world={world}"]
        collect_cfg = load_config(CollectConfig, config.collect, where + list(setup.collect_set))
        train_cfg = load_config(TrainConfig, config.train, where + list(setup.train_set))
        if collect_cfg.robot.kind != config.robot.kind:
            raise ConfigError(
                f"{config.collect}: field 'robot.kind' is {collect_cfg.robot.kind!r}, but the "
                f"experiment's robot is {config.robot.kind!r}; collect with the executing robot"
            )
        root = out / setup.name
        if not (root / "data" / "meta.json").is_file():
            run_collect(collect_cfg, root / "data")
        if not (root / "model" / "meta.json").is_file():
            run_train(train_cfg, root / "data", root / "model")
        prepared.append((setup.name, world, root / "model"))
    return prepared


def run_experiment(
    config: ExperimentConfig,
    out: Path,
    quick: bool = False,
    workers: int | None = None,
    backend: Backend = "pool",
    address: str | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) an experiment into `out`; returns every row."""
    size = config.quick if quick else config.full
    seeds = task_seeds(config.seed, size.pairs)
    tasks, rows = [], []
    robot = make_robot(config.robot)
    for name, world_path, checkpoint in prepare_setups(config, out):
        world = load_world(world_path)
        pairs = sample_pairs(robot, world, size.pairs, config.pair_sampling, config.seed)
        cells = out / name / "cells"
        cells.mkdir(parents=True, exist_ok=True)
        for i, ((s, g), seed) in enumerate(zip(pairs, seeds, strict=True)):
            path = cells / f"pair-{i:05d}.json"
            if path.is_file():
                rows += json.loads(path.read_text())
                continue
            tasks.append(
                (
                    name,
                    i,
                    s,
                    g,
                    seed,
                    str(checkpoint),
                    str(world_path),
                    config.model_dump_json(),
                    size.model_dump_json(),
                    str(path),
                )
            )
    for result in map_tasks(
        run_pair,
        tasks,
        workers=workers or config.workers,
        desc="start/goal pairs",
        fresh_process=True,
        backend=backend,
        address=address,
    ):
        rows += result
    order = {setup.name: k for k, setup in enumerate(config.setups)}
    rows.sort(key=lambda r: (order[r["setup"]], r["pair"], r["planner"], r["delta"] or 0.0))
    atomic_write_json(out / "results.json", rows)
    return rows
