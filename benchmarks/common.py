"""Shared pieces of the benchmarks: trained models, random edges, markdown tables."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from ccgp_torch.chance import g_value
from ccgp_torch.collect import collect_pairs
from ccgp_torch.config import LinearRobotConfig, WorldConfig
from ccgp_torch.gp import ExactGPModel, GPPredictor, fit_exact_gp, freeze
from ccgp_torch.gp.features import ClearanceFeatures
from ccgp_torch.gp.geometric import GeometricMean
from ccgp_torch.gp.noise import default_knots
from ccgp_torch.robots import make_robot
from ccgp_torch.worlds import World, load_world

DEMO_WORLD = Path(__file__).resolve().parents[1] / "configs" / "worlds" / "demo.yaml"


def random_world(boxes: int, circles: int, seed: int, bounds=((0, 10), (0, 10))) -> World:
    cfg = {"bounds": bounds, "random": {"boxes": boxes, "circles": circles, "seed": seed}}
    return World.from_config(WorldConfig.model_validate(cfg))


def demo_world() -> World:
    return load_world(DEMO_WORLD)


def train_model(
    world: World, rows: int, seed: int = 0, iterations: int = 60, label_state: str = "estimate"
) -> tuple[ExactGPModel, float]:
    """Collect `rows` pairs in `world` and fit an exact GP; returns (model, fit seconds)."""
    x, d = collect_pairs(
        make_robot(LinearRobotConfig()), world, rows, seed, label_state, 2.0, 0.5, 100
    )
    t0 = time.perf_counter()
    model, _ = fit_exact_gp(x, d, iterations=iterations, learning_rate=0.1, progress=False)
    return model, time.perf_counter() - t0


def train_geometric_model(
    world: World, rows: int, seed: int = 0, iterations: int = 60
) -> GPPredictor:
    """A geometric-mean exact GP (fitted to d - d_geom) on `rows` pairs, with split-conformal
    quantiles from `rows // 2` pairs of another collection (seed + 1000)."""
    robot = make_robot(LinearRobotConfig())
    x, d = collect_pairs(robot, world, rows, seed, "true", 2.0, 0.5, 100, label="swept")
    geometric = GeometricMean(robot, world)
    model, _ = fit_exact_gp(
        x,
        d - geometric(x),
        iterations=iterations,
        learning_rate=0.1,
        progress=False,
        prior_mean="geometric",
    )
    predictor = freeze(model, geometric=geometric)
    predictor.calibrate(
        *collect_pairs(robot, world, rows // 2, seed + 1000, "true", 2.0, 0.5, 100, label="swept")
    )
    return predictor


def train_clearance_model(
    world: World, rows: int, seed: int = 0, iterations: int = 60, noise: str = "constant"
) -> GPPredictor:
    """A scene-independent model planning in `world`: an exact GP on the clearance features
    (geometric mean, swept_noise labels) fitted to `rows` pairs pooled from three other random
    worlds (seeds 100 + 3 seed + k), its conformal quantiles from `rows` pairs of a fourth;
    `noise`: train's (constant, or geometric with the planar default knots)."""
    robot = make_robot(LinearRobotConfig())
    worlds = [random_world(5, 5, 100 + 3 * seed + k) for k in range(4)]
    pooled = []
    for k, scene in enumerate(worlds):
        x, d = collect_pairs(robot, scene, rows // 3 if k < 3 else rows, seed + k, "true", 2.0,
                             0.5, 100, label="swept_noise")  # fmt: skip
        geometric = GeometricMean(robot, scene)
        g = geometric(x)
        pooled.append((ClearanceFeatures(scene)(x), d - g, g, x, d))
    inputs, residuals, g = (torch.cat([p[i] for p in pooled[:3]]) for i in (0, 1, 2))
    knots = default_knots("linear") if noise == "geometric" else None
    model, _ = fit_exact_gp(
        inputs, residuals, iterations, 0.1, progress=False, prior_mean="geometric",
        geometry=g, noise_knots=knots,
    )  # fmt: skip
    _, _, gc, xc, dc = pooled[3]
    held = freeze(model, False, ClearanceFeatures(worlds[3]), GeometricMean(robot, worlds[3]))
    predictor = freeze(
        model, features=ClearanceFeatures(world), geometric=GeometricMean(robot, world)
    )
    predictor.calibrate(xc, dc, held.predict(xc), noise=held.noise_at(gc))  # worlds[3]'s noise
    return predictor


def corner_edges(world: World, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Edges that graze the boxes' corners (offsets of 0-0.5 m), where d_geom has a kink."""
    rng = np.random.default_rng(seed)
    signs = rng.choice([-1.0, 1.0], (count, 2))
    box = rng.integers(len(world.box_centers), size=count)
    corner = world.box_centers[box] + signs * world.box_half_sizes[box]
    angle = rng.uniform(0, np.pi, count)
    direction = np.stack([np.cos(angle), np.sin(angle)], -1)
    normal = np.stack([-direction[:, 1], direction[:, 0]], -1)
    mid = corner + rng.uniform(-0.5, 0.5, count)[:, None] * normal
    half = rng.uniform(0.3, 1.4, count)[:, None]
    return mid - half * direction, mid + half * direction


def random_edges(
    world: World,
    predictor: GPPredictor,
    count: int,
    c: float,
    max_length: float,
    seed: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Edges as a planner proposes them: a valid start, a random end up to max_length away."""
    g = torch.Generator().manual_seed(seed)
    lo = torch.as_tensor(world.bounds[:, 0])
    hi = torch.as_tensor(world.bounds[:, 1])
    starts = []
    while sum(len(s) for s in starts) < count:
        a = lo + (hi - lo) * torch.rand(4 * count, 2, generator=g, dtype=torch.float64)
        starts.append(a[g_value(*predictor.predict(a)) >= c])
    a = torch.cat(starts)[:count]
    angle = 2 * np.pi * torch.rand(count, generator=g, dtype=torch.float64)
    length = max_length * torch.rand(count, generator=g, dtype=torch.float64)
    b = a + length[:, None] * torch.stack([angle.cos(), angle.sin()], -1)
    return a, torch.maximum(torch.minimum(b, hi), lo)


def brute_min_g(
    predictor: GPPredictor, a: torch.Tensor, b: torch.Tensor, count: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Min of g over `count` evenly spaced points per edge, and the largest change of g between
    neighbouring points (both (E,)), in memory-bounded chunks."""
    t = torch.linspace(0, 1, count, dtype=torch.float64)
    mins = torch.full((len(a),), np.inf, dtype=torch.float64)
    steps = torch.zeros(len(a), dtype=torch.float64)
    points = min(2_000_000, 50_000_000 // len(predictor.alpha))  # k(x, C) under ~400 MB
    per_chunk = max(1, points // count)
    for i in range(0, len(a), per_chunk):
        ai, bi = a[i : i + per_chunk], b[i : i + per_chunk]
        for tc in t.split(max(2, points // len(ai))):
            g = g_value(*predictor.predict(ai + tc[:, None, None] * (bi - ai)))  # (T, E)
            mins[i : i + per_chunk] = torch.minimum(mins[i : i + per_chunk], g.min(0).values)
            step = g.diff(dim=0).abs().max(0).values
            steps[i : i + per_chunk] = torch.maximum(steps[i : i + per_chunk], step)
    return mins, steps


def markdown_table(rows: Sequence[dict], columns: Sequence[str]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)
