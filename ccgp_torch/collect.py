"""Collection: noisy rollouts along random paths -> (state, signed distance) pairs.

The paper's data: lines with endpoints uniform over the world bounds grown by `line_margin`
(the car: Dubins curves; an arm: lines in joint space), tracked by the noisy closed loop
ignoring collisions. Each step gives one pair: the waypoint the robot was sent to, and the
signed distance at where it ended up (its estimate or its true state, `label_state`), or, with
`label: swept`, the minimum distance over the segment it moved along during the step (the
event an execution counts as a collision), for the steps that start free; `label: swept_noise`
takes from that minimum the map's part, the nominal step's own (from the previous target to
the waypoint), and adds the waypoint's clearance back. `record_swept` keeps
that swept minimum beside a state label too (NaN for a step that starts in collision), so that
a model fitted to the state label can calibrate its quantiles to the step's event
(`calibration_label: swept` in train). Shards are independent seeded tasks, written
atomically; a rerun keeps the shards already on disk.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import torch

from ccgp_torch.config import CollectConfig
from ccgp_torch.config.base import default
from ccgp_torch.data import DatasetMeta, shard_is_complete, shard_name, write_manifest, write_shard
from ccgp_torch.parallel import Backend, intra_op_threads, map_tasks
from ccgp_torch.robots import Robot
from ccgp_torch.seeds import task_seeds
from ccgp_torch.worlds import Scene, World


def collect_pairs(*args, **kwargs) -> tuple[torch.Tensor, torch.Tensor]:
    """`collect_rollouts` (the same arguments): the inputs and distances only."""
    return collect_rollouts(*args, **kwargs)[:2]


def collect_rollouts(
    robot: Robot,
    world: World | Scene,
    rows: int,
    seed: int,
    label_state: str,
    line_margin: float,
    waypoint_spacing: float,
    robots_per_batch: int,
    label: str = "state",
    record_swept: bool = False,
    focus: torch.Tensor | None = None,
    focus_fraction: float = 0.0,
    pair_order: str = default(CollectConfig, "pair_order"),
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Roll out batches of robots along the robot's `training_paths` until `rows` pairs are
    collected: the linear robot and the arm along random straight lines (waypoints
    `waypoint_spacing` apart, a pair per step), the Dubins car along Dubins curves between random
    poses (a pair every `waypoint_spacing` of travel); a share `focus_fraction` of the paths
    starts or ends at one of the `focus` states (F, D) (polylines.anchor_ends). The pairs past
    `rows` are dropped from a batch in `pair_order`: "time" (every robot's later steps) or
    "rollouts" (the later robots).

    Returns:
        inputs (rows, D) target waypoints (D = 3 for the car: x, y, theta; the joint angles for
        an arm), distances (rows,) the robot's signed distance at the label state, or
        (label "swept") its minimum over the step from the previous label state (swept_noise:
        that minimum less the nominal step's, plus the waypoint's clearance), rollouts
        (rows,) the index of the rollout each pair is from, and with `record_swept` that
        minimum for every pair (NaN where the step starts in collision), else None.
    """
    generator = torch.Generator().manual_seed(seed)
    inputs: list[torch.Tensor] = []
    distances: list[torch.Tensor] = []
    rollouts: list[torch.Tensor] = []
    swept: list[torch.Tensor] = []
    while sum(len(x) for x in inputs) < rows:
        waypoints, lengths, stride = robot.training_paths(
            world, robots_per_batch, line_margin, waypoint_spacing, generator, focus, focus_fraction
        )
        rollout = robot.track(waypoints, lengths, generator)
        states = rollout.estimates if label_state == "estimate" else rollout.true_states
        mask = rollout.active & (torch.arange(len(rollout.active)) % stride == 0)[:, None]
        # A robot that has lost its path ends its rollout there: later pairs would label their
        # waypoint with the distance of a state metres away from it.
        lost = robot.off_map(world, rollout.true_states, line_margin)
        mask &= torch.cumsum(lost.int(), 0) == 0
        start = waypoints[None, :, 0]  # each robot starts at its path's first waypoint
        if label != "state" or record_swept:
            previous = torch.cat([start, states[:-1]])
            # Only steps that start free: an execution's first collision happens in a step
            # that starts free, so P(path collides) <= sum of P(step collides | it starts
            # free); a step out of an obstacle (collection ignores collisions) is no such step.
            free = torch.zeros_like(mask)
            free[mask] = robot.clearance(world, previous[mask]) >= 0
            if label != "state":
                mask = mask & free
            measured = mask & free
            step = torch.full(mask.shape, torch.nan, dtype=torch.float64)
            step[measured] = robot.swept_clearance(world, previous[measured], states[measured])
            swept.append(step[mask])
        aims = rollout.targets[mask]
        if label == "state":
            distances.append(robot.clearance(world, states[mask]))
        elif label == "swept":
            distances.append(swept[-1])
        else:  # swept_noise: what the noise sweeps beyond the nominal step, at the waypoint
            aimed_from = torch.cat([start, rollout.targets[:-1]])[mask]
            nominal = robot.swept_clearance(world, aimed_from, aims)
            distances.append(robot.clearance(world, aims) + swept[-1] - nominal)
        inputs.append(aims)
        robots = torch.arange(mask.shape[1]) + len(rollouts) * robots_per_batch
        rollouts.append(robots.expand_as(mask)[mask])
        if pair_order == "rollouts":  # the batch's pairs by rollout (in time order within one)
            order = torch.argsort(rollouts[-1], stable=True)
            for kept in (inputs, distances, rollouts, *([swept] if swept else [])):
                kept[-1] = kept[-1][order]
    steps = torch.cat(swept)[:rows] if record_swept else None
    return torch.cat(inputs)[:rows], torch.cat(distances)[:rows], torch.cat(rollouts)[:rows], steps


def _collect_shard(
    path: Path,
    fingerprint: str,
    rows: int,
    seed: int,
    robot: Robot,
    world: World | Scene,
    opts,
    threads: int | None,
) -> int:
    if not shard_is_complete(path, fingerprint, rows):
        with intra_op_threads(threads):
            x, d, ids, swept = collect_rollouts(robot, world, rows, seed, **opts)
        write_shard(path, x, d, fingerprint, ids, swept)
    return rows


@dataclass(frozen=True)
class DatasetPlan:
    """One dataset's shard tasks (for `_collect_shard`), before they run."""

    out: Path
    meta: DatasetMeta
    rows: list[int]
    tasks: list[tuple]


def plan_dataset(
    out: Path,
    robot: Robot,
    world: World | Scene,
    *,
    samples: int,
    seed: int,
    label_state: str,
    label: str,
    record_swept: bool = False,
    focus: torch.Tensor | None = None,
    focus_fraction: float = 0.0,
    line_margin: float,
    waypoint_spacing: float,
    robots_per_batch: int,
    shard_size: int,
    threads: int | None = 1,
    pair_order: str = default(CollectConfig, "pair_order"),
    meta: DatasetMeta,
) -> DatasetPlan:
    """The shards of `samples` pairs in the dataset directory `out` (created here).

    `meta` (robot, world hash, resolved config) goes into the manifest and, hashed, into each
    shard's fingerprint, so a rerun with another config never mixes in old shards.
    """
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".shard-*.tmp"):  # left by a run killed mid-write; never read
        stale.unlink()
    fingerprint = hashlib.sha256(json.dumps(meta.record(), sort_keys=True).encode()).hexdigest()
    count = math.ceil(samples / shard_size)
    rows = [min(shard_size, samples - i * shard_size) for i in range(count)]
    opts = {
        "label_state": label_state,
        "label": label,
        "record_swept": record_swept,
        "focus": focus,
        "focus_fraction": focus_fraction,
        "line_margin": line_margin,
        "waypoint_spacing": waypoint_spacing,
        "robots_per_batch": robots_per_batch,
        "pair_order": pair_order,
    }
    tasks = [
        (out / shard_name(i), fingerprint, n, s, robot, world, opts, threads)
        for i, (n, s) in enumerate(zip(rows, task_seeds(seed, count), strict=True))
    ]
    return DatasetPlan(out, meta, rows, tasks)


def collect_datasets(
    plans: list[DatasetPlan], workers: int, backend: Backend = "pool", address: str | None = None
) -> None:
    """Run every plan's shards as one set of independent tasks (the local pool or Ray: a scene
    set's scenes run side by side), then write each manifest."""
    tasks = [task for plan in plans for task in plan.tasks]
    map_tasks(_collect_shard, tasks, workers, "collect shards", backend=backend, address=address)
    for plan in plans:
        write_manifest(plan.out, plan.meta, plan.rows)


def collect_dataset(
    out: Path,
    robot: Robot,
    world: World | Scene,
    *,
    workers: int,
    backend: Backend = "pool",
    address: str | None = None,
    **settings,
) -> list[int]:
    """Collect one dataset into `out` (`settings`: plan_dataset's); returns its rows per shard."""
    plan = plan_dataset(out, robot, world, **settings)
    collect_datasets([plan], workers, backend, address)
    return plan.rows
