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

import numpy as np
import torch

from ccgp_torch.data import shard_is_complete, shard_name, write_manifest, write_shard
from ccgp_torch.parallel import Backend, map_tasks, task_seeds
from ccgp_torch.robots import DubinsRobot, Robot
from ccgp_torch.robots.dubins import dubins_curve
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


def random_dubins_curves(
    world: World, count: int, margin: float, robot: DubinsRobot, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Dubins curves between random poses (positions uniform over the bounds grown by `margin`,
    headings uniform), sampled v dt apart: (count, W, 3) padded with each curve's end, (count,)."""
    b = torch.as_tensor(world.bounds, dtype=torch.float64)
    lo, hi = b[:, 0] - margin, b[:, 1] + margin
    u = torch.rand(count, 2, 3, generator=generator, dtype=torch.float64)
    ends = torch.cat([lo + (hi - lo) * u[..., :2], (2 * u[..., 2:] - 1) * math.pi], -1)
    curves = [
        dubins_curve(e[0].numpy(), e[1].numpy(), robot.turning_radius, robot.speed * robot.dt)
        for e in ends
    ]
    lengths = torch.tensor([len(c) for c in curves])
    width = int(lengths.max())
    padded = np.stack([np.concatenate([c, np.repeat(c[-1:], width - len(c), 0)]) for c in curves])
    return torch.as_tensor(padded), lengths


def collect_pairs(
    robot: Robot,
    world: World,
    rows: int,
    seed: int,
    label_state: str,
    line_margin: float,
    waypoint_spacing: float,
    robots_per_batch: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll out batches of robots until `rows` pairs are collected: the linear robot along
    random straight lines (waypoints `waypoint_spacing` apart, a pair per step), the Dubins car
    along Dubins curves between random poses (a pair every `waypoint_spacing` of travel).

    Returns:
        inputs (rows, D) target waypoints (D = 3 for the car: x, y, theta), distances (rows,)
        signed distance at the label state's position.
    """
    generator = torch.Generator().manual_seed(seed)
    inputs, distances, total = [], [], 0
    while total < rows:
        if isinstance(robot, DubinsRobot):
            paths = random_dubins_curves(world, robots_per_batch, line_margin, robot, generator)
            # The car moves v dt (2.5 cm) a step: keep one step per `waypoint_spacing` of path,
            # so that `rows` pairs cover whole curves rather than their first metre.
            stride = max(1, round(waypoint_spacing / (robot.speed * robot.dt)))
        else:
            paths = random_lines(world, robots_per_batch, line_margin, waypoint_spacing, generator)
            stride = 1
        rollout = robot.track(*paths, generator)
        states = rollout.estimates if label_state == "estimate" else rollout.true_states
        mask = rollout.active & (torch.arange(len(rollout.active)) % stride == 0)[:, None]
        inputs.append(rollout.targets[mask])
        distances.append(world.signed_distance(states[mask][:, :2]))
        total += int(mask.sum())
    return torch.cat(inputs)[:rows], torch.cat(distances)[:rows]


def _collect_shard(
    path: Path, fingerprint: str, rows: int, seed: int, robot: Robot, world: World, opts: dict
) -> int:
    if not shard_is_complete(path, fingerprint, rows):
        x, d = collect_pairs(robot, world, rows, seed, **opts)
        write_shard(path, x, d, fingerprint)
    return rows


def collect_dataset(
    out: Path,
    robot: Robot,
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
