"""Collection: noisy rollouts along random straight lines -> (state, signed distance) pairs.

The paper's data: lines with endpoints uniform over the world bounds grown by `line_margin`,
tracked by the noisy closed loop ignoring collisions. Each step gives one pair: the waypoint
the robot was sent to, and the signed distance at where it ended up (its estimate or its
true state, `label_state`). Shards are independent seeded tasks, written atomically; a rerun
keeps the shards already on disk.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import torch

from ccgp_torch.data import shard_is_complete, shard_name, write_manifest, write_shard
from ccgp_torch.parallel import Backend, map_tasks, task_seeds
from ccgp_torch.robots import LinearRobot
from ccgp_torch.worlds import World


def random_lines(
    world: World, count: int, margin: float, spacing: float, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Straight-line waypoint paths with endpoints uniform over the bounds grown by `margin`.

    Returns:
        waypoints (count, W, 2) padded with each line's goal, and lengths (count,).
    """
    b = torch.as_tensor(world.bounds, dtype=torch.float64)
    lo, hi = b[:, 0] - margin, b[:, 1] + margin
    ends = lo + (hi - lo) * torch.rand(count, 2, 2, generator=generator, dtype=torch.float64)
    start, goal = ends[:, 0], ends[:, 1]
    lengths = ((goal - start).norm(dim=-1) / spacing).ceil().long().clamp_min(1) + 1
    width = int(lengths.max())
    frac = torch.arange(width, dtype=torch.float64) / (lengths[:, None] - 1)  # (count, W)
    waypoints = start[:, None] + frac.clamp_max(1.0)[..., None] * (goal - start)[:, None]
    return waypoints, lengths


def collect_pairs(
    robot: LinearRobot,
    world: World,
    rows: int,
    seed: int,
    label_state: str,
    line_margin: float,
    waypoint_spacing: float,
    robots_per_batch: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll out batches of robots until `rows` pairs are collected.

    Returns:
        inputs (rows, 2) target waypoints, distances (rows,) signed distance at the label state.
    """
    generator = torch.Generator().manual_seed(seed)
    inputs, distances, total = [], [], 0
    while total < rows:
        waypoints, lengths = random_lines(
            world, robots_per_batch, line_margin, waypoint_spacing, generator
        )
        rollout = robot.track(waypoints, lengths, generator)
        states = rollout.estimates if label_state == "estimate" else rollout.true_states
        mask = rollout.active  # (T, R)
        inputs.append(rollout.targets[mask])
        distances.append(world.signed_distance(states[mask]))
        total += int(mask.sum())
    return torch.cat(inputs)[:rows], torch.cat(distances)[:rows]


def _collect_shard(
    path: Path, fingerprint: str, rows: int, seed: int, robot: LinearRobot, world: World, opts: dict
) -> int:
    if not shard_is_complete(path, fingerprint, rows):
        x, d = collect_pairs(robot, world, rows, seed, **opts)
        write_shard(path, x, d, fingerprint)
    return rows


def collect_dataset(
    out: Path,
    robot: LinearRobot,
    world: World,
    *,
    samples: int,
    seed: int,
    label_state: str,
    line_margin: float,
    waypoint_spacing: float,
    robots_per_batch: int,
    shard_size: int,
    workers: int,
    meta: dict,
    backend: Backend = "pool",
    address: str | None = None,
) -> list[int]:
    """Collect `samples` pairs into the dataset directory `out`; returns the rows per shard.

    `meta` (robot, world hash, resolved config) goes into the manifest and, hashed, into each
    shard's fingerprint, so a rerun with another config never mixes in old shards.
    """
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".shard-*.tmp"):  # left by a run killed mid-write; never read
        stale.unlink()
    fingerprint = hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()
    count = math.ceil(samples / shard_size)
    rows = [min(shard_size, samples - i * shard_size) for i in range(count)]
    opts = {
        "label_state": label_state,
        "line_margin": line_margin,
        "waypoint_spacing": waypoint_spacing,
        "robots_per_batch": robots_per_batch,
    }
    tasks = [
        (out / shard_name(i), fingerprint, n, s, robot, world, opts)
        for i, (n, s) in enumerate(zip(rows, task_seeds(seed, count), strict=True))
    ]
    map_tasks(_collect_shard, tasks, workers, "collect shards", backend=backend, address=address)
    write_manifest(out, meta, rows)
    return rows
