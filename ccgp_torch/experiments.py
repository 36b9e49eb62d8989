"""Experiment sweeps: start/goal pairs x delta x planners, every path executed N times.

One world, one dataset and one model per experiment (collected and trained by the stages,
resuming from what is on disk). Each start/goal pair is an independent task run in a fresh
process (OMPL seeds once per process), seeded from the experiment's seed and the pair's index,
so the numbers do not depend on the number of workers; its rows are written atomically to
`DIR/cells/pair-NNNNN.json`, and a rerun skips the pairs already there.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ccgp_torch.config import (
    CollectConfig,
    ExperimentConfig,
    ExperimentSize,
    PlannerSpec,
    TrainConfig,
    load_config,
)
from ccgp_torch.errors import ConfigError, PlanningError
from ccgp_torch.files import atomic_write_json
from ccgp_torch.parallel import map_tasks, task_seeds
from ccgp_torch.paths import path_length
from ccgp_torch.worlds import World, load_world


def sample_pairs(
    world: World, count: int, min_clearance: float, min_separation: float, seed: int
) -> list[tuple[list[float], list[float]]]:
    """Uniform start/goal pairs in the bounds, clear of obstacles and far enough apart."""
    import torch

    rng = np.random.default_rng(seed)
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    pairs: list[tuple[list[float], list[float]]] = []
    while len(pairs) < count:
        s, g = rng.uniform(lo, hi), rng.uniform(lo, hi)
        d = world.signed_distance(torch.as_tensor(np.stack([s, g]))).numpy()
        if d.min() >= min_clearance and np.linalg.norm(g - s) >= min_separation:
            pairs.append((s.tolist(), g.tolist()))
    return pairs


def run_pair(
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
    """All planners and deltas for one start/goal pair (runs in a fresh process)."""
    from ccgp_torch.evaluate import execute_path
    from ccgp_torch.gp import ExactPredictor, load_checkpoint
    from ccgp_torch.lqg_mp import plan_lqg_mp
    from ccgp_torch.planning import plan_path
    from ccgp_torch.robots import LinearRobot
    from ccgp_torch.stages import build_validator

    config = ExperimentConfig.model_validate_json(config_json)
    size = ExperimentSize.model_validate_json(size_json)
    world = load_world(world_path)
    model, _ = load_checkpoint(checkpoint)
    predictor = ExactPredictor.from_model(model)
    robot = LinearRobot.from_config(config.robot)
    s, g = np.asarray(start), np.asarray(goal)
    rows = []
    for spec in config.planners:
        for delta in size.deltas if spec.uses_delta else (None,):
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
                states, solved, elapsed = (
                    result.states,
                    len(result.states) > 0,
                    result.planning_time_s,
                )
            else:
                validator = build_validator(spec.validator, predictor, delta, world)
                try:
                    result = plan_path(
                        validator,
                        world.bounds,
                        s,
                        g,
                        planner=spec.planner,
                        time_limit=spec.time,
                        goal_threshold=config.goal_threshold,
                        seed=seed,
                    )
                except PlanningError as exc:  # e.g. a start too near an obstacle for this delta
                    rows.append(_row(index, spec, delta, solved=False, error=str(exc)))
                    continue
                states, solved, elapsed = result.states, result.exact, result.planning_time_s
            row = _row(index, spec, delta, solved=solved, planning_time_s=elapsed)
            if solved:
                trials = execute_path(
                    robot,
                    world,
                    states,
                    size.trials,
                    seed=seed,
                    waypoint_spacing=config.waypoint_spacing,
                )
                row.update(length=path_length(states), **trials.summary())
            rows.append(row)
    atomic_write_json(Path(out), rows)
    return rows


def _row(index: int, spec: PlannerSpec, delta: float | None, **values: Any) -> dict[str, Any]:
    return {"pair": index, "planner": spec.name, "delta": delta, **values}


def run_experiment(
    config: ExperimentConfig, out: Path, quick: bool = False, workers: int | None = None
) -> list[dict[str, Any]]:
    """Run (or resume) an experiment into `out`; returns every row."""
    from ccgp_torch.stages import run_collect, run_train

    size = config.quick if quick else config.full
    collect_cfg = load_config(CollectConfig, config.collect)
    train_cfg = load_config(TrainConfig, config.train)
    for name, cfg in (("collect", collect_cfg), ("train", train_cfg)):
        if cfg.world != config.world:
            raise ConfigError(
                f"{getattr(config, name)}: field 'world' is {cfg.world}, but the experiment's is "
                f"{config.world}; every stage of an experiment uses one world"
            )
    world = load_world(config.world)
    if not (out / "data" / "meta.json").is_file():
        run_collect(collect_cfg, out / "data")
    if not (out / "model" / "meta.json").is_file():
        run_train(train_cfg, out / "data", out / "model")
    pairs = sample_pairs(
        world, size.pairs, config.min_clearance, config.min_separation, config.seed
    )
    seeds = task_seeds(config.seed, size.pairs)
    cells = out / "cells"
    cells.mkdir(parents=True, exist_ok=True)
    tasks, rows = [], []
    for i, ((s, g), seed) in enumerate(zip(pairs, seeds, strict=True)):
        path = cells / f"pair-{i:05d}.json"
        if path.is_file():
            rows += json.loads(path.read_text())
            continue
        tasks.append(
            (
                i,
                s,
                g,
                seed,
                str(out / "model"),
                str(config.world),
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
    ):
        rows += result
    rows.sort(key=lambda r: (r["pair"], r["planner"], r["delta"] or 0.0))
    atomic_write_json(out / "results.json", rows)
    return rows
